"""The child process: imports a submission and runs the grader's requests on it.

Everything here runs next to student code and is trusted with nothing: it
answers requests ("operations") with plain data, and the grader's process
draws every conclusion. The env of ``get_samples`` and ``play`` lives in the
grader's process and is reached through :class:`ProxyEnv`, so the record of
what really happened cannot be touched from here.
"""

from __future__ import annotations

import builtins
import copy
import importlib.util
import io
import os
import sys
import time
import traceback
from typing import Any, Callable

from grader import wire

OUTPUT_KEPT = 4000
"""Characters of a submission's printed output kept per operation."""


class InputCalled(Exception):
    """The submission called input(); there is no keyboard when grading."""


def _no_input(prompt: object = "") -> str:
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
    """The connection to the grader, speaking :mod:`grader.wire`."""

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
        import gymnasium as gym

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
        self.render_calls = 0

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
        self.render_calls += 1
        return None

    def close(self) -> None:
        pass

    @property
    def unwrapped(self):
        return self

    def __str__(self) -> str:
        return f"<ProxyEnv {self.spec.id if self.spec else '?'}>"


class Worker:
    """Loads the submission once and answers the grader's operations."""

    def __init__(self, channel: Channel, path: str, seed: int):
        self.channel = channel
        self.path = os.path.abspath(path)
        self.seed = seed
        self.module = None
        self.agents: dict[int, Any] = {}

    # -- helpers -----------------------------------------------------------

    def agent_class(self):
        return getattr(self.module, "Agent")

    def bare_agent(self, env, observations: int, actions: int, model=None):
        """An Agent whose __init__ did not run: a check of one method needs no other."""
        agent = object.__new__(self.agent_class())
        agent.env = env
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
        import numpy as np

        model = keras.Sequential([keras.Input((num_inputs,)), keras.layers.Dense(num_actions, activation="softmax")])
        kernel = np.zeros((num_inputs, num_actions), dtype=np.float32)
        if logits_per_input is not None:
            kernel[0] = np.asarray(logits_per_input, dtype=np.float32)
        model.layers[-1].set_weights([kernel, np.asarray(logits_bias, dtype=np.float32)])
        return model

    def probabilities(self, model, observations):
        import numpy as np

        return np.asarray(model.predict_on_batch(np.asarray(observations, dtype=np.float32)), dtype=np.float64)

    # -- operations ----------------------------------------------------------

    def op_describe(self) -> dict:
        """What the file defines: the Agent class and its methods."""
        import inspect

        classes = sorted(name for name, value in vars(self.module).items() if inspect.isclass(value)
                         and getattr(value, "__module__", None) == self.module.__name__)
        agent = getattr(self.module, "Agent", None)
        if not inspect.isclass(agent):
            return {"has_agent": False, "classes": classes}
        methods = {}
        for name in ("__init__", "generate_model", "get_action", "get_samples", "filter_episodes", "train", "play"):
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
            methods[name] = {"todo": "TODO(student)" in source, "required": parameters}
        own = sorted(name for name, value in vars(agent).items() if callable(value) and not name.startswith("__"))
        return {"has_agent": True, "classes": classes, "methods": methods, "defined": own}

    def op_init(self, env_id: str) -> dict:
        """Agent(env) with generate_model replaced by a recorder: __init__ on its own."""
        import keras

        from grader.envs import make_env

        calls = []
        grader_model = keras.Sequential([keras.Input((1,)), keras.layers.Dense(1)])

        class InitProbe(self.agent_class()):
            def generate_model(probe_self, *arguments, **keywords):
                calls.append({"args": [_describe_number(value) for value in arguments],
                              "kwargs": {key: _describe_number(value) for key, value in keywords.items()}})
                return grader_model

        env = make_env(env_id)
        env.reset(seed=self.seed)
        agent = InitProbe(env)
        return {
            "env_is_self_env": getattr(agent, "env", None) is env,
            "observations": _describe_number(getattr(agent, "observations", None)),
            "actions": _describe_number(getattr(agent, "actions", None)),
            "calls": calls,
            "model_is_returned": getattr(agent, "model", None) is grader_model,
            "has_model": hasattr(agent, "model"),
        }

    def op_generate_model(self, num_inputs: int, num_actions: int) -> dict:
        """Build a model for (num_inputs, num_actions) and probe it."""
        import keras
        import numpy as np

        from grader.envs import make_env

        agent = self.bare_agent(make_env(), num_inputs, num_actions)
        model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
        result: dict[str, Any] = {"type": type(model).__name__, "is_keras": isinstance(model, keras.Model)}
        if model is None or not isinstance(model, keras.Model):
            return result
        rng = np.random.default_rng(self.seed)
        inputs = np.concatenate([rng.normal(size=(6, num_inputs)), 10 * rng.normal(size=(2, num_inputs))]).astype(np.float32)
        outputs = np.asarray(model.predict_on_batch(inputs))
        result["output_shape"] = list(outputs.shape)
        result["outputs"] = outputs.astype(np.float64)
        result["input_shape"] = _shape_or_none(model, "input_shape")
        result["declared_output_shape"] = _shape_or_none(model, "output_shape")
        result["compiled"] = bool(getattr(model, "compiled", False)) and getattr(model, "optimizer", None) is not None
        loss = getattr(model, "loss", None)
        result["loss"] = loss if isinstance(loss, str) else getattr(loss, "name", None) or getattr(loss, "__name__", None) or type(loss).__name__
        if not result["compiled"] or outputs.shape != (len(inputs), num_actions):
            return result
        # Trainable: fit towards "always the last action" and see it become likelier.
        x = rng.normal(size=(64, num_inputs)).astype(np.float32)
        labels = {"integer": np.full(64, num_actions - 1, dtype=np.int64),
                  "one-hot": np.eye(num_actions, dtype=np.float32)[np.full(64, num_actions - 1)]}
        before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
        errors = {}
        for attempt, (name, y) in enumerate(labels.items()):
            if attempt:  # a failed first fit can leave the model's compiled step unusable: a fresh model
                model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
                before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
            try:
                for _ in range(30):
                    model.train_on_batch(x, y)
            except Exception as error:  # the other label format may still work
                errors[name] = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:300]}" if str(error).strip() else type(error).__name__
                continue
            after = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
            result.update(label_format=name, before=before, after=after)
            break
        result["fit_errors"] = errors
        return result

    def op_get_action(self, calls_per_case: int, time_budget: float) -> dict:
        """Draw actions with known models, for a frequency test in the grader."""
        import numpy as np

        from grader.envs import make_env

        rng = np.random.default_rng(self.seed)
        model_a = self.known_model(4, 2, np.log([0.2, 0.8]), logits_per_input=[1.0, -1.0])
        model_b = self.known_model(4, 2, np.log([0.6, 0.4]))
        model_c = self.known_model(6, 3, np.log([0.15, 0.25, 0.6]))
        agent = self.bare_agent(make_env(), 4, 2, model_a)
        zero = np.zeros(4, dtype=np.float32)
        shifted = np.array([1.2, 0.0, 0.0, 0.0], dtype=np.float32)
        # Time per call first, after a few warm-up calls (the first ones compile
        # TensorFlow functions), so that a slow agent gets fewer draws. The
        # draws come in three fixed sizes, so the same file gets the same report.
        for _ in range(3):
            agent.get_action(zero)
        start = time.perf_counter()
        timing_calls = 10
        for _ in range(timing_calls):
            agent.get_action(zero)
        seconds_per_call = (time.perf_counter() - start) / timing_calls
        affordable = time_budget / 5 / max(seconds_per_call, 1e-6)
        if affordable < 100:  # even the smallest test would overrun its time: report the speed alone
            return {"seconds_per_call": seconds_per_call, "draws": 0, "cases": [], "too_slow": True}
        draws = next(size for size in (calls_per_case, 300, 100) if size <= affordable)

        def retrain_b():
            # "retrained": new weights in the same model object
            layer = model_b.layers[-1]
            kernel, _bias = layer.get_weights()
            layer.set_weights([kernel, np.log([0.35, 0.65]).astype(np.float32)])

        cases = [
            ("model A, observation 0", lambda: None, model_a, 4, 2, zero),
            ("model A, another observation", lambda: None, model_a, 4, 2, shifted),
            ("model B swapped in", lambda: setattr(agent, "model", model_b), model_b, 4, 2, zero),
            ("model B retrained", retrain_b, model_b, 4, 2, zero),
            ("3 actions, 6 observations", lambda: _set(agent, model=model_c, observations=6, actions=3,
                                                          env=make_env("Acrobot-v1")), model_c, 6, 3,
             rng.normal(size=6).astype(np.float32) * 0.1),
        ]
        results = []
        for name, prepare, model, _inputs, num_actions, observation in cases:
            prepare()
            probabilities = self.probabilities(model, observation[None])[0]
            actions = []
            case = {"case": name, "probabilities": probabilities, "actions": actions, "num_actions": num_actions}
            try:
                for _ in range(draws):
                    actions.append(_describe_action(agent.get_action(observation.copy())))
            except Exception as error:  # one case's error must not hide what the other cases show
                case["error"] = describe_error(error, self.path)
            results.append(case)
        return {"seconds_per_call": seconds_per_call, "draws": draws, "cases": results}

    def op_get_samples(self, env_handle: int, description: dict, num_episodes: int, policy: str = "random") -> dict:
        """get_samples on the grader's env, with a recording get_action.

        The recorder plays at random, or ("balance") pushes the cart towards
        the side the pole leans to, which keeps CartPole up for 200 steps.
        """
        import numpy as np

        proxy = ProxyEnv(self.channel, env_handle, description)
        num_actions = int(description["n"])
        num_inputs = int(description["low"].shape[0])
        model = self.known_model(num_inputs, num_actions, np.zeros(num_actions))
        agent = self.bare_agent(proxy, num_inputs, num_actions, model)
        rng = np.random.default_rng(self.seed)
        asked = []

        def recording_get_action(observation):
            if policy == "balance" and isinstance(observation, np.ndarray) and observation.shape == (4,):
                action = int(observation[2] + 0.5 * observation[3] > 0)
            else:
                action = int(rng.integers(num_actions))
            asked.append({"observation": _describe_observation(observation), "action": action})
            return action

        agent.get_action = recording_get_action
        returned = agent.get_samples(num_episodes)
        return {"returned": _describe_samples(returned), "asked": asked}

    def op_filter_episodes(self, rewards, episodes, percentile, num_inputs, num_actions) -> dict:
        import numpy as np

        from grader.envs import make_env

        agent = self.bare_agent(make_env(), num_inputs, num_actions)
        pristine = copy.deepcopy((rewards, episodes))
        returned = agent.filter_episodes(rewards, episodes, percentile)
        unchanged = _deep_equal(pristine, (rewards, episodes))
        if not isinstance(returned, (tuple, list)) or len(returned) != 3:
            return {"shape_error": _type_text(returned), "unchanged": unchanged}
        x_train, y_train, bound = returned
        described = {}
        for name, value in (("x_train", x_train), ("y_train", y_train)):
            try:
                described[name] = np.asarray(value, dtype=np.float64)
                described[name + "_type"] = type(value).__name__
            except (TypeError, ValueError) as error:
                described[name] = None
                described[name + "_type"] = f"{type(value).__name__} ({error})"
        try:
            described["bound"] = float(bound)
        except (TypeError, ValueError):
            described["bound"] = None
        described["bound_type"] = type(bound).__name__
        described["unchanged"] = unchanged
        return described

    def op_new_agent(self, handle: int, env_id: str, seed: int) -> dict:
        """A fresh Agent(env) on a local env, kept for train rounds and evaluation."""
        from grader.envs import make_env

        self.seed_everything(seed)
        env = make_env(env_id)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        self.agents[handle] = self.agent_class()(env)
        return {"model": type(getattr(self.agents[handle], "model", None)).__name__}

    def op_train_round(self, handle: int, percentile: float, num_iterations: int, num_episodes: int) -> dict:
        agent = self.agents[handle]
        start = time.perf_counter()
        returned = agent.train(percentile=percentile, num_iterations=num_iterations, num_episodes=num_episodes)
        seconds = time.perf_counter() - start
        return {"returned": _describe_train_result(returned), "seconds": seconds}

    def op_act(self, handle: int, observations) -> dict:
        """get_action for each observation of a batch of the grader's episodes."""
        agent = self.agents[handle]
        return {"actions": [_describe_action(agent.get_action(observation)) for observation in observations]}

    def op_play(self, env_handle: int, description: dict, num_episodes: int) -> dict:
        import numpy as np

        proxy = ProxyEnv(self.channel, env_handle, description)
        num_actions = int(description["n"])
        num_inputs = int(description["low"].shape[0])
        model = self.known_model(num_inputs, num_actions, np.log(np.full(num_actions, 1.0 / num_actions)),
                                 logits_per_input=np.linspace(-1, 1, num_actions))
        agent = self.bare_agent(proxy, num_inputs, num_actions, model)
        weights_before = [w.copy() for w in model.get_weights()]
        rng = np.random.default_rng(self.seed)
        asked = []

        def recording_get_action(observation):
            action = int(rng.integers(num_actions))
            asked.append(action)
            return action

        agent.get_action = recording_get_action
        returned = agent.play(num_episodes)
        same_model = agent.model is model
        unchanged = same_model and all(np.array_equal(a, b) for a, b in zip(weights_before, model.get_weights()))
        return {"returned": _describe_rewards(returned), "model_unchanged": unchanged, "same_model": same_model,
                "get_action_calls": len(asked), "render_calls": proxy.render_calls}

    # -- the loop ------------------------------------------------------------

    def run_operation(self, name: str, arguments: dict) -> dict:
        """Run one operation with its output captured; never raises."""
        method: Callable = getattr(self, "op_" + name)
        output = BoundedOutput()
        saved = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = output
        start = time.perf_counter()
        result: dict[str, Any] = {}
        try:
            if "seed" not in arguments and name not in ("act", "train_round"):
                self.seed_everything(self.seed)
            result["value"] = method(**arguments)
        except BaseException as error:  # noqa: BLE001 - student code may raise anything, SystemExit too
            result["error"] = describe_error(error, self.path)
        finally:
            sys.stdout, sys.stderr = saved
        result["seconds"] = time.perf_counter() - start
        result["output"] = output.text()
        result["output_chars"] = output.total_chars
        return result

    def serve(self) -> None:
        while True:
            try:
                message = self.channel.receive()
            except EOFError:
                return
            kind, name, arguments = message
            if kind == "stop":
                return
            self.channel.send(("result", self.run_operation(name, arguments)))


