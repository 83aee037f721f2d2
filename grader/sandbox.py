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
import shutil
import signal
import stat
import sys
import tempfile
import threading
import time
from typing import Any, Callable, Mapping

from grader import wire, worker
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


CHILD_UIDS = range(2_100_000_000, 2_100_010_000)
"""Where the grader runs as root, each child runs as a user id of these that no process uses: no account, no
files of its own but a fresh home, and every process of that id ends with the grade."""
_CHOOSING_UID = threading.Lock()
_UIDS_TAKEN: set[int] = set()
"""The user ids of the children alive now (batch mode runs several)."""


def runs_as_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


_WARNED: list[str] = []


def _root_stays() -> bool:
    """True (and a warning, once, to the grader's stderr) when the children must run as root after all."""
    unreadable = can_drop_to_a_user()
    if unreadable is None:
        return False
    if not _WARNED:
        _WARNED.append(unreadable)
        print(f"grader: warning: running as root, and {unreadable} cannot be read by other users, so the "
              "submissions' code runs as root too; install Python where every user can read it (Gradescope's "
              "image does) for the grader to run it as an unprivileged user.", file=sys.stderr, flush=True)
    return True


def _processes():
    """(process id, real user id, whether it is a zombie) of every process (Linux's /proc)."""
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/status", encoding="ascii", errors="replace") as handle:
                    fields = dict(line.split(":", 1) for line in handle if ":" in line)
                yield int(entry), int(fields["Uid"].split()[0]), fields.get("State", "").strip().startswith("Z")
            except (OSError, ValueError, KeyError, IndexError):
                continue  # it ended while being read


def uids_in_use() -> set[int]:
    """The real user ids of every process, zombies included."""
    return {uid for _pid, uid, _zombie in _processes()}


def processes_of(uid: int) -> list[int]:
    """The ids of the live (not zombie) processes whose real user id is ``uid``."""
    return [pid for pid, owner, zombie in _processes() if owner == uid and not zombie]


class Unprivileged:
    """The user a child runs as when the grader runs as root: an unused user id, a home, a readable copy of the file.

    Student code then cannot write the grader's files or its results folder,
    nor read what only root may (a hosted grader's configuration, the
    grader's own /proc entries). ``end()`` kills every process of that user
    id, however it was started (a new session, a double fork), and removes
    the home.
    """

    def __init__(self, path: str):
        with _CHOOSING_UID:
            taken = uids_in_use() | _UIDS_TAKEN
            self.uid = next(uid for uid in CHILD_UIDS if uid not in taken)
            _UIDS_TAKEN.add(self.uid)
        self.home = tempfile.mkdtemp(prefix="grader-child-")
        os.chown(self.home, self.uid, self.uid)
        self.path = path
        if not readable_by_anyone(path):  # a file in a private folder (pytest's, a notebook's scratch folder)
            self.path = os.path.join(self.home, os.path.basename(path))
            shutil.copyfile(path, self.path)
            os.chmod(self.path, 0o644)

    def end(self) -> None:
        """Kill every process of the user id, however it was started, then remove its home."""
        for _attempt in range(5):
            if not processes_of(self.uid):
                break
            kill_every_process_of(self.uid)
            time.sleep(0.05)
        shutil.rmtree(self.home, ignore_errors=True)
        with _CHOOSING_UID:
            _UIDS_TAKEN.discard(self.uid)


def end_every_child() -> None:
    """Kill every process of every child's user that is still about (before a hosted grader writes results)."""
    with _CHOOSING_UID:
        taken = sorted(_UIDS_TAKEN)
    for uid in taken:
        kill_every_process_of(uid)


def kill_every_process_of(uid: int) -> None:
    """kill(-1, SIGKILL) as ``uid``: every process of that user id at once, new sessions and double forks included.

    A forked helper becomes that user and signals everything it may signal,
    which is exactly that user's processes (Linux spares the caller itself).
    """
    helper = os.fork()
    if helper == 0:  # only system calls here, then _exit: safe in a forked copy of a threaded process
        try:
            os.setgroups([])
            os.setgid(uid)
            os.setuid(uid)
            os.kill(-1, signal.SIGKILL)
        finally:
            os._exit(0)
    os.waitpid(helper, 0)


