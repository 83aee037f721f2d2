"""Every setting of a live run, in one typed object, and the command line that fills it.

Each field of ``Settings`` is one ``--kebab-case`` flag, with its type, default
and one-line docstring (shown by ``--help``), so "increase the number of nodes"
is one flag: ``python agent_solution.py --hidden 256``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os

import gymnasium as gym

from kitcore.envs import ENV_ID, make_env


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
    docs = field_docs()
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


def field_docs() -> dict[str, str]:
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
