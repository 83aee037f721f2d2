"""Worked solution: an agent that learns CartPole-v0 by the cross-entropy method.

The agent plays a batch of episodes with its current policy (a small Keras
network that turns an observation into action probabilities), keeps the best
episodes (the "elite", rewards at or above a percentile), and trains the
network to repeat the actions taken in them. Repeat until the mean reward of a
batch reaches the env's threshold (195 for CartPole-v0).

This file is ``agent_template.py`` with every TODO filled in: the same class,
the same signatures, the same docstrings. Run it:

    python agent_solution.py                 # train, evaluate 100 episodes, play
    python agent_solution.py --help          # every setting, one flag each
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import os
import statistics
import sys
import time

# TensorFlow prints C++ start-up notes on stderr; keep warnings and errors only.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
# oneDNN reorders floating-point sums from run to run; without it the same seed
# repeats the same run exactly (and TensorFlow's start-up notice goes away).
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")

import gymnasium as gym  # noqa: E402
import keras  # noqa: E402
import numpy as np  # noqa: E402

from grader.envs import ENV_ID, make_env, make_vector_env, save_gif  # noqa: E402


class Agent:
    """A cross-entropy agent for any env with a 1-D Box observation and Discrete actions.

    Functions you should fill in:
        generate_model, get_action (the model part), get_samples,
        filter_episodes, train; and, in __init__, the two dimensions.
    Instance variables you have access to:
        self.env           the gymnasium env the agent plays on
        self.observations  number of observation values (4 for CartPole)
        self.actions       number of discrete actions (2 for CartPole)
        self.model         the Keras network built by generate_model
    Functions you should use:
        self.env.reset(), self.env.step(action), self.model.predict_on_batch(x),
        self.model.train_on_batch(x, y) or self.model.fit(x, y),
        np.percentile, np.random.choice
    Class settings (change them to try other designs):
        hidden_units, learning_rate
    """

    # Design: one hidden layer of 128 ReLU units is plenty for CartPole's four
    # numbers; the lectorial's "increase the number of nodes" is this knob.
    hidden_units: int = 128
    # Design: Adam at 0.02 with a few full-batch steps per iteration moves the
    # policy far enough each time; Keras' default 0.001 learns, but slowly.
    learning_rate: float = 0.02
    # Design: gradient steps on each iteration's elite (see train).
    gradient_steps: int = 4

    def __init__(self, env):
        """Store the env, read its dimensions, and build the network.

        Args:
            env: a gymnasium env with a 1-D ``Box`` observation space and a
                ``Discrete`` action space, e.g. ``gymnasium.make("CartPole-v0")``.
        """
        # Beyond the contract, env may also be a gymnasium vector env
        # (gymnasium.make_vec): its copies then play episodes in lockstep.
        self.env = env
        # gymnasium vector envs describe one copy in single_*_space; plain envs
        # in *_space. Reading the sizes from the env (never 4 and 2) lets the
        # same agent play Acrobot (6, 3) or MountainCar (2, 3).
        observation_space = getattr(env, "single_observation_space", env.observation_space)
        action_space = getattr(env, "single_action_space", env.action_space)
        self.observations = int(observation_space.shape[0])
        # action_space.n is a numpy.int64; Keras' Dense(units=...) wants an int.
        self.actions = int(action_space.n)
        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)

    def generate_model(self, num_input_dim, num_output_dim):
        """Build and compile the policy network.

        Args:
            num_input_dim: int, the number of observation values.
            num_output_dim: int, the number of actions.

        Returns:
            A compiled Keras model with input shape ``(None, num_input_dim)``
            and output shape ``(None, num_output_dim)``. Each output row is a
            probability distribution over the actions (softmax), and the loss
            is a cross-entropy, so ``model.fit(x_train, y_train)`` works on what
            ``filter_episodes`` returns.

        Hint:
            ``keras.Sequential([keras.Input((num_input_dim,)), keras.layers.Dense(...),
            ...])``; ``Dense(units=...)`` needs a plain ``int``.
        """
        model = keras.Sequential(
            [
                keras.Input(shape=(num_input_dim,)),
                keras.layers.Dense(self.hidden_units, activation="relu"),
                # Softmax turns the last layer's scores into probabilities, so the
                # agent can sample its action instead of always taking the best
                # guess: that exploration is what finds better episodes.
                keras.layers.Dense(num_output_dim, activation="softmax"),
            ]
        )
        # Cross-entropy between the network's probabilities and the elite's
        # actions is exactly "make the good episodes' actions more likely". The
        # sparse variant takes integer action labels, so no one-hot encoding.
        model.compile(
            optimizer=keras.optimizers.Adam(learning_rate=self.learning_rate),
            loss="sparse_categorical_crossentropy",
        )
        return model

    def get_action(self, observation):
        """Choose an action for ``observation`` by sampling from the model's probabilities.

        Args:
            observation: np.ndarray, shape ``(num_input_dim,)``, float32, as
                ``env.reset()`` and ``env.step()`` return it.

        Returns:
            int in ``range(self.actions)``, drawn at random with the probabilities
            ``self.model`` gives for this observation: not the most likely action,
            and not uniformly at random. Ask ``self.model`` at every call, so a
            retrained or swapped-in model takes effect at once.

        Hint:
            ``model.predict`` costs ~57 ms per call (it is made for big datasets);
            ``model.predict_on_batch`` answers the same in ~0.6 ms. Cast the
            probabilities to float64 and normalise them before ``np.random.choice``,
            or it may complain that they do not sum to 1.
        """
        # Beyond the contract, a batch of shape (n, num_input_dim) gives an array
        # of n actions: one network call for all the copies of a vector env.
        observations = np.asarray(observation, dtype=np.float32)
        batch = observations.reshape(-1, self.observations)
        probabilities = np.asarray(self.model.predict_on_batch(batch), dtype=np.float64)
        probabilities /= probabilities.sum(axis=1, keepdims=True)
        # Inverse-CDF sampling, one uniform number per row: the same draw as
        # np.random.choice(self.actions, p=row), for a whole batch at once.
        uniform = np.random.random((len(batch), 1))
        actions = (uniform > np.cumsum(probabilities, axis=1)).sum(axis=1)
        actions = np.minimum(actions, self.actions - 1)  # guards against float round-off
        return int(actions[0]) if observations.ndim == 1 else actions

    def get_samples(self, num_episodes):
        """Play ``num_episodes`` whole episodes on ``self.env`` with ``get_action``.

        Args:
            num_episodes: int, how many episodes to play.

        Returns:
            ``(rewards, episodes)``:
            ``rewards``: list of ``num_episodes`` floats, the total reward of each episode.
            ``episodes``: list of ``num_episodes`` lists; ``episodes[i]`` holds one
            ``(observation, action)`` pair per step of episode ``i``, in order,
            where ``observation`` is the one the action was chosen for.

        Edge cases:
            An episode ends when ``env.step`` returns ``terminated`` (the pole
            fell, the cart left the track) **or** ``truncated`` (the time limit,
            200 steps for CartPole-v0). Stop at either, then reset for the next.

        Hint:
            gymnasium, not the slides' old gym: ``observation, info = env.reset()``
            and ``observation, reward, terminated, truncated, info = env.step(action)``.
        """
        if isinstance(self.env, gym.vector.VectorEnv):
            return self._get_samples_in_lockstep(num_episodes)
        rewards, episodes = [], []
        for _ in range(num_episodes):
            observation, _info = self.env.reset()
            steps, total_reward = [], 0.0
            while True:
                action = self.get_action(observation)
                next_observation, reward, terminated, truncated, _info = self.env.step(action)
                steps.append((observation, action))
                total_reward += float(reward)
                observation = next_observation
                if terminated or truncated:
                    break
            rewards.append(total_reward)
            episodes.append(steps)
        return rewards, episodes

    def _get_samples_in_lockstep(self, num_episodes):
        """get_samples on a vector env: all copies step together, one model call per step.

        Design: a network call costs about the same for 1 row as for 64, so
        playing the batch's episodes side by side divides its cost per step by
        the number of copies. Each copy plays one episode per round; the round
        ends when the longest episode ends, and the copies that finished
        earlier are ignored meanwhile (their automatic resets are not recorded).
        """
        num_copies = self.env.num_envs
        rewards, episodes = [], []
        while len(episodes) < num_episodes:
            # Take the first copies of the last round, never the first to finish:
            # choosing by finishing order would favour short episodes.
            playing = min(num_copies, num_episodes - len(episodes))
            observations, _infos = self.env.reset()
            steps = [[] for _ in range(playing)]
            totals = np.zeros(playing)
            running = np.ones(playing, dtype=bool)
            while running.any():
                actions = self.get_action(observations)
                next_observations, step_rewards, terminated, truncated, _infos = self.env.step(actions)
                for copy in np.flatnonzero(running):
                    steps[copy].append((observations[copy], int(actions[copy])))
                totals += np.where(running, step_rewards[:playing], 0.0)
                running &= ~(terminated[:playing] | truncated[:playing])
                observations = np.array(next_observations, dtype=np.float32)  # our own copy
            rewards.extend(float(total) for total in totals)
            episodes.extend(steps)
        return rewards, episodes

    def filter_episodes(self, rewards, episodes, percentile):
        """Keep the elite: the episodes whose reward is at or above the percentile.

        Args:
            rewards: sequence of floats, one total reward per episode.
            episodes: list of episodes as ``get_samples`` returns them.
            percentile: number in [0, 100], e.g. 70 keeps roughly the best 30 %.

        Returns:
            ``(x_train, y_train, reward_bound)``:
            ``reward_bound = np.percentile(rewards, percentile)``;
            ``x_train``: np.ndarray ``(M, num_input_dim)``, every observation of
            every kept episode, in order;
            ``y_train``: the matching actions, integer labels ``(M,)`` or one-hot
            ``(M, self.actions)``, whichever the model's loss expects;
            ``reward_bound``: float.

        Edge cases:
            Ties at the bound are kept (``>=``, not ``>``): when all episodes
            score the same, all of them are kept. ``rewards`` and ``episodes``
            are not modified.

        Example (the lectorial's):
            rewards 50, 80, 0 with percentile 50: the bound is 50, so the first
            two episodes are kept.
        """
        reward_bound = float(np.percentile(rewards, percentile))
        elite_observations, elite_actions = [], []
        for reward, steps in zip(rewards, episodes):
            if reward >= reward_bound:
                elite_observations.extend(observation for observation, _action in steps)
                elite_actions.extend(action for _observation, action in steps)
        x_train = np.asarray(elite_observations, dtype=np.float32).reshape(-1, self.observations)
        y_train = np.asarray(elite_actions, dtype=np.int64)  # integer labels: sparse cross-entropy
        return x_train, y_train, reward_bound

    def train(self, percentile, num_iterations, num_episodes):
        """Improve the model by the cross-entropy method.

        Each iteration: ``get_samples(num_episodes)``, ``filter_episodes(...)``,
        then fit ``self.model`` on the kept data, and print one progress line.

        Args:
            percentile: number in [0, 100], passed to ``filter_episodes``.
            num_iterations: int, the most iterations to run.
            num_episodes: int, episodes played per iteration.

        Returns:
            ``(reward_means, reward_bounds)``: two lists of floats, one entry per
            iteration run. Training may stop early once the mean reward reaches
            ``self.env.spec.reward_threshold`` (195 for CartPole-v0). A second
            call continues from the current model.

        Hint:
            A threshold of 500 (CartPole-v1) can never be reached in v0, whose
            episodes end at 200 steps: read it from ``env.spec``.
        """
        spec = self.env.spec
        reward_threshold = spec.reward_threshold if spec is not None else None
        reward_means, reward_bounds = [], []
        start = time.perf_counter()
        for iteration in range(1, num_iterations + 1):
            rewards, episodes = self.get_samples(num_episodes)
            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)
            # Design: four full-batch gradient steps on the elite per iteration.
            # train_on_batch is one compiled step (~3 ms here), where fit builds
            # a data pipeline at every call (~80 ms); one step per iteration
            # learns too little, many would memorise one batch's luck.
            for _step in range(self.gradient_steps):
                loss = float(self.model.train_on_batch(x_train, y_train))
            reward_means.append(float(np.mean(rewards)))
            reward_bounds.append(reward_bound)
            print(
                f"iteration {iteration:3d}  mean reward {reward_means[-1]:6.1f}  "
                f"reward bound {reward_bound:6.1f}  loss {loss:.3f}  "
                f"{time.perf_counter() - start:6.1f} s",
                flush=True,
            )
            # Stopping rule: the env's own "solved" threshold, reached by the
            # batch mean twice in a row (so one lucky batch is not enough),
            # measured with the same sampling policy the evaluation uses.
            if reward_threshold is not None and len(reward_means) >= 2 and min(reward_means[-2:]) >= reward_threshold:
                break
        return reward_means, reward_bounds

    def play(self, num_episodes, render=False):
        """Play ``num_episodes`` episodes with ``get_action``, without learning.

        This is the worked example of the agent-environment loop.

        Args:
            num_episodes: int, how many episodes to play.
            render: bool, show the env's frames. The env must have been made with
                a ``render_mode`` (``"human"`` for a window); a gymnasium env
                draws its frames itself at every ``step``.

        Returns:
            list of ``num_episodes`` floats, the total reward of each episode.
        """
        if isinstance(self.env, gym.vector.VectorEnv):
            # Lockstep play is get_samples without the steps; nothing is learnt.
            rewards, _episodes = self._get_samples_in_lockstep(num_episodes)
            return rewards
        rewards = []
        for episode in range(num_episodes):
            observation, _info = self.env.reset()
            total_reward = 0.0
            while True:
                if render and self.env.render_mode not in (None, "human"):
                    self.env.render()  # "rgb_array" and friends draw only when asked
                action = self.get_action(observation)
                observation, reward, terminated, truncated, _info = self.env.step(action)
                total_reward += float(reward)
                if terminated or truncated:
                    break
            rewards.append(total_reward)
            print(f"Scored {total_reward:.0f} in episode {episode + 1}")
        return rewards


# ---------------------------------------------------------------------------
# The lecturer's run: train, evaluate, play. Nothing below runs on import.
# ---------------------------------------------------------------------------


@dataclasses.dataclass
class Settings:
    """Every setting of a run; each field is one ``--kebab-case`` flag."""

    env: str = ENV_ID
    """gymnasium env id; any env with a 1-D Box observation and Discrete actions."""
    seed: int = 1
    """seeds NumPy, Python, TensorFlow and the env: the same seed gives the same run."""
    iterations: int = 100
    """the most training iterations; training stops earlier once solved."""
    episodes: int = 64
    """episodes played per iteration, side by side in lockstep."""
    percentile: float = 80.0
    """episodes at or above this reward percentile are the elite that is learnt from."""
    hidden: int = 128
    """units in the hidden layer."""
    learning_rate: float = 0.02
    """Adam's learning rate."""
    eval_episodes: int = 100
    """evaluation episodes after training (the solved criterion uses 100)."""
    play_episodes: int = 3
    """episodes shown in a window after the evaluation."""
    no_render: bool = False
    """skip the episodes in a window."""
    json: str | None = None
    """write the run's results to this JSON file."""
    plot: str = "learning_curve.png"
    """where to save the learning curve (PNG)."""
    no_plot: bool = False
    """do not save the learning curve."""
    save: str | None = None
    """save the trained model to this .keras file."""
    load: str | None = None
    """load a model saved with --save instead of training: evaluate and play it."""
    gif: str | None = None
    """record the trained agent playing to this GIF (no display needed)."""


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def percentile_value(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be between 0 and 100, got {text}")
    return value


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


FLAG_TYPES = {
    "seed": int,
    "iterations": positive_int,
    "episodes": positive_int,
    "percentile": percentile_value,
    "hidden": positive_int,
    "learning_rate": positive_float,
    "eval_episodes": positive_int,
    "play_episodes": int,
    "env": str,
    "json": str,
    "plot": str,
    "save": str,
    "load": str,
    "gif": str,
}


def parse_settings(argv: list[str] | None = None) -> Settings:
    """Turn the command line into Settings; a bad value exits with a one-line error."""
    parser = argparse.ArgumentParser(
        description="Train a cross-entropy agent, evaluate it over 100 episodes, then watch it play.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    docs = _field_docs()
    for field in dataclasses.fields(Settings):
        flag = "--" + field.name.replace("_", "-")
        if field.type in (bool, "bool"):
            parser.add_argument(flag, action="store_true", help=docs[field.name])
        else:
            parser.add_argument(flag, type=FLAG_TYPES[field.name], default=field.default, help=docs[field.name])
    arguments = parser.parse_args(argv)
    settings = Settings(**vars(arguments))
    if settings.env not in gym.registry:
        parser.error(f"--env: unknown gymnasium env id {settings.env!r} (try {ENV_ID}, CartPole-v1 or Acrobot-v1)")
    for flag, path in (("--save", settings.save), ("--load", settings.load)):
        if path is not None and not path.endswith(".keras"):
            parser.error(f"{flag}: the file must end in .keras (Keras' own format), got {path!r}")
    if settings.load is not None and not os.path.isfile(settings.load):
        parser.error(f"--load: no such file: {settings.load}")
    if settings.gif is not None and not settings.gif.endswith(".gif"):
        parser.error(f"--gif: the file must end in .gif, got {settings.gif!r}")
    return settings


def _field_docs() -> dict[str, str]:
    """The one-line docstring under each Settings field, for --help."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(Settings))
    body = tree.body[0].body
    docs = {}
    for statement, following in zip(body, body[1:]):
        if isinstance(statement, ast.AnnAssign) and isinstance(following, ast.Expr):
            docs[statement.target.id] = following.value.value
    return docs


def check_env(env_id: str) -> str | None:
    """Why the agent cannot play env_id, or None when it can."""
    probe = make_env(env_id)
    try:
        if not isinstance(probe.action_space, gym.spaces.Discrete):
            return f"{env_id} has {type(probe.action_space).__name__} actions; the agent needs Discrete"
        if not isinstance(probe.observation_space, gym.spaces.Box) or len(probe.observation_space.shape) != 1:
            return f"{env_id}'s observations are not a 1-D Box; the agent needs a vector of numbers"
        return None
    finally:
        probe.close()


def display_available() -> bool:
    """A window can open: a display on Linux, or another desktop OS."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class ModelFileError(Exception):
    """A --load file that is missing, unreadable, or made for another env."""


def load_model_for(path: str, agent: Agent) -> keras.Model:
    """The model saved at path, if it fits the agent's env; else ModelFileError saying why."""
    try:
        model = keras.models.load_model(path)
    except Exception as error:  # Keras raises many kinds for a damaged file
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelFileError(f"could not read {path} as a Keras model ({first_line[:200]})") from error
    expected = ((None, agent.observations), (None, agent.actions))
    found = (tuple(model.input_shape), tuple(model.output_shape))
    if found != expected:
        raise ModelFileError(
            f"{path} holds a model for {found[0][-1]} observations and {found[1][-1]} actions; this env has "
            f"{agent.observations} and {agent.actions} (was it saved for another env?)")
    return model


def train_agent(settings: Settings, max_seconds: float | None = None, quiet: bool = False):
    """A fresh agent trained as the settings say; returns it, the curve and the seconds.

    With max_seconds, training runs in chunks of 5 iterations and stops after
    the chunk that passes the time cap, so a setting that never solves costs
    a bounded time.
    """
    keras.utils.set_random_seed(settings.seed)  # seeds Python, NumPy and TensorFlow
    Agent.hidden_units = settings.hidden
    Agent.learning_rate = settings.learning_rate
    # Design: the batch's episodes run side by side on a vector env, one
    # network call per time step for all of them (see get_samples).
    training_env = make_vector_env(settings.env, num_envs=settings.episodes)
    training_env.reset(seed=settings.seed)
    agent = Agent(training_env)
    reward_means, reward_bounds = [], []
    start = time.perf_counter()
    chunk = settings.iterations if max_seconds is None else 5
    with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
        while len(reward_means) < settings.iterations:
            todo = min(chunk, settings.iterations - len(reward_means))
            means, bounds = agent.train(percentile=settings.percentile, num_iterations=todo,
                                        num_episodes=settings.episodes)
            reward_means += means
            reward_bounds += bounds
            stopped_early = len(means) < todo
            if stopped_early or (max_seconds is not None and time.perf_counter() - start > max_seconds):
                break
    seconds = time.perf_counter() - start
    training_env.close()
    return agent, reward_means, reward_bounds, seconds


def evaluate(agent: Agent, env_id: str, episodes: int, seed: int) -> list[float]:
    """The solved criterion: 100 consecutive fresh episodes, the same sampling policy,
    on envs seeded apart from training."""
    evaluation_env = make_vector_env(env_id, num_envs=episodes)
    evaluation_env.reset(seed=seed + 1_000_000)
    training_env, agent.env = agent.env, evaluation_env
    rewards = agent.play(episodes)
    agent.env = training_env
    evaluation_env.close()
    return rewards


def plot_learning_curve(path: str, reward_means, reward_bounds, threshold, eval_mean: float | None, title: str) -> None:
    """Mean reward and reward bound per iteration, the solved line, and the evaluation."""
    import matplotlib

    matplotlib.use("Agg")  # files only: works with and without a display
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8, 4.5), dpi=100)
    iterations = np.arange(1, len(reward_means) + 1)
    axes.plot(iterations, reward_means, marker="o", label="mean reward of the batch")
    axes.plot(iterations, reward_bounds, marker=".", linestyle="--", label="reward bound (percentile)")
    if threshold is not None:
        axes.axhline(threshold, color="green", linewidth=1, label=f"solved: {threshold:g}")
    if eval_mean is not None:
        axes.scatter([len(reward_means) + 1], [eval_mean], marker="*", s=200, color="red", zorder=3,
                     label=f"evaluation, 100 episodes: {eval_mean:.1f}")
    axes.set_xlabel("iteration")
    axes.set_ylabel("reward")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def record_gif(agent: Agent, env_id: str, path: str, episodes: int = 1) -> int:
    """Film the agent playing, off-screen (gymnasium's RenderCollection keeps the frames)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # off-screen frames need no window system
    env = gym.wrappers.RenderCollection(make_env(env_id, render_mode="rgb_array"), reset_clean=False)
    env.reset(seed=0)
    training_env, agent.env = agent.env, env
    with contextlib.redirect_stdout(io.StringIO()):
        agent.play(episodes)
    agent.env = training_env
    frames = env.render()
    env.close()
    return save_gif(frames, path, env.metadata.get("render_fps", 50))


def run(settings: Settings) -> dict:
    """Train (or load), evaluate and play as the settings say; return the results."""
    threshold = gym.spec(settings.env).reward_threshold
    if settings.load:
        keras.utils.set_random_seed(settings.seed)
        Agent.hidden_units = settings.hidden
        agent = Agent(make_vector_env(settings.env, num_envs=1))
        agent.model = load_model_for(settings.load, agent)
        reward_means, reward_bounds, train_seconds = [], [], 0.0
        print(f"Loaded {settings.load}: no training")
    else:
        print(f"Training on {settings.env}: {settings.episodes} episodes per iteration, "
              f"percentile {settings.percentile:g}, {settings.hidden} hidden units")
        agent, reward_means, reward_bounds, train_seconds = train_agent(settings)

    eval_rewards = evaluate(agent, settings.env, settings.eval_episodes, settings.seed)
    eval_mean = float(np.mean(eval_rewards))
    solved = threshold is not None and eval_mean >= threshold and settings.eval_episodes >= 100
    verdict = "solved" if solved else "not solved"
    print(f"Evaluation over {settings.eval_episodes} episodes: mean {eval_mean:.1f} "
          f"(min {min(eval_rewards):.0f}, max {max(eval_rewards):.0f}); threshold {threshold}: {verdict}")

    results = {
        "solved": bool(solved),
        "iterations": len(reward_means),
        "episodes": len(reward_means) * settings.episodes,
        "train_seconds": round(train_seconds, 3),
        "eval_mean": eval_mean,
        "eval_episodes": settings.eval_episodes,
    }
    if settings.json:
        with open(settings.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"Results written to {settings.json}")
    if reward_means and not settings.no_plot:
        plot_learning_curve(settings.plot, reward_means, reward_bounds, threshold, eval_mean,
                            f"{settings.env}: {settings.episodes} episodes per iteration, percentile "
                            f"{settings.percentile:g}, {settings.hidden} hidden units")
        print(f"Learning curve saved to {os.path.abspath(settings.plot)}")
    if settings.save:
        agent.model.save(settings.save)
        print(f"Trained model saved to {settings.save} (play it again: --load {settings.save})")
    if settings.gif:
        frames = record_gif(agent, settings.env, settings.gif)
        print(f"Recorded {frames} frames of the agent playing to {settings.gif}")

    if settings.no_render or settings.play_episodes < 1:
        pass
    elif not display_available():
        print("No display found: skipping the episodes in a window (use --gif PATH to record them instead).")
    else:
        window_env = make_env(settings.env, render_mode="human")
        agent.env = window_env
        agent.play(settings.play_episodes, render=True)
        window_env.close()
    return results


# ---------------------------------------------------------------------------
# The sweep: how model size, batch size and percentile change the result.
# ---------------------------------------------------------------------------


def number_list(kind):
    def parse(text: str):
        try:
            values = [kind(part) for part in text.split(",") if part.strip()]
        except ValueError as error:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from error
        if not values or any(value <= 0 for value in values):
            raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
        return values
    return parse


def sweep_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="python agent_solution.py sweep",
        description="Train every combination of settings over several seeds; print, save and plot the comparison.")
    parser.add_argument("--env", default=ENV_ID)
    parser.add_argument("--hidden", type=number_list(int), default=[8, 32, 128], help="hidden units, e.g. 8,32,128")
    parser.add_argument("--episodes", type=number_list(int), default=[16, 64], help="episodes per iteration")
    parser.add_argument("--percentile", type=number_list(float), default=[50.0, 70.0, 90.0])
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds 1..N per setting")
    parser.add_argument("--iterations", type=positive_int, default=60, help="the cap on iterations per run")
    parser.add_argument("--max-seconds", type=positive_float, default=60.0, help="the cap on training time per run")
    parser.add_argument("--eval-episodes", type=positive_int, default=100)
    parser.add_argument("--csv", default="sweep.csv", help="where to write one row per run")
    parser.add_argument("--plot", default="sweep.png", help="where to save the comparison plot")
    parser.add_argument("--no-plot", action="store_true")
    arguments = parser.parse_args(argv)
    if any(p > 100 for p in arguments.percentile):
        parser.error("--percentile: values must be between 0 and 100")
    if arguments.env not in gym.registry:
        parser.error(f"--env: unknown gymnasium env id {arguments.env!r}")

    settings_grid = [(h, e, p) for h in arguments.hidden for e in arguments.episodes for p in arguments.percentile]
    total = len(settings_grid) * arguments.seeds
    threshold = gym.spec(arguments.env).reward_threshold
    runs = []
    start = time.perf_counter()
    for hidden, episodes, percentile in settings_grid:
        for seed in range(1, arguments.seeds + 1):
            settings = Settings(env=arguments.env, seed=seed, iterations=arguments.iterations, episodes=episodes,
                                percentile=percentile, hidden=hidden)
            agent, means, _bounds, seconds = train_agent(settings, max_seconds=arguments.max_seconds, quiet=True)
            eval_mean = float(np.mean(evaluate(agent, arguments.env, arguments.eval_episodes, seed)))
            stopped = len(means) >= 2 and threshold is not None and min(means[-2:]) >= threshold
            runs.append({"hidden": hidden, "episodes": episodes, "percentile": percentile, "seed": seed,
                         "stopped": stopped, "solved": threshold is not None and eval_mean >= threshold,
                         "iterations": len(means), "episodes_played": len(means) * episodes,
                         "seconds": round(seconds, 2), "eval_mean": round(eval_mean, 1)})
            done = len(runs)
            elapsed = time.perf_counter() - start
            outcome = (f"stopped solved after {len(means)} iterations" if stopped
                       else f"capped after {len(means)} iterations")
            print(f"[{done}/{total}] hidden {hidden}, episodes {episodes}, percentile {percentile:g}, seed {seed}: "
                  f"{outcome} ({seconds:.1f} s), eval {eval_mean:.1f}; elapsed {elapsed:.0f} s, "
                  f"about {elapsed / done * (total - done):.0f} s left", flush=True)
    rows = summarise(runs, settings_grid)
    print("\n" + sweep_table(rows, arguments))
    write_sweep_csv(arguments.csv, runs)
    print(f"\nRuns written to {arguments.csv}")
    if not arguments.no_plot:
        plot_sweep(arguments.plot, rows, arguments)
        print(f"Comparison plot saved to {os.path.abspath(arguments.plot)}")
    return 0


def summarise(runs: list[dict], settings_grid) -> list[dict]:
    rows = []
    for hidden, episodes, percentile in settings_grid:
        mine = [r for r in runs if (r["hidden"], r["episodes"], r["percentile"]) == (hidden, episodes, percentile)]
        rows.append({
            "hidden": hidden, "episodes": episodes, "percentile": percentile,
            "solved": sum(r["solved"] for r in mine), "runs": len(mine),
            "capped": sum(not r["stopped"] for r in mine),
            "iterations": statistics.median(r["iterations"] for r in mine),
            "episodes_played": statistics.median(r["episodes_played"] for r in mine),
            "seconds": statistics.median(r["seconds"] for r in mine),
            "eval_mean": statistics.median(r["eval_mean"] for r in mine),
        })
    return rows


def sweep_table(rows: list[dict], arguments) -> str:
    lines = ["| hidden | episodes | percentile | solved (eval >= 195) | median iterations | median episodes | "
             "median seconds | median eval mean |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        capped = f", {row['capped']} capped" if row["capped"] else ""
        lines.append(f"| {row['hidden']} | {row['episodes']} | {row['percentile']:g} | {row['solved']}/{row['runs']}"
                     f"{capped} | {row['iterations']:g} | {row['episodes_played']:g} | {row['seconds']:.1f} | "
                     f"{row['eval_mean']:.1f} |")
    lines.append(f"\nA run is capped at {arguments.iterations} iterations or {arguments.max_seconds:g} s of "
                 "training; its figures then count the cap, not a time to solve.")
    return "\n".join(lines)


def write_sweep_csv(path: str, runs: list[dict]) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(runs[0]))
        writer.writeheader()
        writer.writerows(runs)


def plot_sweep(path: str, rows: list[dict], arguments) -> None:
    """Median seconds to solve per setting, coloured by how many seeds solved."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"h{r['hidden']} e{r['episodes']} p{r['percentile']:g}" for r in rows]
    shares = [r["solved"] / r["runs"] for r in rows]
    figure, (time_axes, eval_axes) = plt.subplots(1, 2, figsize=(11, 0.35 * len(rows) + 1.8), dpi=100, sharey=True)
    colours = plt.cm.RdYlGn(shares)
    positions = np.arange(len(rows))
    time_axes.barh(positions, [r["seconds"] for r in rows], color=colours, edgecolor="black", linewidth=0.5,
                   hatch=[("//" if r["capped"] else "") for r in rows])
    time_axes.set_yticks(positions, labels)
    time_axes.invert_yaxis()
    time_axes.set_xlabel("median training seconds (hatched: some runs hit the cap)")
    eval_axes.barh(positions, [r["eval_mean"] for r in rows], color=colours, edgecolor="black", linewidth=0.5)
    eval_axes.axvline(195, color="green", linewidth=1)
    eval_axes.set_xlabel("median evaluation mean (100 episodes); colour: share of seeds solved")
    figure.suptitle("h = hidden units, e = episodes per iteration, p = percentile")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sweep"]:
        return sweep_main(argv[1:])
    settings = parse_settings(argv)
    problem = check_env(settings.env)
    if problem:
        print(f"agent_solution.py: error: --env: {problem}", file=sys.stderr)
        return 2
    try:
        run(settings)
    except ModelFileError as error:
        print(f"agent_solution.py: error: --load: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
