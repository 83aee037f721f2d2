"""Waiting for the child's next message within a deadline, while watching what stops it first: the grade's stop
(``STOP``, this child's own), its memory (resident, and the memfds it holds), the disk it filled, its death; and
serving its env calls."""

from __future__ import annotations

import threading
import time

from grader.sandbox import wire
from grader.sandbox.confinement import Confinement
from grader.sandbox.frames import frames_of
from grader.sandbox.outcome import PROTOCOL, Outcome, shape, exit_hint
from grader.sandbox.processes import memory_bytes, memory_limit

STOP = threading.Event()
"""Set to end every running child at once (Ctrl-C in a batch)."""


class Listener:
    """One child's end of the pipe, read a message at a time, each within a deadline and watched while awaited."""

    def __init__(self, process, connection, stop: threading.Event, confinement: Confinement):
        self.process = process
        self.frames = frames_of(connection)
        self.stop = stop
        """This child's own stop (its sandbox's)."""
        self.confinement = confinement

    def receive(self, deadline: float):
        """The child's next message, of a known shape, or an Outcome saying why there is none. Never raises."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return Outcome(error={"kind": "timeout", "type": "Timeout", "message": "timed out", "traceback": ""})
            if STOP.is_set() or self.stop.is_set():
                return Outcome(error={"kind": "interrupted", "type": "Interrupted", "traceback": "",
                                      "message": "grading was interrupted"})
            stopped = self._used_too_much()
            if stopped is not None:
                return stopped
            try:
                frame = self.frames.next(min(remaining, 0.25))
                if frame is None:
                    if self.process.is_alive():
                        continue
                else:
                    message = shape(wire.loads(frame))
                    if message is None:
                        return Outcome(error={**PROTOCOL, "message": "the submission's process sent a message "
                                                                     "the grader does not know"})
                    return message
            except (EOFError, OSError):
                pass
            except Exception:  # noqa: BLE001 - not data, too large, too deep: never the grader's crash
                return Outcome(error={**PROTOCOL, "message": "the submission's process sent something that is "
                                                             "not data"})
            self.process.join(timeout=2.0)
            code = self.process.exitcode
            return Outcome(error={"kind": "died", "type": "ProcessDied", "traceback": "",
                                  "message": f"the process ended with exit code {code}" + exit_hint(code)})

    def _used_too_much(self) -> Outcome | None:
        """Why the child must stop for the memory or the disk it used, or None."""
        memory = memory_bytes(self.confinement.watched_pid() or self.process.pid)
        if memory is not None and memory > memory_limit():
            return Outcome(error={"kind": "memory", "type": "MemoryLimit", "traceback": "",
                                  "message": f"used more than {memory_limit() // 2**20:,} MB of memory "
                                             f"({memory // 2**20:,} MB) and was stopped"})
        filled = self.confinement.filled_disk()
        if filled:
            return Outcome(error={"kind": "memory", "type": "DiskLimit", "traceback": "", "message": filled})
        return None


def env_reply(envs: dict, message: tuple) -> tuple:
    """The grader's env's answer to the child's env call ``message`` ("env", handle, method, arguments)."""
    _kind, handle, method, env_arguments = message
    try:
        return envs[handle].handle(method, env_arguments)
    except Exception as error:  # noqa: BLE001 - arguments the env cannot take are the child's error
        return ("env_error", f"the grader's env could not take that call ({type(error).__name__})")
