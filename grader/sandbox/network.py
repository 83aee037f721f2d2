"""The agent's network, rebuilt where no student code runs: what plays every counted episode of train and solved.

The child sends only data: the network's Keras configuration (JSON) and its
weights. A ``keras.Sequential`` of Keras' own Dense layers is read from that
configuration and computed with NumPy (``dense_stack``: nothing of it runs,
and no Keras is imported for it); any other configuration is rebuilt with
Keras' safe mode and no custom objects, so only Keras' built-in layers can
be made: a ``Lambda`` layer, a
layer or model class of the submission's own, or a custom activation
function is refused (``NetworkRefused``), since it is code that would run
outside the student's process and could carry a hand-written controller.
The rebuilt network then plays the grader's episodes with the grader's own
random numbers: no student code runs while they are played.

``rebuild`` and ``play`` do that in a process of its own
(``grader.sandbox.rebuild_process``), after bounding the configuration's layers,
parameters and output sizes, with a memory and a time limit, so that a
hostile configuration costs only its own submission; ``rebuild_here`` and
``play`` on a plain function are that process's own work (and the tests').
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from grader.sandbox import containment as _containment, wire as _wire
from grader.sandbox import network_bounds as _network_bounds, processes as _processes
from grader.sandbox import rebuild_server as _rebuild_server
from grader.sandbox import rebuild_process as _rebuild_process  # imported with the grader, before any child ran
from kitcore import envs as _envs, policy as _policy
from kitcore.envs import make_env
from kitcore.policy import ACTIVATIONS, are_probability_rows, dense_pass, policy_of, sample_actions

SERVER_MODULES = (_wire, _envs, _policy, *_containment.MODULES, _network_bounds, _processes, _rebuild_server,
                  _rebuild_process)
"""What the rebuild process runs besides this module (which comes last), each after the modules it imports
(containment's own modules, then the package; rebuild_process imports network_bounds, processes and
rebuild_server): their
sources are read once, when this module is imported (with the grader, before any child ran), and handed to it, so
that it imports nothing from the kit's folder (grader.sandbox.rebuild_process)."""

_KERAS = threading.Lock()
"""Keras is imported here only when a network that is not a stack of Dense layers is first rebuilt (3-6 s)."""


NetworkRefused = _rebuild_process.NetworkRefused
"""The network cannot be rebuilt without running code of the submission's own (or is too large); the message
says why."""


