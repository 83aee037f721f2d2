"""The child process: imports a submission and runs the grader's operations on it, one after another.

Started by ``grader.sandbox.runner`` with the spawn method. It finds each operation
the grader asks for in ``grader.registry`` (the operations its registered
checks name), runs it with the submission's output captured, and answers
with plain data (``grader.sandbox.wire``). Everything here runs next to student code
and is trusted with nothing: the grader's process draws every conclusion.
"""

from __future__ import annotations

import builtins
import importlib
import importlib.util
import os
import sys
import time
from typing import Any

from grader.sandbox import containment, integrity
from grader.seed import numpy_seed
from grader.sandbox.child import BoundedOutput, Channel, Child, describe_error, no_input, shown_as


def run_operation(child: Child, name: str, arguments: dict) -> dict:
    """Run one operation with its output captured; never raises."""
    output = BoundedOutput()
    saved = sys.stdout, sys.stderr
    sys.stdout = sys.stderr = output
    start = time.perf_counter()
    result: dict[str, Any] = {}
    child.init_failure = None
    operation = child.operations.get(name)
    try:
        if operation is None:  # looked up apart: a KeyError of the student's own is the student's
            result["error"] = {"type": "Unregistered", "kind": "grader", "traceback": "", "in_student_code": False,
                               "message": f"the grader asked for an unknown operation {name!r}"}
            return _finished(result, output, start, child)
        if getattr(operation, "reseed", True):
            child.seed_everything(numpy_seed(child.seed))
        result["value"] = operation(child, **arguments)
    except BaseException as error:  # noqa: BLE001 - student code may raise anything, SystemExit too
        result["error"] = describe_error(error, child.path)
    finally:
        sys.stdout, sys.stderr = saved
    return _finished(result, output, start, child)


def _finished(result: dict, output: BoundedOutput, start: float, child: Child) -> dict:
    if child.init_failure:
        result["init_failure"] = child.init_failure
    result["seconds"] = time.perf_counter() - start
    result["output"] = output.text()
    result["output_chars"] = output.total_chars
    return result


def serve(child: Child) -> None:
    """Answer the grader's operations until it says stop or hangs up."""
    while True:
        try:
            kind, name, arguments = child.channel.receive()
        except EOFError:
            return
        if kind == "stop":
            return
        child.channel.send(("result", run_operation(child, name, arguments)))


def load_submission(path: str) -> tuple[Any, dict]:
    """Import the file, counting what it does while importing."""
    import gymnasium as gym
    import keras

    counts = {"steps": 0, "fits": 0}
    original_make = gym.make

    class CountingWrapper(gym.Wrapper):
        def step(self, action):
            counts["steps"] += 1
            return self.env.step(action)

    def counting_make(*arguments, **keywords):
        return CountingWrapper(original_make(*arguments, **keywords))

    def counting(original):
        def counted(model, *arguments, **keywords):
            counts["fits"] += 1
            return original(model, *arguments, **keywords)
        return counted

    gym.make = counting_make
    start = time.perf_counter()
    try:
        with integrity.keras_fits_wrapped(counting):  # Keras' own again afterwards, as the integrity check took it
            spec = importlib.util.spec_from_file_location("submission", path)
            module = importlib.util.module_from_spec(spec)
            sys.modules["submission"] = module
            spec.loader.exec_module(module)
    finally:
        gym.make = original_make
    counts["seconds"] = time.perf_counter() - start
    return module, counts


def die_with_parent() -> None:
    """The parent-death signal (Linux); setuid and fork clear it."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def resolve_operations(keys: list[str]) -> dict:
    """The grader's operations by key (``module.function``), imported from the kit before any student code runs."""
    table = {}
    for key in keys:
        module, _dot, name = key.rpartition(".")
        try:
            table[key] = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue  # asked for, it is reported as an unknown operation: the grader's own bug
    return table


