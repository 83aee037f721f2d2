"""Where the live run's speed comes from: an iteration's episodes played side by side.

A network call costs about the same for 1 row as for 64 (``predict_on_batch``
~0.6 ms here either way), so playing the batch's episodes in lockstep on a
gymnasium vector env (``gymnasium.make_vec``; CartPole has a native NumPy
implementation of the whole batch) divides the cost per step by the number of
copies. And a network of ``Dense`` layers is a few matrix products: computed
with NumPy from its current weights (read once per batch: they change only
when the agent fits), one step of 64 episodes costs ~0.02 ms instead of a
TensorFlow call; any other network is asked with ``predict_on_batch``.

The lecture's ``Agent`` plays one episode at a time, as the contract says;
``live_agent_class`` makes a subclass of it whose ``get_samples`` plays in
lockstep, with the run's settings as class attributes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from kitcore.policy import policy_of, sample_actions
from teaching.fitting import trace_once


def live_agent_class(agent_class: type, **chosen) -> type:
    """A subclass of ``agent_class`` with the chosen settings, sampling in lockstep when given a vector env.

    ``chosen``: class settings by name (``hidden_units=8``); the class's own
    values stand for the rest. They are the subclass's own class attributes,
    so nothing is set on ``agent_class`` itself and one run's settings never
    leak into the next; a name the class does not have is a TypeError, not a
    setting silently ignored.
    """
    unknown = sorted(name for name in chosen if not hasattr(agent_class, name))
    if unknown:
        raise TypeError(f"{agent_class.__name__} has no setting {', '.join(unknown)}")

    class LiveAgent(agent_class):
        """The lecture's Agent with the run's settings; lockstep sampling when given a vector env."""

        def __init__(self, env, vector_env: gym.vector.VectorEnv | None = None):
            # The lecture's __init__ reads the sizes of one env; the copies of
            # the vector env are of the same kind.
            super().__init__(env)
            self.vector_env = vector_env

        def generate_model(self, num_input_dim, num_output_dim):
            # The lecture's network, its gradient steps traced once (teaching/fitting.py).
            return trace_once(super().generate_model(num_input_dim, num_output_dim))

        def get_samples(self, num_episodes):
            if self.vector_env is None:
                return super().get_samples(num_episodes)
            return play_in_lockstep(self, self.vector_env, num_episodes)

    for name, value in chosen.items():
        setattr(LiveAgent, name, value)
    return LiveAgent


def play_in_lockstep(agent, vector_env: gym.vector.VectorEnv, num_episodes: int):
    """``get_samples`` on a vector env: ``(rewards, episodes)`` as the contract says, one model call per step.

    Each copy plays one episode per round; the round ends when its longest
    episode ends, and the copies that finished earlier are ignored meanwhile
    (their automatic resets are not recorded).
    """
    num_copies = vector_env.num_envs
    policy = policy_of(agent.model)  # the model does not change while it plays
    rewards, episodes = [], []
    while len(episodes) < num_episodes:
        # Take the first copies of the last round, never the first to finish:
        # choosing by finishing order would favour short episodes.
        playing = min(num_copies, num_episodes - len(episodes))
        observations, _infos = vector_env.reset()
        observations = np.array(observations, dtype=np.float32)  # our own copy, kept until the round ends
        seen, chosen = [], []  # per step: every copy's observation and action
        lengths = np.zeros(playing, dtype=int)
        totals = np.zeros(playing)
        running = np.ones(playing, dtype=bool)
        while running.any():
            actions = sample_actions(policy(observations))
            next_observations, step_rewards, terminated, truncated, _infos = vector_env.step(actions)
            seen.append(observations[:playing])
            chosen.append(actions[:playing])
            lengths += running  # a copy's episode is its steps while it runs
            totals += np.where(running, step_rewards[:playing], 0.0)
            running &= ~(terminated[:playing] | truncated[:playing])
            observations = np.array(next_observations, dtype=np.float32)  # our own copy
        rewards.extend(float(total) for total in totals)
        episodes.extend(episode_steps(np.stack(seen, axis=1), np.stack(chosen, axis=1), lengths))
    return rewards, episodes


def episode_steps(observations: np.ndarray, actions: np.ndarray, lengths: np.ndarray) -> list[list[tuple]]:
    """Each copy's episode as the contract's list of (observation, action) pairs, from the round's arrays.

    ``observations`` (copies, steps, d) and ``actions`` (copies, steps) hold
    every step of the round; copy ``i``'s episode is its first ``lengths[i]``.
    """
    return [list(zip(observations[copy, :length], actions[copy, :length].tolist()))
            for copy, length in enumerate(lengths.tolist())]