def _keras():
    """Keras, imported quietly: TensorFlow's start-up notes (written to file descriptor 2) are not the report's."""
    with _KERAS:
        if "keras" in sys.modules:
            return sys.modules["keras"]
        os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
        os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")
        saved = os.dup(2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
            import keras
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(devnull)
        return keras


def warm_up() -> None:
    """Start the rebuild process now, in the background, where a grade will soon rebuild a network: its start
    then overlaps the checks that run before."""
    _rebuild_process.SERVER.warm()


def rebuild(config: str, weights: list, kept: dict | None = None, remaining: float = float("inf")):
    """The network of this configuration and these weights, rebuilt in the rebuild process, for ``play``.

    ``kept`` (a dict the caller keeps) remembers what was rebuilt already.
    ``remaining``: the grade's seconds left (``Context.remaining()``); the
    rebuild never takes longer (``rebuild_process.rebuild_timeout``).
    Raises NetworkRefused when only the submission's code could build it,
    when it is too large to build (``rebuild_process.bounds_problem``), or
    when the grade's time ran out first.
    """
    return _rebuild_process.rebuild(config, weights, kept, remaining)


class NeedsKeras(Exception):
    """Only Keras can rebuild this network, and this rebuild process did not import it (``rebuild_here``)."""


DENSE_KEYS = {"name", "trainable", "dtype", "units", "activation", "use_bias", "kernel_initializer",
              "bias_initializer", "kernel_regularizer", "bias_regularizer", "activity_regularizer",
              "kernel_constraint", "bias_constraint", "quantization_config", "lora_rank", "lora_alpha"}
"""What a built-in Dense layer's configuration holds (Keras 3); a key beyond these leaves the network to Keras."""
LAYER_KEYS = {"module", "class_name", "config", "registered_name", "build_config", "compile_config"}


class DenseStack:
    """A ``keras.Sequential`` of ``keras.Input`` and built-in Dense layers with known activations, read from its
    configuration alone: rebuilt with NumPy (``kitcore.policy.dense_pass``), the numbers ``policy_of`` computes
    from the Keras model, without importing Keras (3-6 s in the rebuild process)."""

    def __init__(self, inputs: int, layers: list[tuple[int, bool, str]]):
        self.inputs = inputs
        self.layers = layers
        """(units, use_bias, activation) of each Dense layer, in order."""

    def policy(self, weights: list) -> Callable[[np.ndarray], np.ndarray] | None:
        """The forward pass with these weights (Keras' set_weights order: each layer's kernel, then its bias),
        cast to float32 as set_weights does; None when they do not fit (Keras then says how)."""
        arrays, layers, width = list(weights), [], self.inputs
        for units, use_bias, activation in self.layers:
            if len(arrays) < 1 + use_bias:
                return None
            kernel = np.asarray(arrays.pop(0))
            bias = np.asarray(arrays.pop(0)) if use_bias else None
            if kernel.shape != (width, units) or (bias is not None and bias.shape != (units,)):
                return None
            if not (np.issubdtype(kernel.dtype, np.number) and (bias is None or np.issubdtype(bias.dtype, np.number))):
                return None
            layers.append((kernel.astype(np.float32), None if bias is None else bias.astype(np.float32), activation))
            width = units
        return None if arrays else dense_pass(layers)


def _plain(entry, module: str, class_name: str | None = None) -> bool:
    """Whether ``entry`` is a serialized built-in Keras object of ``module`` (of ``class_name``, if given)."""
    return (isinstance(entry, dict) and entry.get("module") == module and entry.get("registered_name") is None
            and (class_name is None or entry.get("class_name") == class_name))


def _float32(dtype) -> bool:
    return dtype in (None, "float32") or (_plain(dtype, "keras", "DTypePolicy")
                                          and dtype.get("config") == {"name": "float32"})


def dense_stack(config: str) -> DenseStack | None:
    """The configuration as a DenseStack, or None for any other network (then Keras rebuilds it): anything not
    exactly a Sequential of an InputLayer of shape (None, d) and built-in float32 Dense layers, without quantization
    or LoRA, whose initializers, regularizers and constraints are Keras' own, goes to Keras."""
    try:
        tree = json.loads(config)
    except (ValueError, TypeError, RecursionError):
        return None
    if not (_plain(tree, "keras", "Sequential") and set(tree) <= LAYER_KEYS and isinstance(tree.get("config"), dict)
            and _float32(tree["config"].get("dtype"))):
        return None
    entries = tree["config"].get("layers")
    if not isinstance(entries, list) or len(entries) < 2 or not all(
            isinstance(entry, dict) and set(entry) <= LAYER_KEYS and isinstance(entry.get("config"), dict)
            for entry in entries):
        return None
    first, *dense = entries
    shape = first["config"].get("batch_shape")
    if not (_plain(first, "keras.layers", "InputLayer") and isinstance(shape, list) and len(shape) == 2
            and shape[0] is None and type(shape[1]) is int and shape[1] > 0 and _float32(first["config"].get("dtype"))
            and not any(first["config"].get(flag) for flag in ("sparse", "ragged", "optional"))):
        return None
    layers = []
    for entry in dense:
        layer = entry["config"]
        units, use_bias, activation = layer.get("units"), layer.get("use_bias", True), layer.get("activation")
        if not (_plain(entry, "keras.layers", "Dense") and set(layer) <= DENSE_KEYS and type(units) is int
                and units > 0 and type(use_bias) is bool and isinstance(activation, str) and activation in ACTIVATIONS
                and _float32(layer.get("dtype")) and layer.get("quantization_config") is None
                and not layer.get("lora_rank")):
            return None
        for key in ("kernel_initializer", "bias_initializer", "kernel_regularizer", "bias_regularizer",
                    "activity_regularizer", "kernel_constraint", "bias_constraint"):
            part = layer.get(key)
            if part is not None and not (isinstance(part, dict) and part.get("registered_name") is None
                                         and part.get("module") in ("keras.initializers", "keras.regularizers",
                                                                    "keras.constraints")):
                return None
        layers.append((units, use_bias, activation))
    return DenseStack(shape[1], layers)


def rebuild_here(config: str, weights: list, kept: dict | None = None,
                 keras_allowed: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """observations (n, d) -> action probabilities (n, a), from a network's configuration and weights, in this
    process (the rebuild process's own work).

    A stack of Dense layers (``dense_stack``) is rebuilt with NumPy; any
    other network with Keras' safe mode, or, where ``keras_allowed`` is
    False (a rebuild process that did not import Keras), NeedsKeras.
    ``kept`` (a dict the caller keeps) holds the networks already rebuilt, by
    configuration, so a check-up after each round costs only the new weights.
    Raises NetworkRefused when only the submission's code could build it.
    """
    kept = {} if kept is None else kept
    if config not in kept:
        stack = dense_stack(config)
        if stack is not None:
            kept[config] = stack
    model = kept.get(config)
    if isinstance(model, DenseStack):
        policy = model.policy(weights)
        if policy is not None:
            return policy
        model = None  # weights that do not fit: Keras says how
    if not keras_allowed:
        raise NeedsKeras()
    keras = _keras()
    if model is None:
        try:
            model = keras.saving.deserialize_keras_object(json.loads(config), custom_objects=None, safe_mode=True)
        except Exception as error:  # noqa: BLE001 - any failure means: not buildable from built-in layers alone
            raise NetworkRefused(_refusal(error)) from None
        if not isinstance(model, keras.Model):
            raise NetworkRefused(f"its configuration makes a {type(model).__name__}, not a Keras model")
        kept[config] = model
    try:
        model.set_weights([np.asarray(w) for w in weights])
    except Exception as error:  # noqa: BLE001 - weights that do not fit the configuration
        raise NetworkRefused(f"its weights do not fit its configuration ({type(error).__name__}: "
                             f"{str(error).splitlines()[0][:200]})") from None
    if not model.built:  # a configuration without an input shape (no keras.Input, never built): generate_model's
        raise NetworkRefused("it has no input shape and was never built: start it with "
                             "keras.Input(shape=(num_input_dim,))")
    return policy_of(model)


def _refusal(error: Exception) -> str:
    text = str(error)
    if "Lambda" in text:
        return ("it has a Lambda layer, whose Python function the grader does not run outside your code: build "
                "the network from Keras' own layers (keras.layers.Dense, ...)")
    if "Could not locate" in text or "could not be deserialized" in text:
        return ("it uses a layer, model or function class of your own, which the grader does not run outside "
                "your code: build the network from Keras' own layers, as keras.Sequential([...]) or the "
                "functional API")
    return f"Keras could not rebuild it from its configuration ({type(error).__name__}: {text.splitlines()[0][:200]})"


def play(policy: Callable[[np.ndarray], np.ndarray], env_id: str, seeds: list[int], timeout: float,
         give_up_below: float | None = None) -> dict:
    """One episode per seed on the grader's envs, the rebuilt network choosing, all episodes in lockstep.

    A network from ``rebuild`` plays in the rebuild process; a plain function
    of observations plays here.

    Actions are drawn from the network's probabilities with the grader's own
    random numbers (seeded by ``seeds``). With ``give_up_below``, play stops
    as soon as the finished episodes make a mean of that much impossible, even
    if every running episode reached the env's best total (its time limit, at
    one point per step): the result then has ``gave_up`` and the total of the
    episode that settled it. ``seconds_per_call``: the network's time per
    step of all running episodes.
    """
    remote = getattr(policy, "play_remotely", None)
    if remote is not None:
        return remote(env_id, seeds, timeout, give_up_below)
    rng = np.random.default_rng(seeds)
    envs = [make_env(env_id) for _ in seeds]
    try:
        observations = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds)]
        num_actions = int(envs[0].action_space.n)
        best_total = float(envs[0].spec.max_episode_steps or 0)
        allowed_shortfall = None if give_up_below is None else len(seeds) * (best_total - give_up_below)
        shortfall = 0.0
        totals = [0.0 for _ in seeds]
        running = list(range(len(envs)))
        start = time.monotonic()
        calls = 0
        while running:
            if time.monotonic() - start > timeout:
                return {"timed_out": True,
                        "error": f"the evaluation did not finish within {timeout:.0f} s ({calls} steps of the "
                                 "network)", "totals": totals}
            probabilities = np.asarray(policy(np.asarray([observations[i] for i in running], dtype=np.float32)),
                                       dtype=np.float64)
            calls += 1
            problem = not_probabilities(probabilities, len(running), num_actions)
            if problem:
                return {"error": problem, "totals": totals}
            still_running = []
            for index, action in zip(running, sample_actions(probabilities, rng)):
                observation, reward, terminated, truncated, _info = envs[index].step(int(action))
                totals[index] += float(reward)
                observations[index] = observation
                if not (terminated or truncated):
                    still_running.append(index)
                elif allowed_shortfall is not None:
                    shortfall += best_total - totals[index]
                    if shortfall > allowed_shortfall + 1e-9:
                        return {"gave_up": True, "settled_by": totals[index], "totals": totals, "calls": calls}
            running = still_running
        return {"totals": totals, "calls": calls, "seconds_per_call": (time.monotonic() - start) / max(calls, 1)}
    finally:
        for env in envs:
            env.close()


