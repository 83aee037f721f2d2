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

from grader.sandbox import containment, wire, worker
from grader.seed import SEED_VARIABLE

KIT_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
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
              "submissions' code runs as root's user id too (in a user namespace, with none of root's "
              "capabilities, where the kernel allows it: see the containment line of the report); install Python "
              "where every user can read it (Gradescope's image does) for the grader to run it as an unprivileged "
              "user.", file=sys.stderr, flush=True)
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


# -- containment (grader.sandbox.containment) ------------------------------------------------------------


def containment_kind() -> tuple[str, bool]:
    """How a child's namespaces are made here ("root" or "user") and whether it runs as a user id of its own."""
    if runs_as_root() and sys.platform.startswith("linux") and can_drop_to_a_user() is None:
        return "root", True
    return "user", False


def containment_summary() -> dict:
    """What this grader process's children are contained by, for the report's header line and the JSON."""
    how, own_uid = containment_kind()
    chosen = containment.mode()
    features = containment.probe(how) if chosen != "off" else containment.Features()
    root_id = runs_as_root() and not own_uid and sys.platform.startswith("linux")
    pids = root_id and chosen != "off" and containment.pids_parent() is not None
    return containment.summary(features, own_uid, chosen, root_id=root_id, pids_cgroup=pids)


_PYTHON_FOLDERS: dict[tuple, list[str]] = {}
_DUMPABLE_OFF: list[bool] = []
_CONTAINMENT_WARNED: list[str] = []


def _python_folders(private: list[str]) -> list[str]:
    key = (tuple(sys.path), tuple(private))
    if key not in _PYTHON_FOLDERS:
        _PYTHON_FOLDERS[key] = containment.python_folders(KIT_ROOT, private)
    return _PYTHON_FOLDERS[key]


def _warn_once(text: str) -> None:
    if text not in _CONTAINMENT_WARNED:
        _CONTAINMENT_WARNED.append(text)
        print(f"grader: warning: {text}", file=sys.stderr, flush=True)


def folder_bytes(folder: str, most: int = 250_000) -> tuple[int, int]:
    """(bytes the files below ``folder`` take on disk, entries), looking at ``most`` entries at most."""
    total, seen, pending = 0, 0, [folder]
    while pending and seen < most:
        try:
            with os.scandir(pending.pop()) as entries:
                for entry in entries:
                    seen += 1
                    try:
                        if entry.is_dir(follow_symlinks=False):
                            pending.append(entry.path)
                        else:
                            total += entry.stat(follow_symlinks=False).st_blocks * 512
                    except OSError:
                        continue
        except OSError:
            continue
    return total, seen


def _free_bytes(folder: str) -> tuple[int, int] | None:
    """(bytes, files) that can still be made on ``folder``'s filesystem."""
    try:
        stats = os.statvfs(folder)
        return stats.f_bavail * stats.f_frsize, stats.f_favail
    except (OSError, AttributeError):
        return None


