"""The kit's environment, kept in one place.

The lectorial uses CartPole-v0 on purpose: 200 steps per episode, solved at an
average of 195 over 100 consecutive episodes. Gymnasium marks v0 as out of date
(v1 runs 500 steps); the template, the solution and the grader all make their
envs here, so that the one deprecation warning is silenced in one place, and
so that, should a future gymnasium drop CartPole-v0, the same spec is
registered below with no change anywhere else.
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


def make_vector_env(env_id: str = ENV_ID, num_envs: int = 16) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id`` stepping in lockstep.

    CartPole has a native NumPy implementation of the whole batch
    (``vector_entry_point``); other envs fall back to a loop over copies
    (``SyncVectorEnv``). Either way one ``step`` call advances every copy.
    """
    return gym.make_vec(env_id, num_envs=num_envs)


def save_gif(frames, path: str, fps: int) -> int:
    """Write rgb_array frames as one looping GIF (Pillow, which matplotlib brings); returns the count."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return len(images)