def contain(user: dict | None, plan: dict | None = None) -> dict:
    """Lead a process group of its own, which the grader ends with the grade; make the namespaces (``plan``,
    grader.sandbox.containment); become ``user`` (when the grader runs as root); die with the grader (Linux).

    Returns what was applied so far (the rest comes after TensorFlow's import, ``containment.confine``)."""
    began = time.perf_counter()
    if hasattr(os, "setsid"):
        try:
            os.setsid()
        except OSError:
            pass
    applied = containment.before_user(plan) if plan else {"failed": []}
    if user is not None:  # no way back: from here on nothing of root's is within reach
        os.chdir(user["home"])
        os.setgroups([])
        os.setgid(user["uid"])
        os.setuid(user["uid"])
    die_with_parent()
    if plan:
        os.chdir(plan["workdir"])
        containment.after_user(plan, applied)  # with namespaces, it returns in a new process, inside them
        die_with_parent()
    home = user["home"] if user is not None else plan["workdir"] if plan else None
    if home is not None:
        os.environ.update(HOME=home, USER="grader-child", LOGNAME="grader-child", TMPDIR=home)
    applied["seconds"] = time.perf_counter() - began  # what containing itself cost (benchmarks/grader_time.py)
    return applied


def quiet_the_process() -> None:
    """TensorFlow's and SDL's settings, no display, and the process's own output and input nowhere."""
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
    builtins.input = no_input


def set_the_path(kit_root: str, path: str) -> None:
    """The kit first on sys.path, then the submission's folder (and, for a copy, the original's)."""
    if kit_root not in sys.path:
        sys.path.insert(0, kit_root)
    for folder in dict.fromkeys(os.path.dirname(os.path.abspath(name)) for name in (path, *shown_as.values())):
        if folder not in sys.path:  # the file's own folder (and, for a copy, the original's), for its helpers
            sys.path.insert(1, folder)


def import_tensorflow() -> None:
    """TensorFlow and Keras, one thread each, before any student code (and before the rules narrow reading)."""
    import warnings

    warnings.simplefilter("ignore")
    try:
        import tensorflow as tf

        tf.config.threading.set_inter_op_parallelism_threads(1)
        tf.config.threading.set_intra_op_parallelism_threads(1)
        import keras  # noqa: F401 - read now, before the filesystem's rules narrow what can be read
    except Exception:  # the import error is reported when the submission needs it
        pass


def import_report(child: Child, path: str, output: BoundedOutput) -> dict:
    """Import the submission into ``child``: the "ready" message's report (its counts, or its error)."""
    load: dict[str, Any] = {}
    start = time.perf_counter()
    try:
        child.module, counts = load_submission(path)
        load["counts"] = counts
    except BaseException as error:  # noqa: BLE001 - a syntax error or a sys.exit at import time
        load["error"] = describe_error(error, os.path.abspath(path))
        if isinstance(error, SyntaxError):
            load["error"]["syntax"] = {"line": error.lineno, "text": (error.text or "").rstrip(), "msg": error.msg}
    load["seconds"] = time.perf_counter() - start
    load["output"] = output.text()
    load["output_chars"] = output.total_chars
    return load


def main(connection, path: str, seed: int, kit_root: str, user: dict | None = None,
         operations: list[str] = (), plan: dict | None = None) -> None:
    """Entry point of the child process (started with the spawn method).

    ``user``: the unprivileged user to become ({"uid", "home", "path"}: its
    id, its home, the copy of the file it can read), when the grader runs as
    root. ``operations``: the keys of what the grader may ask it to run
    (``grader.sandbox.runner.operation_key``). ``plan``: how to confine itself
    (``grader.sandbox.containment``; None: not at all).
    """
    applied = contain(user, plan)
    sys.dont_write_bytecode = True  # no __pycache__ beside the student's file
    if user is not None and user["path"] != path:
        shown_as[user["path"]] = path
        path = user["path"]
    quiet_the_process()
    set_the_path(kit_root, path)
    channel = Channel(connection)
    output = BoundedOutput()
    sys.stdout = sys.stderr = output
    import_tensorflow()
    table = resolve_operations(list(operations))  # the kit's modules, read before the rules narrow what can be
    if plan:
        # Before any student code: Landlock, seccomp and the limits, told to the grader while nothing of the
        # submission has run that could change what is said.
        began = time.perf_counter()
        applied = containment.confine(plan, applied)
        applied["seconds"] = applied.get("seconds", 0.0) + time.perf_counter() - began
        channel.send(("contained", applied))
    child = Child(channel, path, seed)
    child.operations = table
    child.integrity = integrity.snapshot()  # what the grader reads the network through, before any student code
    load = import_report(child, path, output)
    sys.stdout = sys.stderr = BoundedOutput()
    channel.send(("ready", load))
    if "error" not in load:
        serve(child)
    # Leave without the interpreter's shutdown, which takes ~0.7 s with
    # TensorFlow loaded: the parent has every answer, nothing here needs saving.
    os._exit(0)