def play_many(policy: Callable[[np.ndarray], np.ndarray], env_id: str, count: int, seed: int,
              timeout: float) -> dict:
    """``count`` episodes at once on gymnasium's native vector env of ``env_id`` (CartPole-v0 has one), seeded by
    ``seed``: one episode per copy, the rebuilt network choosing every step of all of them in one call, actions
    drawn with the grader's own random numbers. Where the env has no native vector env, one env per episode. A
    network from ``rebuild`` plays in the rebuild process."""
    remote = getattr(policy, "play_many_remotely", None)
    if remote is not None:
        return remote(env_id, count, seed, timeout)
    try:
        vector_env = gym.make_vec(env_id, num_envs=count, vectorization_mode="vector_entry_point")
    except Exception:  # noqa: BLE001 - no native vector env: the episodes one env each
        return play(policy, env_id, [seed * 100_003 + i for i in range(count)], timeout)
    rng = np.random.default_rng(seed)
    try:
        observations, _info = vector_env.reset(seed=seed)
        num_actions = int(vector_env.single_action_space.n)
        totals = np.zeros(count)
        running = np.ones(count, dtype=bool)
        start = time.monotonic()
        calls = 0
        while running.any():
            if time.monotonic() - start > timeout:
                return {"timed_out": True, "totals": totals.tolist(),
                        "error": f"the evaluation did not finish within {timeout:.0f} s ({calls} steps of the network)"}
            probabilities = np.asarray(policy(np.asarray(observations, dtype=np.float32)), dtype=np.float64)
            calls += 1
            problem = not_probabilities(probabilities, count, num_actions)
            if problem:
                return {"error": problem, "totals": totals.tolist()}
            observations, rewards, terminated, truncated, _info = vector_env.step(sample_actions(probabilities, rng))
            totals += np.where(running, rewards, 0.0)  # a copy that ended resets itself: its next episode is not counted
            running &= ~(terminated | truncated)
        return {"totals": totals.tolist(), "calls": calls,
                "seconds_per_call": (time.monotonic() - start) / max(calls, 1)}
    finally:
        vector_env.close()