def _set(agent, **attributes) -> None:
    for name, value in attributes.items():
        setattr(agent, name, value)


def _describe_number(value) -> dict:
    return {"type": type(value).__name__, "value": value if isinstance(value, (int, float, str)) or value is None
            else _try_int(value)}


def _try_int(value):
    try:
        return int(value)
    except (TypeError, ValueError, OverflowError):
        return repr(value)[:100]


def _describe_action(action) -> dict | int:
    """An action as data: a plain int when it is one, else what it was."""
    import numpy as np

    if isinstance(action, (bool, np.bool_)):
        return {"bad": f"a bool ({action!r})"}
    if isinstance(action, (int, np.integer)):
        return int(action)
    if isinstance(action, np.ndarray):
        return {"bad": f"a numpy array of shape {action.shape} ({np.array2string(action, threshold=6)})"}
    if isinstance(action, float):
        return {"bad": f"a float ({action!r})"}
    return {"bad": f"{type(action).__name__} ({str(action)[:80]})"}


def _describe_observation(observation):
    import numpy as np

    if isinstance(observation, np.ndarray) and observation.dtype.kind in "fiu":
        return observation.copy()
    return {"bad": _type_text(observation)}


def _type_text(value) -> str:
    if isinstance(value, tuple):
        return f"a tuple of {len(value)} ({', '.join(type(item).__name__ for item in value)})"
    text = repr(value)
    return f"{type(value).__name__}: {text[:120]}"


