"""Running a submission in a child process, with a time limit on everything it does.

One child per submission imports TensorFlow and the file once (about 3 s) and
then answers the checks' operations one after the other. A crash, a hang or
an ``os._exit`` ends only that child: the operation is reported as what
happened, and the next operation gets a fresh child. Children are started
with the spawn method on every OS, as they would be on Windows and macOS.

``Sandbox`` is the child's life (start, ask, restart, close); its parts are
their own modules: ``confinement`` (its user, its plan, its limits),
``spawning`` (the environment it inherits), ``listening`` (its messages
within a deadline, its memory watched), ``frames`` (the pipe's framing),
``outcome`` (what it reports, cleaned), ``users`` and ``processes``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from typing import Callable, Mapping

from grader.sandbox import wire, worker
from grader.sandbox.confinement import KIT_ROOT, Confinement, containment_summary, free_bytes
from grader.sandbox.listening import STOP, Listener, env_reply
from grader.sandbox.outcome import DEADLINE, PROTOCOL, Outcome, failed_import, result_of, unexpected_import
from grader.sandbox.processes import memory_limit
from grader.sandbox.spawning import spawn
from grader.sandbox.users import end_every_child

__all__ = ["IMPORT_TIMEOUT", "KIT_ROOT", "STOP", "Outcome", "Sandbox", "Unregistered", "containment_summary",
           "end_every_child", "memory_limit", "operation_key"]
"""The runner's surface: what the engine, the command line and the hosted graders use (``sandbox.NAME``)."""

LEAST_OPERATION_SECONDS = 1.0
"""An operation asked for with less of the grade's time left than this is not sent: it could not finish."""
IMPORT_TIMEOUT = 90.0
"""Seconds for the child to import TensorFlow and the submission."""


class Unregistered(Exception):
    """The grader asked the child for an operation that is not in its table: the grader's own bug."""


def operation_key(operation: Callable) -> str:
    """The name the child finds an operation by: its module and its name."""
    return f"{getattr(operation, '__module__', '?')}.{getattr(operation, '__qualname__', repr(operation))}"