def probabilities(policy, observations, timeout: float = 60.0) -> np.ndarray | None:
    """A rebuilt network's (or a plain function's) action probabilities for ``observations`` (n, d), computed in
    the rebuild process for a network from ``rebuild``; None when they cannot be had or are not probability rows."""
    observations = np.asarray(observations, dtype=np.float32)
    try:
        values = policy.probabilities_remotely(observations, timeout) if hasattr(
            policy, "probabilities_remotely") else policy(observations)
        values = None if values is None else np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if values is None or values.ndim != 2 or len(values) != len(observations) or not are_probability_rows(values):
        return None
    return values


def not_probabilities(probabilities: np.ndarray, rows: int, num_actions: int) -> str | None:
    """Why the network's output cannot be the action probabilities of these observations, or None."""
    if probabilities.shape != (rows, num_actions):
        return (f"self.model's output has shape {probabilities.shape} for {rows} observations, expected "
                f"({rows}, {num_actions}): one probability per action")
    if not are_probability_rows(probabilities):
        return ("self.model's output rows are not probabilities (each row must be >= 0 and sum to 1): put "
                "activation=\"softmax\" on its last layer")
    return None


def _sources() -> list[list[str]]:
    """[module name, source] of SERVER_MODULES and this module, read from their files now."""
    modules = [*SERVER_MODULES, sys.modules[__name__]]
    return [[module.__name__, open(module.__file__, encoding="utf-8").read()] for module in modules]


SOURCES = [] if __file__.startswith("<") else _sources()
"""What the rebuild process runs (empty in the rebuild process itself, which was handed them)."""
if SOURCES:
    _rebuild_process.SERVER.sources = SOURCES