def _is_pid(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def _parent_of(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as handle:
            return next(int(line.split()[1]) for line in handle if line.startswith("PPid:"))
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def _process_gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as handle:
            return handle.read().rsplit(")", 1)[-1].split()[0] in ("Z", "X")
    except (OSError, IndexError):
        return True


class _Frames:
    """The child's messages, read off its end of the pipe with a deadline (multiprocessing's framing: a 4-byte
    big-endian length, or -1 and an 8-byte one, then the bytes), never more than ``limit`` bytes each.

    Connection.recv_bytes would block for as long as the child takes to finish a message it has begun."""

    HEADER = 4

    def __init__(self, descriptor: int, limit: int):
        self.descriptor = descriptor
        self.limit = limit
        self.buffer = bytearray()

    def _complete(self) -> bytes | None:
        if len(self.buffer) < 4:
            return None
        size, header = int.from_bytes(self.buffer[:4], "big", signed=True), 4
        if size == -1:
            if len(self.buffer) < 12:
                return None
            size, header = int.from_bytes(self.buffer[4:12], "big"), 12
        if size < 0 or size > self.limit:
            raise ValueError(f"a message of {size} bytes")
        if len(self.buffer) < header + size:
            return None
        frame = bytes(self.buffer[header:header + size])
        del self.buffer[:header + size]
        return frame

    def next(self, timeout: float) -> bytes | None:
        """The next whole message, None when none is complete within ``timeout`` s; EOFError when the child's end
        is closed; ValueError for a message larger than the limit."""
        import select

        end = time.monotonic() + timeout
        while True:
            frame = self._complete()
            if frame is not None:
                return frame
            left = end - time.monotonic()
            if left <= 0:
                return None
            readable, _, _ = select.select([self.descriptor], [], [], left)
            if not readable:
                return None
            chunk = os.read(self.descriptor, 1 << 20)
            if not chunk:
                raise EOFError
            self.buffer += chunk


class _PolledFrames:
    """The same as _Frames where a pipe cannot be waited for with select (Windows' named pipes): through the
    connection's own poll and recv_bytes."""

    def __init__(self, connection, limit: int):
        self.connection = connection
        self.limit = limit

    def next(self, timeout: float) -> bytes | None:
        if not self.connection.poll(timeout):
            return None
        return self.connection.recv_bytes(maxlength=self.limit)


def _frames_of(connection, limit: int = 64 * 1024 * 1024):
    return _Frames(connection.fileno(), limit) if os.name == "posix" else _PolledFrames(connection, limit)


def _text(value, most: int = 20_000) -> str:
    return value[:most] if isinstance(value, str) else ("" if value is None else repr(value)[:most])


def _number(value, default: float = 0.0) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else default


def clean_error(error) -> dict | None:
    """An error as the checks read it (str fields, a list of function names...), whatever the child sent."""
    if error is None:
        return None
    if not isinstance(error, dict):
        return {"kind": "protocol", "type": "ProtocolError", "traceback": "",
                "message": "the submission's process sent an error that is not one"}
    cleaned = {key: _text(error.get(key, ""), 4000) for key in ("type", "kind", "message", "traceback")}
    cleaned["kind"] = cleaned["kind"] or "error"
    cleaned["in_student_code"] = bool(error.get("in_student_code", False))
    functions = error.get("functions", [])
    cleaned["functions"] = [_text(name, 200) for name in functions[:50]] if isinstance(functions, list) else []
    cleaned["line"] = _text(error.get("line", ""), 2000)  # the student's line where it happened, as text
    attribute = error.get("attribute")
    if isinstance(attribute, dict):
        of = attribute.get("of", [])
        cleaned["attribute"] = {"name": _text(attribute.get("name", ""), 200),
                                "of": [_text(name, 200) for name in of[:50]] if isinstance(of, list) else []}
    syntax = error.get("syntax")
    if isinstance(syntax, dict):
        line = syntax.get("line")
        cleaned["syntax"] = {"line": line if isinstance(line, int) and not isinstance(line, bool) else None,
                             "text": _text(syntax.get("text", ""), 2000), "msg": _text(syntax.get("msg", ""), 2000)}
    return cleaned


def clean_report(report) -> dict | None:
    """The fields of a child's "ready" or "result" message, each of the type the grader reads; None if it is not
    a dict at all."""
    if not isinstance(report, dict):
        return None
    cleaned = {"seconds": _number(report.get("seconds")), "output": _text(report.get("output", "")),
               "output_chars": int(_number(report.get("output_chars")))}
    if "value" in report:
        cleaned["value"] = report["value"]
    if report.get("error") is not None:
        cleaned["error"] = clean_error(report["error"])
    if report.get("init_failure") is not None:
        cleaned["init_failure"] = clean_error(report["init_failure"])
    counts = report.get("counts")
    if isinstance(counts, dict):
        cleaned["counts"] = {key: _number(counts.get(key)) for key in ("steps", "fits", "seconds")}
        cleaned["counts"]["steps"], cleaned["counts"]["fits"] = (int(cleaned["counts"]["steps"]),
                                                                 int(cleaned["counts"]["fits"]))
    return cleaned


def _shape(message) -> tuple | None:
    """The message as (kind, ...) with each part of the type its kind needs, or None: a malformed message."""
    if not isinstance(message, (tuple, list)) or not message or not isinstance(message[0], str):
        return None
    kind = message[0]
    if kind in ("ready", "result") and len(message) == 2:
        report = clean_report(message[1])
        return None if report is None else (kind, report)
    if kind == "contained" and len(message) == 2 and isinstance(message[1], dict):
        return message[0], message[1]
    if (kind == "env" and len(message) == 4 and isinstance(message[1], int) and isinstance(message[2], str)
            and isinstance(message[3], list)):
        return tuple(message)
    return None


PROTOCOL = {"kind": "protocol", "type": "ProtocolError", "traceback": ""}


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
        """What the child process runs: grader.sandbox.worker.main (a test gives a scripted stand-in)."""
        self.seed = seed
        """The child's own seed (``grader.seed.GraderSeed.for_child``): derived from the grader's, which the child
        never receives."""
        self.process = None
        self.connection = None
        self.frames: _Frames | None = None
        self.load: dict | None = None
        self.starts = 0
        self.stop = threading.Event()
        """Set to end this child's current and future operations (a check run alongside is cancelled)."""
        self.deadline: float | None = None
        """time.monotonic() after which no operation runs: the grade's report must be done by then."""
        self.user: Unprivileged | None = None
        """The child's own user, when the grader runs as root (Linux)."""
        self.workdir: str | None = None
        """The child's fresh working folder, when it is contained and not a user of its own (whose home it is)."""
        self.contained: dict | None = None
        """What the child applied of its containment (grader.sandbox.containment), as it said before any student code."""
        self.cgroup: containment.PidsCgroup | None = None
        """The child's pids cgroup, where it keeps root's user id (RLIMIT_NPROC does not limit root's)."""
        self.refused_at_limit = 0
        """Forks and threads the child's pids cgroup refused so far (said with the error they caused)."""
        self.free_at_start: tuple[int, int] | None = None
        self.containment_seconds = 0.0
        """What containing the child cost this process so far (its plan, its folder, waiting for its end)."""
        self.child_containment_seconds = 0.0
        """What the children said containing themselves cost them (benchmarks/grader_time.py)."""

    # -- life cycle ----------------------------------------------------------

    def _plan(self) -> dict | None:
        """How the child confines itself (grader.sandbox.containment), or None (--containment off, not Linux)."""
        chosen = containment.mode()
        if chosen == "off" or not sys.platform.startswith("linux"):
            return None
        how, own_uid = containment_kind()
        features = containment.probe(how)
        if self.user is None:
            self.workdir = tempfile.mkdtemp(prefix="grader-child-")
        workdir = self.user.home if self.user is not None else self.workdir
        path = self.user.path if self.user is not None else self.path
        submission = os.path.dirname(path) if containment.folder_is_its_own(path) else path
        private = [os.path.expanduser("~"), KIT_ROOT, os.getcwd(), os.path.dirname(self.path)]
        if runs_as_root() and self.user is None:  # root's user id stays: a pids cgroup limits its processes
            self.cgroup = containment.PidsCgroup.create(containment.PROCESS_LIMIT)
            self.refused_at_limit = 0
        if not _DUMPABLE_OFF:  # the grader's /proc entries and memory: root's alone, even for its own user id
            containment.set_dumpable(False)
            _DUMPABLE_OFF.append(True)
        return {"mode": chosen, "namespaces": features.get("namespaces"), "landlock": features.get("landlock", 0),
                "seccomp": features.get("seccomp", False), "workdir": workdir, "submission": [submission],
                "python": _python_folders(private), "shared_uid": not own_uid,
                "drop_capabilities": runs_as_root() and self.user is None,
                "pids_cgroup": self.cgroup.path if self.cgroup is not None else None,
                "pids_cgroup_missing": (runs_as_root() and self.user is None and self.cgroup is None
                                        and containment.pids_parent() is not None)}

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
        if runs_as_root() and sys.platform.startswith("linux") and not _root_stays():
            self.user = Unprivileged(self.path)
            user = {"uid": self.user.uid, "home": self.user.home, "path": self.user.path}
        else:
            user = None
        began = time.perf_counter()
        plan = self._plan()
        self.containment_seconds += time.perf_counter() - began
        self.process = context.Process(target=self.child_main, args=(child_end, self.path, self.seed, KIT_ROOT, user,
                                                                 sorted(self.operations), plan),
                                       daemon=True, name="grader-submission")
        with _SPAWNING:  # the spawned interpreter inherits os.environ as it is now: without the grader's seed
            secret = os.environ.pop(SEED_VARIABLE, None)
            # One thread until the child has confined itself (NumPy's OpenBLAS starts its own at import).
            threads = os.environ.get("OPENBLAS_NUM_THREADS")
            if plan:
                os.environ["OPENBLAS_NUM_THREADS"] = "1"
            try:
                self.process.start()
            finally:
                if secret is not None:
                    os.environ[SEED_VARIABLE] = secret
                if plan:
                    if threads is None:
                        os.environ.pop("OPENBLAS_NUM_THREADS", None)
                    else:
                        os.environ["OPENBLAS_NUM_THREADS"] = threads
        child_end.close()
        self.connection = parent_end
        self.frames = _frames_of(parent_end)
        self.starts += 1
        start = time.monotonic()
        self.free_at_start = _free_bytes(plan["workdir"]) if plan else None
        deadline = min(time.monotonic() + IMPORT_TIMEOUT, self.deadline or float("inf"))
        message = self._receive(deadline)
        if plan and not isinstance(message, Outcome):
            message = self._contained(message, plan) or self._receive(deadline)
        if isinstance(message, Outcome):  # died or hung while importing
            kind = message.error["kind"]
            what = {"timeout": f"importing the file did not finish within {IMPORT_TIMEOUT:.0f} s",
                    "died": message.error["message"].replace("the process", "importing the file")}.get(
                kind, "importing the file: " + message.error["message"])
            self.load = {"error": {"type": kind, "kind": "import_" + kind, "message": what, "traceback": ""},
                         "seconds": time.monotonic() - start, "output": "", "output_chars": 0}
            self._say_the_limit(self.load["error"])
            self.kill()
        elif message[0] != "ready":
            self.load = {"error": {"type": "ProtocolError", "kind": "import_protocol", "traceback": "",
                                   "message": f"importing the file: its process sent an unexpected message "
                                              f"({message[0]!r}) instead of its import report"},
                         "seconds": time.monotonic() - start, "output": "", "output_chars": 0}
            self.kill()
        else:
            self.load = message[1]
            self._say_the_limit(self.load.get("error"))
        return self.load

    def _say_the_limit(self, error: dict | None) -> None:
        """An error the child met after its pids cgroup refused a fork or a thread: its message says so (the
        student's own error, BlockingIOError, would not say why)."""
        if not isinstance(error, dict) or self.cgroup is None:
            return
        refused = self.cgroup.refused()
        if refused > self.refused_at_limit:
            self.refused_at_limit = refused
            error["message"] = (f"{error.get('message', '')} (its processes and threads reached the grader's limit "
                                f"of {containment.PROCESS_LIMIT}: the kernel refused {refused:,} more)")

    def _contained(self, message: tuple, plan: dict) -> Outcome | None:
        """The child's first message: what it applied of its containment (sent before any student code ran).
        None when it is as planned, or an Outcome that ends the start."""
        if message[0] != "contained":
            return Outcome(error={**PROTOCOL, "message": "its process did not say how it is contained"})
        applied = message[1]
        failed = [_text(item, 300) for item in applied.get("failed", [])] if isinstance(
            applied.get("failed", []), list) else ["?"]
        self.contained = {"failed": failed, "landlock": applied.get("landlock", 0),
                          "namespaces": bool(applied.get("namespaces")), "seccomp": bool(applied.get("seccomp")),
                          "seconds": _number(applied.get("seconds"))}
        worker, reaper = applied.get("pid"), applied.get("reaper")
        if applied.get("namespaces") and not (_is_pid(worker) and _is_pid(reaper) and _parent_of(worker) == reaper
                                              and _parent_of(reaper) == self.process.pid):
            failed.append("its process inside the namespaces could not be found")
            worker = reaper = None
        self.contained["pid"], self.contained["reaper"] = (worker, reaper) if _is_pid(worker) else (None, None)
        if plan.get("pids_cgroup_missing"):  # the header says a pids cgroup limits it: say it was not made
            failed.append("its pids cgroup could not be made")
        if plan.get("pids_cgroup"):
            if not applied.get("pids_cgroup"):
                failed.append("its pids cgroup was not joined")
            elif self.process.pid not in self.cgroup.members():
                failed.append("its process is not in its pids cgroup")
        if isinstance(applied.get("threads"), int) and applied["threads"] > 1:
            failed.append(f"Landlock: {applied['threads']} threads were running, only one is confined")
        self.child_containment_seconds += self.contained["seconds"]
        if not failed:
            return None
        if plan["mode"] == "required":
            return Outcome(error={"kind": "containment", "type": "ContainmentFailed", "traceback": "",
                                  "message": "the grader could not contain the submission's process as "
                                             "--containment required demands (" + "; ".join(failed) + ")"})
        _warn_once("the submission's process could not be contained as planned: " + "; ".join(failed))
        return None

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
        began = time.perf_counter()
        reaper = (self.contained or {}).get("reaper")
        if reaper:  # its death kills every process left in the child's PID namespace
            for _attempt in range(100):
                if _process_gone(reaper):
                    break
                try:
                    os.kill(reaper, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
                time.sleep(0.02)
        self.contained = None
        if self.cgroup is not None:  # what is left in it (nothing, after the namespace's end) killed, then removed
            self.cgroup.end()
            self.cgroup = None
        if self.user is not None:
            self.user.end()
            self.user = None
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)
            self.workdir = None
        self.containment_seconds += time.perf_counter() - began
        if self.connection is not None:
            self.connection.close()
        self.process = None
        self.connection = None
        self.frames = None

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
        if left <= 1.0:
            return Outcome(error=dict(DEADLINE))
        if not self.alive:
            load = self.start()
            if "error" in load:
                return Outcome(error={"kind": "import", "type": "ImportFailed", "message": "the file could not be imported",
                                      "traceback": ""})
        clamped = self.deadline is not None and self.deadline < time.monotonic() + timeout
        deadline = min(time.monotonic() + timeout, self.deadline or float("inf"))
        try:
            self.connection.send_bytes(wire.dumps(("op", name, arguments or {})))
        except (OSError, ValueError):
            pass  # it died: the next receive says so
        while True:
            message = self._receive(deadline)
            if isinstance(message, Outcome):
                if message.error and message.error["kind"] == "timeout":
                    message.error = dict(DEADLINE) if clamped else {
                        **message.error, "message": f"did not finish within {timeout:.0f} s"}
                self._say_the_limit(message.error)
                self.kill()  # the next operation gets a fresh child
                return message
            kind = message[0]
            if kind == "env" and envs is not None and message[1] in envs:
                _kind, handle, method, env_arguments = message
                try:
                    reply = envs[handle].handle(method, env_arguments)
                except Exception as error:  # noqa: BLE001 - arguments the env cannot take are the child's error
                    reply = ("env_error", f"the grader's env could not take that call ({type(error).__name__})")
                try:
                    self.connection.send_bytes(wire.dumps(reply))
                except (OSError, ValueError):
                    pass
                continue
            if kind == "result":
                result = message[1]
                self._say_the_limit(result.get("error"))
                return Outcome(value=result.get("value"), error=result.get("error"), seconds=result["seconds"],
                               output=result["output"], output_chars=result["output_chars"],
                               init_failure=result.get("init_failure"))
            self.kill()
            return Outcome(error={**PROTOCOL, "message": f"the submission's process sent an unexpected message ({kind!r})"})

    def _receive(self, deadline: float):
        """The child's next message, of a known shape, or an Outcome saying why there is none. Never raises."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return Outcome(error={"kind": "timeout", "type": "Timeout", "message": "timed out", "traceback": ""})
            if STOP.is_set() or self.stop.is_set():
                return Outcome(error={"kind": "interrupted", "type": "Interrupted", "traceback": "",
                                      "message": "grading was interrupted"})
            memory = resident_bytes((self.contained or {}).get("pid") or self.process.pid)
            if memory is not None and memory > memory_limit():
                return Outcome(error={"kind": "memory", "type": "MemoryLimit", "traceback": "",
                                      "message": f"used more than {memory_limit() // 2**20:,} MB of memory "
                                                 f"({memory // 2**20:,} MB) and was stopped"})
            filled = self._filled_disk()
            if filled:
                return Outcome(error={"kind": "memory", "type": "DiskLimit", "traceback": "", "message": filled})
            try:
                frame = self.frames.next(min(remaining, 0.25))
                if frame is None:
                    if self.process.is_alive():
                        continue
                else:
                    message = _shape(wire.loads(frame))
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
                                  "message": f"the process ended with exit code {code}" + _exit_hint(code)})

    def _filled_disk(self) -> str | None:
        """Why the child must stop for what it wrote into its working folder, or None."""
        folder = self.user.home if self.user is not None else self.workdir
        if folder is None or self.free_at_start is None:
            return None
        free = _free_bytes(folder)
        if free is None:
            return None
        if (self.free_at_start[0] - free[0] <= containment.DISK_LIMIT
                and self.free_at_start[1] - free[1] <= containment.FILES_LIMIT):
            return None
        used, files = folder_bytes(folder)  # the disk may have filled for another reason: count its own folder
        if files > containment.FILES_LIMIT:
            return f"made more than {containment.FILES_LIMIT:,} files and was stopped"
        if used <= containment.DISK_LIMIT:
            return None
        return (f"wrote more than {containment.DISK_LIMIT // 2**20:,} MB of files ({used // 2**20:,} MB) and was "
                "stopped")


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
