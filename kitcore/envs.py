"""The kit's environment, kept in one place.

The lectorial uses CartPole-v0 on purpose: 200 steps per episode, solved at an
average of 195 over 100 consecutive episodes. Gymnasium marks v0 as out of date
(v1 runs 500 steps); the grader and the lecturer's tooling make their envs
here, so that the one deprecation warning is silenced in one place, and so
that, should a future gymnasium drop CartPole-v0, the same spec is registered
below. The students' files (``agent_template.py``, ``gym_basics.py``) and the
lecture stand alone and name the id themselves; ``tests/unit/test_layout.py``
keeps them all in step.
"""

from __future__ import annotations

import warnings

import gymnasium as gym

ENV_ID = "CartPole-v0"
"""The kit's environment id: the lectorial's CartPole, 200 steps, solved at 195."""

if ENV_ID not in gym.registry:  # pragma: no cover - only on a gymnasium without v0
    gym.register(
        id=ENV_ID,
        entry_point="gymnasium.envs.classic_control.cartpole:CartPoleEnv",
        vector_entry_point="gymnasium.envs.classic_control.cartpole:CartPoleVectorEnv",
        max_episode_steps=200,
        reward_threshold=195.0,
    )

# Only this warning: "The environment CartPole-v0 is out of date. You should
# consider upgrading to version `v1`." Every other warning stays visible.
warnings.filterwarnings("ignore", message=r".*CartPole-v0 is out of date.*")


def make_env(env_id: str = ENV_ID, **kwargs) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)``, without the v0 deprecation warning."""
    return gym.make(env_id, **kwargs)
