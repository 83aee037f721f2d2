"""What the child's operations are made of: runs next to student code, is trusted with nothing.

The grader's checks (``grader/checks/``) each name the operations they ask
the submission's child process to run. An operation is a plain function of a
``Child`` (the imported submission, the seed, the connection) and of plain
data; it returns plain data, and the grader's process draws every conclusion.
The env of ``get_samples`` and ``play`` lives in the grader's process and is
reached through :class:`ProxyEnv`, so the record of what really happened
cannot be touched from here.
"""

from __future__ import annotations

import copy
import io
import os
import traceback
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from grader.sandbox import wire
from kitcore.envs import make_env

OUTPUT_KEPT = 4000
"""Characters of a submission's printed output kept per operation."""


class InputCalled(Exception):
    """The submission called input(); there is no keyboard when grading."""


def no_input(prompt: object = "") -> str:
    raise InputCalled(f"input({prompt!r}) was called")


class BoundedOutput(io.TextIOBase):
    """A stdout that keeps the first characters and counts the rest."""

    def __init__(self) -> None:
        self.kept: list[str] = []
        self.kept_chars = 0
        self.total_chars = 0

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        text = str(text)
        self.total_chars += len(text)
        if self.kept_chars < OUTPUT_KEPT:
            piece = text[: OUTPUT_KEPT - self.kept_chars]
            self.kept.append(piece)
            self.kept_chars += len(piece)
        return len(text)

    def text(self) -> str:
        return "".join(self.kept)


class Channel:
    """The connection to the grader, speaking :mod:`grader.sandbox.wire`."""

    def __init__(self, connection) -> None:
        self.connection = connection

    def send(self, message: Any) -> None:
        self.connection.send_bytes(wire.dumps(message))

    def receive(self) -> Any:
        return wire.loads(self.connection.recv_bytes())


class RemoteEnvError(Exception):
    """The grader's env refused a call (an invalid action, step before reset...)."""


class ProxyEnv:
    """A gymnasium env whose every reset and step happens in the grader's process.

    It carries the real env's spaces and spec, so a submission cannot tell it
    from ``gymnasium.make`` except that nothing it does to gymnasium in its own
    process changes what the grader records.
    """

    def __init__(self, channel: Channel, handle: int, description: dict):
        self._channel = channel
        self._handle = handle
        self.observation_space = gym.spaces.Box(
            low=description["low"], high=description["high"], dtype=description["low"].dtype
        )
        self.action_space = gym.spaces.Discrete(int(description["n"]))
        self.spec = gym.spec(description["id"]) if description["id"] else None
        if self.spec is not None and description.get("max_episode_steps") is not None:
            self.spec = copy.copy(self.spec)
            self.spec.max_episode_steps = description["max_episode_steps"]
        self.render_mode = None
        self.metadata = {"render_modes": []}
        self.reward_range = (-float("inf"), float("inf"))

    def _call(self, method: str, *arguments: Any) -> Any:
        self._channel.send(("env", self._handle, method, list(arguments)))
        kind, value = self._channel.receive()
        if kind == "env_error":
            raise RemoteEnvError(value)
        return value

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = self._call("reset", seed)
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self._call("step", action)
        return observation, reward, terminated, truncated, info

    def render(self):
        return None  # no frames when grading: play(render=True) still runs

    def close(self) -> None:
        pass

    @property
    def unwrapped(self):
        return self

    def __str__(self) -> str:
        return f"<ProxyEnv {self.spec.id if self.spec else '?'}>"


class Child:
    """The child's side of one submission: its module, the grader's seed, the agents kept between operations."""

    def __init__(self, channel: Channel, path: str, seed: int):
        self.channel = channel
        self.path = os.path.abspath(path)
        self.seed = seed
        self.module = None
        self.agents: dict[int, Any] = {}
        self.samplers: dict[int, Any] = {}
        self.recorders: dict[int, Any] = {}
        """Per agent kept between operations: the grader's sampler and the env that counts its episodes."""
        self.operations: dict[str, Callable] = {}
        """What the grader may ask this child to run, by key (grader.sandbox.worker.resolve_operations)."""
        self.init_failure: dict | None = None
        """Why the student's __init__ could not build the agent of the current operation (then it was built bare)."""

    def agent_class(self):
        return getattr(self.module, "Agent")

    def prepared_agent(self, observations: int, actions: int, model=None, env=None):
        """The agent a check of one method runs on: as the student's own __init__ builds it, then the grader's
        env, sizes and model put in place.

        Whatever else __init__ sets (a random generator, hyperparameters, extra
        names for the sizes) stays, so a correct agent in any style works. It
        is built on a local env of the same sizes, never on ``env`` (the
        grader's recorded env, which must see only the method's own resets).
        Only when __init__ itself fails is the agent built without it; the
        failure is kept in ``init_failure`` and the check says so.
        """
        agent_class = self.agent_class()
        try:
            agent = agent_class(env_of_size(observations, actions))
        except (Exception, SystemExit) as error:  # noqa: BLE001 - the init check reports it in full
            self.init_failure = self.init_failure or describe_error(error, self.path)
            agent = object.__new__(agent_class)
        agent.env = env if env is not None else env_of_size(observations, actions)
        agent.observations = observations
        agent.actions = actions
        agent.model = model
        return agent

    def seed_everything(self, seed: int) -> None:
        import keras

        keras.utils.set_random_seed(seed)

    def known_model(self, num_inputs: int, num_actions: int, logits_bias, logits_per_input=None):
        """A softmax model whose probabilities the grader sets: the yardstick for get_action."""
        import keras

        model = keras.Sequential([keras.Input((num_inputs,)), keras.layers.Dense(num_actions, activation="softmax")])
        kernel = np.zeros((num_inputs, num_actions), dtype=np.float32)
        if logits_per_input is not None:
            kernel[0] = np.asarray(logits_per_input, dtype=np.float32)
        model.layers[-1].set_weights([kernel, np.asarray(logits_bias, dtype=np.float32)])
        return model