class Sandbox:
    """The child process of one submission, restarted when an operation kills it.

    ``operations``: what the child may be asked to run, by ``operation_key``
    (the engine passes ``grader.registry.operations()``; this layer knows no
    list of checks).
    """

    def __init__(self, path: str, seed: int, operations: Mapping[str, Callable] | None = None,
                 child_main: Callable = worker.main):
        self.path = os.path.abspath(path)
        self.operations = dict(operations or {})
        self.child_main = child_main
        """What the child process runs: grader.sandbox.worker.main (a test gives a scripted stand-in)."""
        self.seed = seed
        """The child's own seed (``grader.seed.GraderSeed.for_child``): derived from the grader's, which the child
        never receives."""
        self.process = None
        self.connection = None
        self.listener: Listener | None = None
        """The child's messages, each within a deadline, its memory and disk watched (grader.sandbox.listening)."""
        self.load: dict | None = None
        self.starts = 0
        self.stop = threading.Event()
        """Set to end this child's current and future operations (a check run alongside is cancelled)."""
        self.deadline: float | None = None
        """time.monotonic() after which no operation runs: the grade's report must be done by then."""
        self.confinement = Confinement(self.path)
        """What contains the child: its user, its folder, its pids cgroup, what it applied (grader.sandbox.confinement)."""
        self.containment_seconds = 0.0
        """What containing the child cost this process so far (its plan, its folder, waiting for its end)."""
        self.child_containment_seconds = 0.0
        """What the children said containing themselves cost them (benchmarks/grader_time.py)."""

    # -- life cycle ----------------------------------------------------------

    def start(self) -> dict:
        """Start a child and import the submission; returns the import report. Never raises."""
        try:
            return self._start(multiprocessing.get_context("spawn"))  # as on Windows and macOS, everywhere
        except Exception as error:  # noqa: BLE001 - the grader's own failure costs this file, never the grade
            self.kill()
            self.load = {"error": {"type": type(error).__name__, "kind": "import_grader", "traceback": "",
                                   "message": f"the grader could not start the submission's process ({error})"},
                         "seconds": 0.0, "output": "", "output_chars": 0}
            return self.load

    def _start(self, context) -> dict:
        self.close()
        parent_end, child_end = context.Pipe(duplex=True)
        user = self.confinement.become_user()
        began = time.perf_counter()
        plan = self.confinement.plan()
        self.containment_seconds += time.perf_counter() - began
        self.process = context.Process(target=self.child_main, args=(child_end, self.path, self.seed, KIT_ROOT, user,
                                                                 sorted(self.operations), plan),
                                       daemon=True, name="grader-submission")
        spawn(self.process, plan)
        child_end.close()
        self.connection = parent_end
        self.listener = Listener(self.process, parent_end, self.stop, self.confinement)
        self.starts += 1
        start = time.monotonic()
        self.confinement.free_at_start = free_bytes(plan["workdir"]) if plan else None
        deadline = min(time.monotonic() + IMPORT_TIMEOUT, self.deadline or float("inf"))
        message = self.listener.receive(deadline)
        if plan and not isinstance(message, Outcome):
            refused = self.confinement.check(message, plan, self.process.pid)
            self.child_containment_seconds += (self.confinement.contained or {}).get("seconds", 0.0)
            message = refused or self.listener.receive(deadline)
        if isinstance(message, Outcome):  # died or hung while importing
            self.load = failed_import(message, time.monotonic() - start, IMPORT_TIMEOUT)
            self.confinement.say_the_limit(self.load["error"])
            self.kill()
        elif message[0] != "ready":
            self.load = unexpected_import(message[0], time.monotonic() - start)
            self.kill()
        else:
            self.load = message[1]
            self.confinement.say_the_limit(self.load.get("error"))
        return self.load

    def close(self) -> None:
        if self.process is not None:
            if self.process.is_alive():
                self._send(("stop", "", {}))
                self.process.join(timeout=1.0)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout=5.0)
            self._end_group()
        began = time.perf_counter()
        self.confinement.end()
        self.containment_seconds += time.perf_counter() - began
        if self.connection is not None:
            self.connection.close()
        self.process = None
        self.connection = None
        self.listener = None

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

        ``operation`` is the function itself, one of the sandbox's
        ``operations``: anything else is the grader's own bug (``Unregistered``),
        raised here, before the child is asked. Nothing the child sends makes it raise.
        """
        name = operation_key(operation)
        if self.operations.get(name) is not operation:
            raise Unregistered(f"the operation {name} is not named by any registered check (grader.registry)")
        left = float("inf") if self.deadline is None else self.deadline - time.monotonic()
        if left <= LEAST_OPERATION_SECONDS:
            return Outcome(error=dict(DEADLINE))
        if not self.alive:
            load = self.start()
            if "error" in load:
                return Outcome(error={"kind": "import", "type": "ImportFailed", "message": "the file could not be imported",
                                      "traceback": ""})
        clamped = self.deadline is not None and self.deadline < time.monotonic() + timeout
        deadline = min(time.monotonic() + timeout, self.deadline or float("inf"))
        self._send(("op", name, arguments or {}))  # if it died, the next receive says so
        return self._answer(deadline, envs, timeout, clamped)

    def _answer(self, deadline: float, envs: dict | None, timeout: float, clamped: bool) -> Outcome:
        """The child's answer to the operation just sent, its env calls served meanwhile; a fresh child next time
        when there is none (``clamped``: the grade's deadline comes before ``timeout`` s)."""
        while True:
            message = self.listener.receive(deadline)
            if isinstance(message, Outcome):
                if message.error and message.error["kind"] == "timeout":
                    message.error = dict(DEADLINE) if clamped else {
                        **message.error, "message": f"did not finish within {timeout:.0f} s"}
                self.confinement.say_the_limit(message.error)
                self.kill()  # the next operation gets a fresh child
                return message
            kind = message[0]
            if kind == "env" and envs is not None and message[1] in envs:
                self._send(env_reply(envs, message))
                continue
            if kind == "result":
                result = message[1]
                self.confinement.say_the_limit(result.get("error"))
                return result_of(result)
            self.kill()
            return Outcome(error={**PROTOCOL, "message": f"the submission's process sent an unexpected message ({kind!r})"})

    def _send(self, message: tuple) -> None:
        """Send the child a message; a child that died meanwhile is told by the next receive."""
        try:
            self.connection.send_bytes(wire.dumps(message))
        except (OSError, ValueError):
            pass