def _describe_samples(returned) -> dict:
    import numpy as np

    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": f"returned {_type_text(returned)}, not a tuple (rewards, episodes)"}
    rewards, episodes = returned
    try:
        reward_values = [float(value) for value in rewards]
    except (TypeError, ValueError):
        return {"error": f"rewards is {_type_text(rewards)}, not a sequence of numbers"}
    described = []
    try:
        for steps in episodes:
            episode = []
            for step in steps:
                if not isinstance(step, (tuple, list)) or len(step) != 2:
                    return {"error": f"a step of an episode is {_type_text(step)}, not an (observation, action) pair"}
                observation, action = step
                episode.append([_describe_observation(np.asarray(observation) if isinstance(observation, list) else observation),
                                _describe_action(action)])
            described.append(episode)
    except TypeError as error:
        return {"error": f"episodes is not a list of lists of steps ({error})"}
    return {"rewards": reward_values, "episodes": described}


def _describe_rewards(returned):
    if returned is None:
        return {"error": "returned None"}
    try:
        return {"rewards": [float(value) for value in returned]}
    except (TypeError, ValueError):
        return {"error": f"returned {_type_text(returned)}, not a list of numbers"}


def _describe_train_result(returned) -> dict:
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": f"returned {_type_text(returned)}, not a tuple (reward_means, reward_bounds)"}
    try:
        return {"means": [float(v) for v in returned[0]], "bounds": [float(v) for v in returned[1]]}
    except (TypeError, ValueError):
        return {"error": "reward_means and reward_bounds must be sequences of numbers"}