SIZED_ENVS = {(4, 2): "CartPole-v0", (6, 3): "Acrobot-v1", (2, 3): "MountainCar-v0"}
"""gymnasium's envs of the sizes the checks use; any other size gets a SizedEnv."""


def env_of_size(observations: int, actions: int):
    """An env with a (observations,) Box observation and ``actions`` Discrete actions, to build an Agent on."""
    if (observations, actions) in SIZED_ENVS:
        return make_env(SIZED_ENVS[(observations, actions)])
    return SizedEnv(observations, actions)


class SizedEnv(gym.Env):
    """A stand-in env of given sizes (no gymnasium env has them): random observations, ten steps an episode."""

    def __init__(self, observations: int, actions: int):
        self.observation_space = gym.spaces.Box(low=-1.0, high=1.0, shape=(observations,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(actions)
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.steps = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.steps += 1
        return self.observation_space.sample(), 1.0, False, self.steps >= 10, {}


def operation(function: Callable | None = None, *, reseed: bool = True):
    """Mark a function as an operation the child runs: ``function(child, **arguments) -> plain data``.

    ``reseed``: seed Python, NumPy and TensorFlow from the grader's seed before
    it runs, so that the same seed gives the same report (off for the
    operations that continue a training and must not repeat its draws).
    """
    def mark(function: Callable) -> Callable:
        function.reseed = reseed
        return function

    return mark(function) if function is not None else mark


@operation
def describe_submission(child: Child, methods: list[str]) -> dict:
    """What the file defines: its classes, and of the Agent class the contract's ``methods`` and its own."""
    import inspect

    classes = sorted(name for name, value in vars(child.module).items() if inspect.isclass(value)
                     and getattr(value, "__module__", None) == child.module.__name__)
    agent = getattr(child.module, "Agent", None)
    if not inspect.isclass(agent):
        return {"has_agent": False, "classes": classes}
    found = {}
    for name in methods:
        function = getattr(agent, name, None)
        if function is None or (name == "__init__" and function is object.__init__):
            continue
        try:
            source = inspect.getsource(function)
        except (OSError, TypeError):
            source = ""
        try:
            parameters = [p.name for p in inspect.signature(function).parameters.values()
                          if p.default is inspect.Parameter.empty
                          and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        except (TypeError, ValueError):
            parameters = []
        found[name] = {"todo": "TODO(student)" in source, "required": parameters}
    own = sorted(name for name, value in vars(agent).items() if callable(value) and not name.startswith("__"))
    return {"has_agent": True, "classes": classes, "methods": found, "defined": own}


def describe_number(value) -> dict:
    return {"type": type(value).__name__, "value": value if isinstance(value, (int, float, str)) or value is None
            else try_int(value)}


def try_int(value):
    try:
        return int(value)
    except (TypeError, ValueError, OverflowError):
        return repr(value)[:100]


def describe_action(action) -> dict | int:
    """An action as data: a plain int when it is one, else what it was."""
    if isinstance(action, (bool, np.bool_)):
        return {"bad": f"a bool ({action!r})"}
    if isinstance(action, (int, np.integer)):
        return int(action)
    if isinstance(action, np.ndarray):
        return {"bad": f"a numpy array of shape {action.shape} ({np.array2string(action, threshold=6)})"}
    if isinstance(action, float):
        return {"bad": f"a float ({action!r})"}
    return {"bad": f"{type(action).__name__} ({str(action)[:80]})"}


def type_text(value) -> str:
    if isinstance(value, tuple):
        return f"a tuple of {len(value)} ({', '.join(type(item).__name__ for item in value)})"
    text = repr(value)
    return f"{type(value).__name__}: {text[:120]}"


shown_as: dict[str, str] = {}
"""The file's name as the student knows it, for the copy the child runs (an unprivileged child's readable copy)."""


def describe_error(error: BaseException, path: str) -> dict:
    """The exception, with only the student's frames of its traceback."""
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if os.path.abspath(frame.filename) == path]
    lines = "".join(traceback.format_list(frames[-6:]))
    for copied, original in shown_as.items():
        lines = lines.replace(copied, original)
    # TensorFlow's messages run to pages; the first lines say what happened.
    message = "\n".join(str(error).strip().splitlines()[:3])[:600]
    kind = "error"
    if isinstance(error, NotImplementedError):
        kind = "not_implemented"
    elif isinstance(error, SystemExit):
        kind = "exit"
        message = f"sys.exit({error.code!r})"
    elif isinstance(error, InputCalled):
        kind = "input"
    elif isinstance(error, RemoteEnvError):
        kind = "env"
    elif isinstance(error, KeyboardInterrupt):
        kind = "interrupted"
    described = {"type": type(error).__name__, "message": message[:1000], "traceback": lines, "kind": kind,
                 "in_student_code": bool(frames), "functions": [frame.name for frame in frames],
                 "line": (frames[-1].line or "").strip() if frames else ""}
    if isinstance(error, AttributeError) and getattr(error, "obj", None) is not None:
        # 'Agent' object has no attribute 'rng': the name, and whether it was asked of the agent
        described["attribute"] = {"name": str(getattr(error, "name", "") or ""),
                                  "of": [cls.__name__ for cls in type(error.obj).__mro__]}
    return described


