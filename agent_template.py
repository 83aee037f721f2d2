"""Your agent: fill in the TODOs so that it learns CartPole-v0 by the cross-entropy method.

Out of the box this file is the lectorial's "ready to go" agent: it plays a
few episodes at random and prints each score.

    python agent_template.py            # play 3 episodes at random
    python agent_template.py --render   # ... in a window (needs a display)
    python -m grader                    # grade this file, method by method

Work through the TODOs in this order: ``__init__`` (the two sizes),
``generate_model``, ``get_action``, ``get_samples``, ``filter_episodes``,
``train``. Run ``python -m grader`` after each one: it tells you what works
and what to fix. ``python -m grader --check get_samples`` grades one method.

The slides use the old ``gym`` package; this kit uses ``gymnasium``, its
maintained successor. The differences that matter here:

    old gym (slides)                         gymnasium (this kit)
    observation = env.reset()                observation, info = env.reset()
    obs, reward, done, info = env.step(a)    obs, reward, terminated, truncated, info = env.step(a)
    episode over when done                   episode over when terminated or truncated
    env.render() in the loop                 gymnasium.make(..., render_mode="human")

Keep every call that trains or plays under ``if __name__ == "__main__":`` at
the bottom, so that importing this file (as the grader does) runs nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

# TensorFlow prints C++ start-up notes on stderr; keep warnings and errors only.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
# oneDNN reorders floating-point sums from run to run; without it a fixed seed
# repeats a run exactly (and TensorFlow's start-up notice goes away).
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")

import gymnasium as gym  # noqa: E402
import keras  # noqa: E402,F401  (you need it in generate_model)
import numpy as np  # noqa: E402,F401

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
        hidden_units, learning_rate
    """

    hidden_units: int = 128
    learning_rate: float = 0.01

    def __init__(self, env):
        """Store the env, read its dimensions, and build the network.

        Args:
            env: a gymnasium env with a 1-D ``Box`` observation space and a
                ``Discrete`` action space, e.g. ``gymnasium.make("CartPole-v0")``.
        """
        self.env = env
        # TODO(student): read both sizes from the env instead of hard-coding them:
        # env.observation_space.shape[0] and env.action_space.n (wrap them in int()).
        self.observations = 4
        self.actions = 2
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
        # TODO(student): build the network (a hidden layer of self.hidden_units,
        # a softmax output layer), compile it with an optimizer and a
        # cross-entropy loss, and return it. Until then there is no model and
        # get_action plays at random.
        return None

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
        if self.model is None:
            # No network yet: the lectorial's "ready to go" agent plays at random.
            return self.env.action_space.sample()
        # TODO(student): ask self.model for the action probabilities of this one
        # observation (a batch of one row: observation.reshape(1, -1)) and draw
        # one action with them.
        raise NotImplementedError("Agent.get_action")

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
        # TODO(student): play the episodes (play() below shows the loop) and
        # record every (observation, action) pair and each episode's total.
        raise NotImplementedError("Agent.get_samples")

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
        # TODO(student): compute the bound, keep the episodes at or above it and
        # stack their observations and actions into x_train and y_train.
        raise NotImplementedError("Agent.filter_episodes")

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
        # TODO(student): the cross-entropy loop: sample, filter, fit, record.
        raise NotImplementedError("Agent.train")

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
            # gymnasium: reset() returns (observation, info). The slides' old gym
            # returned the observation alone.
            observation, _info = self.env.reset()
            total_reward = 0.0
            while True:  # not range(100): CartPole-v0 episodes last up to 200 steps
                if render and self.env.render_mode not in (None, "human"):
                    self.env.render()  # "rgb_array" and friends draw only when asked
                action = self.get_action(observation)
                # gymnasium: step() returns five values. "done" is split in two:
                # terminated (the pole fell or the cart left the track) and
                # truncated (the time limit ran out). Either one ends the episode.
                observation, reward, terminated, truncated, _info = self.env.step(action)
                total_reward += float(reward)
                if terminated or truncated:
                    break
            rewards.append(total_reward)
            print(f"Scored {total_reward:.0f} in episode {episode + 1}")
        return rewards


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Play CartPole-v0 with the agent in this file.")
    parser.add_argument("--episodes", type=int, default=3, help="episodes to play (default: 3)")
    parser.add_argument("--render", action="store_true", help="show the episodes in a window (needs a display)")
    arguments = parser.parse_args(argv)
    if arguments.episodes < 1:
        parser.error(f"--episodes must be a positive integer, got {arguments.episodes}")

    env = gym.make(ENV_ID, render_mode="human" if arguments.render else None)
    env.reset(seed=int(time.time()))  # a different start each run; fix the seed to repeat one
    agent = Agent(env)
    # TODO(student): once train() works, train before playing, for example:
    # agent.train(percentile=70, num_iterations=50, num_episodes=16)
    rewards = agent.play(arguments.episodes, render=arguments.render)
    print(f"Average score over {len(rewards)} episodes: {sum(rewards) / len(rewards):.1f}")
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
