"""Running a submission in a child process, with a time limit on everything it does.

One child per submission imports TensorFlow and the file once (about 3 s) and
then answers the checks' operations one after the other. A crash, a hang or
an ``os._exit`` ends only that child: the operation is reported as what
happened, and the next operation gets a fresh child. Children are started
with the spawn method on every OS, as they would be on Windows and macOS.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import threading
import time
from typing import Any

from grader import registry, wire, worker
from grader.check import derive_seed

KIT_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEED_VARIABLE = "GRADER_SEED"
"""An instructor's seed for hosted graders; never in a child's environment."""
_SPAWNING = threading.Lock()
"""Held while a child is started without SEED_VARIABLE in the environment it inherits."""
IMPORT_TIMEOUT = 90.0
"""Seconds for the child to import TensorFlow and the submission."""


def memory_limit() -> int:
    """Resident bytes a submission's process may use (TensorFlow alone takes about 0.5 GB).

    4 GB, or GRADER_MEMORY_LIMIT_MB; enforced where the OS tells a process's
    memory cheaply (Linux's /proc), not elsewhere.
    """
    return int(os.environ.get("GRADER_MEMORY_LIMIT_MB", "4096")) * 1024 * 1024


STOP = threading.Event()
"""Set to end every running child at once (Ctrl-C in a batch)."""


def resident_bytes(pid: int) -> int | None:
    """The process's resident memory, where the OS tells it cheaply (Linux); None elsewhere."""
    try:
        with open(f"/proc/{pid}/statm", encoding="ascii") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return None


@dataclasses.dataclass
class Outcome:
    """What one operation came to: a value, or the reason there is none."""

    value: Any = None
    error: dict | None = None
    seconds: float = 0.0
    output: str = ""
    output_chars: int = 0
    init_failure: dict | None = None
    """Why the student's __init__ failed, when the operation's agent had to be built without it."""

    @property
    def ok(self) -> bool:
        return self.error is None


class Sandbox:
    """The child process of one submission, restarted when an operation kills it."""

    def __init__(self, path: str, seed: int):
        self.path = os.path.abspath(path)
        self.seed = derive_seed(seed, "child")
        """The child's own seed: derived from the grader's, which the child never receives."""
        self.process = None
        self.connection = None
        self.load: dict | None = None
        self.starts = 0
        self.stop = threading.Event()
        """Set to end this child's current and future operations (a check run alongside is cancelled)."""

    # -- life cycle ----------------------------------------------------------

    def start(self) -> dict:
        """Start a child and import the submission; returns the import report."""
        self.close()
        context = multiprocessing.get_context("spawn")
        parent_end, child_end = context.Pipe(duplex=True)
        self.process = context.Process(target=worker.main, args=(child_end, self.path, self.seed, KIT_ROOT),
                                       daemon=True, name="grader-submission")
        with _SPAWNING:  # the spawned interpreter inherits os.environ as it is now: without the grader's seed
            secret = os.environ.pop(SEED_VARIABLE, None)
            try:
                self.process.start()
            finally:
                if secret is not None:
                    os.environ[SEED_VARIABLE] = secret
        child_end.close()
        self.connection = parent_end
        self.starts += 1
        start = time.monotonic()
        message = self._receive(time.monotonic() + IMPORT_TIMEOUT)
        if isinstance(message, Outcome):  # died or hung while importing
            kind = message.error["kind"]
            what = {"timeout": f"importing the file did not finish within {IMPORT_TIMEOUT:.0f} s",
                    "died": message.error["message"].replace("the process", "importing the file")}.get(
                kind, "importing the file: " + message.error["message"])
            self.load = {"error": {"type": kind, "kind": "import_" + kind, "message": what, "traceback": ""},
                         "seconds": time.monotonic() - start, "output": "", "output_chars": 0}
            self.kill()
        else:
            self.load = message[1]
        return self.load

    def close(self) -> None:
        if self.process is not None:
            if self.process.is_alive():
                try:
                    self.connection.send_bytes(wire.dumps(("stop", "", {})))
                except (OSError, ValueError):
                    pass
                self.process.join(timeout=1.0)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout=5.0)
            self._end_group()
        if self.connection is not None:
            self.connection.close()
        self.process = None
        self.connection = None

    def kill(self) -> None:
        """End the child at once: it hangs, crashed, or used too much."""
        if self.process is not None and self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5.0)
        self.close()

    def _end_group(self) -> None:
        """End every process the submission started: the child leads a process group of its own (POSIX)."""
        if hasattr(os, "killpg") and self.process.pid:
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass  # nothing left in the group

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    # -- operations ----------------------------------------------------------

    def call(self, operation, arguments: dict | None = None, timeout: float = 30.0,
             envs: dict | None = None) -> Outcome:
        """Run ``operation`` in the child, serving its env calls (``envs``: handle -> RecordedEnv), within ``timeout`` s.

        ``operation`` is the function itself, one that a registered check
        names: anything else is the grader's own bug (``registry.Unregistered``),
        raised here, before the child is asked.
        """
        name = registry.operation_key(operation)
        if not self.alive:
            load = self.start()
            if "error" in load:
                return Outcome(error={"kind": "import", "type": "ImportFailed", "message": "the file could not be imported",
                                      "traceback": ""})
        deadline = time.monotonic() + timeout
        self.connection.send_bytes(wire.dumps(("op", name, arguments or {})))
        while True:
            message = self._receive(deadline)
            if isinstance(message, Outcome):
                if message.error and message.error["kind"] == "timeout":
                    message.error["message"] = f"did not finish within {timeout:.0f} s"
                self.kill()  # the next operation gets a fresh child
                return message
            kind = message[0]
            if kind == "env" and envs is not None and message[1] in envs:
                _kind, handle, method, env_arguments = message
                reply = envs[handle].handle(method, env_arguments)
                self.connection.send_bytes(wire.dumps(reply))
                continue
            if kind == "result":
                result = message[1]
                return Outcome(value=result.get("value"), error=result.get("error"), seconds=result.get("seconds", 0.0),
                               output=result.get("output", ""), output_chars=result.get("output_chars", 0),
                               init_failure=result.get("init_failure"))
            self.close()
            return Outcome(error={"kind": "protocol", "type": "ProtocolError",
                                  "message": f"the submission's process sent an unexpected message ({kind!r})",
                                  "traceback": ""})

    def _receive(self, deadline: float):
        """The child's next message, or an Outcome saying why there is none."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return Outcome(error={"kind": "timeout", "type": "Timeout", "message": "timed out", "traceback": ""})
            if STOP.is_set() or self.stop.is_set():
                return Outcome(error={"kind": "interrupted", "type": "Interrupted", "traceback": "",
                                      "message": "grading was interrupted"})
            memory = resident_bytes(self.process.pid)
            if memory is not None and memory > memory_limit():
                return Outcome(error={"kind": "memory", "type": "MemoryLimit", "traceback": "",
                                      "message": f"used more than {memory_limit() // 2**20:,} MB of memory "
                                                 f"({memory // 2**20:,} MB) and was stopped"})
            try:
                if self.connection.poll(min(remaining, 0.25)):
                    return wire.loads(self.connection.recv_bytes(maxlength=64 * 1024 * 1024))
            except (EOFError, OSError):
                pass
            except (ValueError, UnicodeDecodeError, KeyError):
                return Outcome(error={"kind": "protocol", "type": "ProtocolError",
                                      "message": "the submission's process sent something that is not data",
                                      "traceback": ""})
            else:
                if self.process.is_alive():
                    continue
            self.process.join(timeout=2.0)
            code = self.process.exitcode
            return Outcome(error={"kind": "died", "type": "ProcessDied", "traceback": "",
                                  "message": f"the process ended with exit code {code}" + _exit_hint(code)})


def _exit_hint(code: int | None) -> str:
    if code is None:
        return ""
    if code < 0:
        return f" (killed by signal {-code}: a crash in native code, or out of memory)"
    return " (os._exit() or a crash)"