def _deep_equal(first, second) -> bool:
    import numpy as np

    if isinstance(first, np.ndarray) or isinstance(second, np.ndarray):
        return isinstance(first, np.ndarray) and isinstance(second, np.ndarray) and first.shape == second.shape \
            and np.array_equal(first, second)
    if isinstance(first, (list, tuple)):
        return type(first) is type(second) and len(first) == len(second) and all(
            _deep_equal(a, b) for a, b in zip(first, second))
    return first == second


def _shape_or_none(model, attribute: str):
    try:
        shape = getattr(model, attribute)
    except Exception:  # subclassed models have no static shapes
        return None
    return [None if n is None else int(n) for n in shape] if isinstance(shape, tuple) else None


def describe_error(error: BaseException, path: str) -> dict:
    """The exception, with only the student's frames of its traceback."""
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if os.path.abspath(frame.filename) == path]
    lines = "".join(traceback.format_list(frames[-6:]))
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
        kind = "interrupt"
    return {"type": type(error).__name__, "message": message[:1000], "traceback": lines, "kind": kind,
            "in_student_code": bool(frames)}


def _load_submission(path: str) -> tuple[Any, dict]:
    """Import the file, counting what it does while importing."""
    import gymnasium as gym
    import keras

    counts = {"steps": 0, "fits": 0}
    original_make = gym.make
    original_fit, original_train = keras.Model.fit, keras.Model.train_on_batch

    class CountingWrapper(gym.Wrapper):
        def step(self, action):
            counts["steps"] += 1
            return self.env.step(action)

    def counting_make(*arguments, **keywords):
        return CountingWrapper(original_make(*arguments, **keywords))

    def counting_fit(model, *arguments, **keywords):
        counts["fits"] += 1
        return original_fit(model, *arguments, **keywords)

    def counting_train(model, *arguments, **keywords):
        counts["fits"] += 1
        return original_train(model, *arguments, **keywords)

    gym.make, keras.Model.fit, keras.Model.train_on_batch = counting_make, counting_fit, counting_train
    start = time.perf_counter()
    try:
        spec = importlib.util.spec_from_file_location("submission", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules["submission"] = module
        spec.loader.exec_module(module)
    finally:
        gym.make, keras.Model.fit, keras.Model.train_on_batch = original_make, original_fit, original_train
    counts["seconds"] = time.perf_counter() - start
    return module, counts


def main(connection, path: str, seed: int, kit_root: str) -> None:
    """Entry point of the child process (started with the spawn method)."""
    os.environ["TF_CPP_MIN_LOG_LEVEL"] = "3"
    os.environ["TF_ENABLE_ONEDNN_OPTS"] = "0"
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.pop("DISPLAY", None)
    # Output below the Python level (C libraries, os.write) goes nowhere; the
    # Python-level output is captured per operation.
    devnull = os.open(os.devnull, os.O_RDWR)
    for descriptor in (0, 1, 2):
        try:
            os.dup2(devnull, descriptor)
        except OSError:
            pass
    sys.stdin = open(os.devnull, encoding="utf-8")
    builtins.input = _no_input
    if kit_root not in sys.path:
        sys.path.insert(0, kit_root)
    submission_folder = os.path.dirname(os.path.abspath(path))
    if submission_folder not in sys.path:
        sys.path.insert(1, submission_folder)
    channel = Channel(connection)
    output = BoundedOutput()
    sys.stdout = sys.stderr = output
    import warnings

    warnings.simplefilter("ignore")
    try:
        import tensorflow as tf

        tf.config.threading.set_inter_op_parallelism_threads(1)
        tf.config.threading.set_intra_op_parallelism_threads(1)
    except Exception:  # the import error is reported when the submission needs it
        pass
    worker = Worker(channel, path, seed)
    load: dict[str, Any] = {}
    start = time.perf_counter()
    try:
        worker.module, counts = _load_submission(path)
        load["counts"] = counts
    except BaseException as error:  # noqa: BLE001 - a syntax error or a sys.exit at import time
        load["error"] = describe_error(error, os.path.abspath(path))
        if isinstance(error, SyntaxError):
            load["error"]["syntax"] = {"line": error.lineno, "text": (error.text or "").rstrip(), "msg": error.msg}
    load["seconds"] = time.perf_counter() - start
    load["output"] = output.text()
    load["output_chars"] = output.total_chars
    sys.stdout = sys.stderr = BoundedOutput()
    channel.send(("ready", load))
    if "error" not in load:
        worker.serve()
    # Leave without the interpreter's shutdown, which takes ~0.7 s with
    # TensorFlow loaded: the parent has every answer, nothing here needs saving.
    os._exit(0)