def can_drop_to_a_user() -> str | None:
    """Why a child cannot run as an unprivileged user here, or None: it must read Python and the kit's packages."""
    needed = [os.path.dirname(os.__file__), os.path.realpath(sys.executable),
              *(entry for entry in sys.path if entry and os.path.isdir(entry))]
    for path in needed:
        if not readable_by_anyone(path):
            return path
    return None


def readable_by_anyone(path: str) -> bool:
    """Whether a user with no rights of its own can read ``path``: o+r on it (and o+x on a folder), o+x on every
    folder above it."""
    path = os.path.abspath(path)
    mode = os.stat(path).st_mode
    if not mode & stat.S_IROTH or (stat.S_ISDIR(mode) and not mode & stat.S_IXOTH):
        return False
    folder = os.path.dirname(path)
    while True:
        if not os.stat(folder).st_mode & stat.S_IXOTH:
            return False
        parent = os.path.dirname(folder)
        if parent == folder:
            return True
        folder = parent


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
        """What the child process runs: grader.worker.main (a test gives a scripted stand-in)."""
        self.seed = derive_seed(seed, "child")
        """The child's own seed: derived from the grader's, which the child never receives."""
        self.process = None
        self.connection = None
        self.load: dict | None = None
        self.starts = 0
        self.stop = threading.Event()
        """Set to end this child's current and future operations (a check run alongside is cancelled)."""
        self.deadline: float | None = None
        """time.monotonic() after which no operation runs: the grade's report must be done by then."""
        self.user: Unprivileged | None = None
        """The child's own user, when the grader runs as root (Linux)."""

    # -- life cycle ----------------------------------------------------------

    def start(self) -> dict:
        """Start a child and import the submission; returns the import report."""
        self.close()
        context = multiprocessing.get_context("spawn")
        parent_end, child_end = context.Pipe(duplex=True)
        if runs_as_root() and sys.platform.startswith("linux") and not _root_stays():
            self.user = Unprivileged(self.path)
            user = {"uid": self.user.uid, "home": self.user.home, "path": self.user.path}
        else:
            user = None
        self.process = context.Process(target=self.child_main, args=(child_end, self.path, self.seed, KIT_ROOT, user,
                                                                 sorted(self.operations)),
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
        message = self._receive(min(time.monotonic() + IMPORT_TIMEOUT, self.deadline or float("inf")))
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
        if self.user is not None:
            self.user.end()
            self.user = None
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

        ``operation`` is the function itself, one of the sandbox's
        ``operations``: anything else is the grader's own bug (``Unregistered``),
        raised here, before the child is asked.
        """
        name = operation_key(operation)
        if self.operations.get(name) is not operation:
            raise Unregistered(f"the operation {name} is not named by any registered check (grader.registry)")
        left = float("inf") if self.deadline is None else self.deadline - time.monotonic()
        if left <= 1.0:
            return Outcome(error=dict(DEADLINE))
        if not self.alive:
            load = self.start()
            if "error" in load:
                return Outcome(error={"kind": "import", "type": "ImportFailed", "message": "the file could not be imported",
                                      "traceback": ""})
        clamped = self.deadline is not None and self.deadline < time.monotonic() + timeout
        deadline = min(time.monotonic() + timeout, self.deadline or float("inf"))
        self.connection.send_bytes(wire.dumps(("op", name, arguments or {})))
        while True:
            message = self._receive(deadline)
            if isinstance(message, Outcome):
                if message.error and message.error["kind"] == "timeout":
                    message.error = dict(DEADLINE) if clamped else {
                        **message.error, "message": f"did not finish within {timeout:.0f} s"}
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


DEADLINE = {"kind": "deadline", "type": "Deadline", "traceback": "",
            "message": "stopped at the grade's time limit (120 s, plus the training budget when solved is graded, "
                       "or train's 150 s without it), so that the report is complete in time"}
"""Why an operation did not run, or was stopped: the grade's deadline came first."""


def _exit_hint(code: int | None) -> str:
    if code is None:
        return ""
    if code < 0:
        return f" (killed by signal {-code}: a crash in native code, or out of memory)"
    return " (os._exit() or a crash)"
