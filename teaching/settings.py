"""Every setting of a live run, in one typed object, and the command line that fills it.

Each field of ``Settings`` is one ``--kebab-case`` flag, with its type, default
and one-line docstring (shown by ``--help``). The agent's own settings are
read from the agent class handed over (``agent_settings``): each of its
class attributes that holds a number is one flag too, whose default is the
class's value and whose help is the attribute's docstring, so the class is
their one source and "increase the number of nodes" is one flag:
``python agent_solution.py --hidden-units 256`` (argparse takes ``--hidden``
for short).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import textwrap

import gymnasium as gym

from kitcore.arguments import positive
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
    agent: dict[str, int | float] = dataclasses.field(default_factory=dict)
    """the agent's class settings chosen for this run, by name (--hidden-units ...); the class's own for the rest."""


def agent_settings(agent_class: type) -> dict[str, int | float]:
    """The agent class's settings and their values: its annotated class attributes (its own or inherited) that
    hold a number, e.g. the lecture's ``hidden_units``, ``learning_rate`` and ``gradient_steps``."""
    names = [name for klass in reversed(agent_class.__mro__) for name in vars(klass).get("__annotations__", {})]
    return {name: getattr(agent_class, name) for name in dict.fromkeys(names)
            if not name.startswith("_") and type(getattr(agent_class, name, None)) in (int, float)}


positive_int = positive(int, "a positive integer", refuse_unreadable=True)
"""A count: a whole number of at least 1 ("must be a positive integer, got TEXT" for anything else)."""


def percentile_value(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be a number between 0 and 100, got {text}")
    return value


positive_float = positive(float, "a positive number", refuse_unreadable=True)
"""A positive, finite number ("must be a positive number, got TEXT" for anything else)."""


FLAG_TYPES = {
    "seed": int,
    "iterations": positive_int,
    "episodes": positive_int,
    "percentile": percentile_value,
    "eval_episodes": positive_int,
    "play_episodes": int,
    "env": str,
    "json": str,
    "plot": str,
    "save": str,
    "load": str,
    "gif": str,
}
"""How each run flag's text is read."""
AGENT_FLAG_TYPES = {int: positive_int, float: positive_float}
"""How an agent flag's text is read: a positive number, of the type of the class's value."""
AGENT_DEST = "agent."
"""Where argparse keeps an agent flag's value: apart from the run's, for ``Settings.agent``."""


def flag_of(name: str) -> str:
    """A setting's flag: ``hidden_units`` is ``--hidden-units``."""
    return "--" + name.replace("_", "-")


def build_parser(agent_class: type) -> argparse.ArgumentParser:
    """The run's flags (one per ``Settings`` field), then the agent's (one per ``agent_settings``)."""
    parser = argparse.ArgumentParser(
        description="Train a cross-entropy agent, evaluate it over 100 episodes, then watch it play.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    docs = attribute_docs(Settings)
    for field in dataclasses.fields(Settings):
        if field.name == "agent":
            continue
        if field.type in (bool, "bool"):
            parser.add_argument(flag_of(field.name), action="store_true", help=docs[field.name])
        else:
            parser.add_argument(flag_of(field.name), type=FLAG_TYPES[field.name], default=field.default,
                                help=docs[field.name])
    agent_docs = attribute_docs(agent_class)
    group = parser.add_argument_group(f"the agent's settings ({agent_class.__name__}'s class attributes)")
    for name, value in agent_settings(agent_class).items():
        group.add_argument(flag_of(name), dest=AGENT_DEST + name, metavar=name.upper(),
                           type=AGENT_FLAG_TYPES[type(value)], default=value,
                           help=agent_docs.get(name, f"the class attribute {name}."))
    return parser


def parse_settings(agent_class: type, argv: list[str] | None = None) -> Settings:
    """Turn the command line into Settings for ``agent_class``; a bad value exits with a one-line error."""
    parser = build_parser(agent_class)
    values = vars(parser.parse_args(argv))
    agent = {name[len(AGENT_DEST):]: values.pop(name) for name in list(values) if name.startswith(AGENT_DEST)}
    settings = Settings(**values, agent=agent)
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


def attribute_docs(cls: type) -> dict[str, str]:
    """The one-line docstring under each annotated class attribute of ``cls`` and its bases, for --help (none
    for a class whose source cannot be read)."""
    import ast
    import inspect

    docs = {}
    for klass in reversed(cls.__mro__[:-1]):  # a subclass's docstring wins
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body
        for statement, following in zip(body, body[1:]):
            if (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)
                    and isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
                    and isinstance(following.value.value, str)):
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
