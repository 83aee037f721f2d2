"""Worked solution: an agent that learns CartPole-v0 by the cross-entropy method.

The agent plays a batch of episodes with its current policy (a small Keras
network that turns an observation into action probabilities), keeps the best
episodes (the "elite", rewards at or above a percentile), and trains the
network to repeat the actions taken in them. Repeat until the mean reward of a
batch reaches the env's threshold (195 for CartPole-v0).

This file is ``agent_template.py`` with every TODO filled in: the same class,
the same methods, the same docstrings, in the same order. Run it:

    python agent_solution.py                 # train, evaluate 100 episodes, play
    python agent_solution.py --help          # every setting, one flag each
    python agent_solution.py sweep --help    # compare settings over several seeds

Where the live run's speed comes from: it plays each iteration's episodes side
by side on a gymnasium vector env, one network call per step for all of them
(``teaching/lockstep.py``); the class below plays one episode at a time, as the
contract says, and is what the grader grades.
"""

from __future__ import annotations

import os
import sys
import time
import warnings

# TensorFlow prints C++ start-up notes on stderr; keep warnings and errors only.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
# oneDNN reorders floating-point sums from run to run; without it the same seed
# repeats the same run exactly (and TensorFlow's start-up notice goes away).
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")

import keras  # noqa: E402
import numpy as np  # noqa: E402

ENV_ID = "CartPole-v0"
"""The lectorial's CartPole: episodes of at most 200 steps, solved at an average of 195."""
# gymnasium warns that v0 is out of date (v1 runs 500 steps); the lectorial uses
# v0 on purpose, so this one warning is silenced and every other stays visible.
warnings.filterwarnings("ignore", message=r".*CartPole-v0 is out of date.*")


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
        hidden_units, learning_rate, gradient_steps
    """

    # Design: one hidden layer of 128 ReLU units is plenty for CartPole's four
    # numbers; the lectorial's "increase the number of nodes" is this knob.
    hidden_units: int = 128
    """units in the hidden layer."""
    # Design: Adam at 0.01, the template's value; with four full-batch steps
    # per iteration (gradient_steps) that learns in about ten iterations.
    learning_rate: float = 0.01
    """Adam's learning rate."""
    # Design: gradient steps on each iteration's elite (see train).
    gradient_steps: int = 4
    """full-batch gradient steps on each iteration's elite."""

    def __init__(self, env):
        """Store the env, read its dimensions, and build the network.

        Args:
            env: a gymnasium env with a 1-D ``Box`` observation space and a
                ``Discrete`` action space, e.g. ``gymnasium.make("CartPole-v0")``.
        """
        self.env = env
        # Reading the sizes from the env (never 4 and 2) lets the same agent play
        # Acrobot (6, 3) or MountainCar (2, 3).
        self.observations = int(env.observation_space.shape[0])
        # action_space.n is a numpy.int64; Keras' Dense(units=...) wants an int.
        self.actions = int(env.action_space.n)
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
            ``model.predict`` is made for big datasets: ~57 ms per call on the
            kit's test machine, where ``model.predict_on_batch`` answers the same
            in ~0.6 ms (your machine's times differ, the ratio holds). Cast the
            probabilities to float64 and normalise them before ``np.random.choice``,
            or it may complain that they do not sum to 1.
        """
        batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)  # a batch of one observation
        probabilities = np.asarray(self.model.predict_on_batch(batch)[0], dtype=np.float64)
        # The network computes in float32; np.random.choice checks the sum in
        # float64, so normalise after the cast.
        probabilities /= probabilities.sum()
        # Draw the action, do not take the most likely one: the policy's own
        # randomness is the exploration that finds better episodes.
        return int(np.random.choice(self.actions, p=probabilities))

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
        rewards, episodes = [], []
        for _ in range(num_episodes):
            observation, _info = self.env.reset()
            steps, total_reward = [], 0.0
            while True:
                action = self.get_action(observation)
                next_observation, reward, terminated, truncated, _info = self.env.step(action)
                # Store the observation the action was chosen for, not the next one.
                steps.append((observation, action))
                total_reward += float(reward)
                observation = next_observation
                if terminated or truncated:  # the pole fell, or the 200-step limit
                    break
            rewards.append(total_reward)
            episodes.append(steps)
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
            # Design: a few full-batch gradient steps on the elite per iteration.
            # train_on_batch is one compiled step (~1.3 ms on the kit's test
            # machine), where fit builds a data pipeline at every call (~40 ms);
            # one step per iteration learns too little, many would memorise one
            # batch's luck.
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


def main(argv: list[str] | None = None) -> int:
    """The lecturer's run of the Agent above: train, evaluate, plot, play (see --help).

    The tooling (flags, the lockstep speed-up, plots, load/save, GIF, sweep)
    lives in ``teaching/``, so that this file is the lecture.
    """
    from teaching.command_line import main as command_line

    return command_line(Agent, argv)


if __name__ == "__main__":
    sys.exit(main())
