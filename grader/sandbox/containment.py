"""Containing a submission's process: what it may read, write, reach and start, and how long it may outlive.

The child (``grader.sandbox.worker``) confines itself before the submission is
imported, on Linux, root or not:

- **Namespaces** (``unshare``): a network namespace of its own (no interface
  but a loopback that is down) and a PID namespace for everything it starts,
  whose first process (a small reaper forked here) takes every orphan in; when
  the child ends, the reaper dies with it and the kernel kills every process
  left in the namespace, one that left the session with ``setsid()`` and a
  double fork included. An ordinary user gets them through an unprivileged
  user namespace (its own user id mapped to itself, no capability outside);
  root creates them directly, before it becomes the child's user id.
- **Landlock** (``landlock_create_ruleset``/``add_rule``/``restrict_self``):
  reads only below the interpreter's folders and packages, the system's
  libraries, the grader's own package and the submission's file (or its
  folder, where no other submission sits beside it), a few files of ``/etc``,
  ``/proc/self`` and ``/sys/devices/system/cpu``; writes only its own fresh
  working folder and ``/dev/null``; no TCP bind or connect (ABI 4); no signal
  to, and no abstract socket of, a process outside (ABI 6). Landlock also
  refuses ``ptrace`` of any process outside, since ABI 1. It is applied after
  TensorFlow, Keras and gymnasium are imported, while the process still has
  one thread: Landlock restricts the calling thread and those it starts later
  (ABI 7 has no way to restrict threads already running), so the parent sets
  ``OPENBLAS_NUM_THREADS=1`` for it, and the child checks.
- **seccomp**: ``socket()`` fails for every family (no TCP, UDP, DNS, or
  connection to a Unix socket on disk such as a session's D-Bus or ssh-agent,
  which Landlock ABI 7 does not cover), and so do ``io_uring_setup``,
  ``ptrace`` and ``process_vm_readv``/``writev``.
- **Limits** (``setrlimit``): processes (per user id, counted in its own user
  namespace), open files, the size of one file, no core files. The grader
  also stops a child whose working folder grows past ``DISK_LIMIT``. Where
  the child keeps root's user id (the grader is root, its Python in a private
  folder), which RLIMIT_NPROC never limits, a **pids cgroup** of its own
  (``PidsCgroup``: cgroup v1's pids controller, mounted on a private folder
  where it is not mounted) holds it to ``PROCESS_LIMIT`` instead: the child
  joins it first thing, and the grader kills what is left in it and removes
  it when the child ends.
- The grader itself becomes non-dumpable (``PR_SET_DUMPABLE`` 0): its
  ``/proc/<pid>/environ``, memory and ``ptrace`` are then root's alone even
  for a child of the same user id.

Landlock is called through ``ctypes``, in a few lines, with the structures and
flags of the kernel's ``include/uapi/linux/landlock.h`` (the syscall numbers
444-446 are those of every architecture's unified table). The ``landlock``
package of PyPI would be one more dependency for every student's machine and
CI, is a development release (1.0.0.dev5), and would still leave seccomp,
namespaces and limits to ``ctypes``; the calls themselves are three, with
structures of two or three 64-bit fields.

Everything is probed first (``probe()``, once per grader process: a forked
process tries exactly what a child will do) and falls back: where a feature is
missing (an old kernel, a container without user namespaces, macOS, Windows),
grading carries on without it, and the report's header says what is and is
not contained (``describe``). ``--containment required`` refuses to grade
instead; ``--containment off`` (or ``GRADER_CONTAINMENT=off``) turns all of
this off, for debugging the grader itself.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform
import sys
import threading

try:
    import resource
except ImportError:  # Windows: no limits of this kind, and nothing here is called there
    resource = None

MODES = ("auto", "required", "off")
MODE_VARIABLE = "GRADER_CONTAINMENT"
"""The mode where no --containment is given (a hosted grader's environment); default: auto."""

_MODE: list[str] = []


def set_mode(mode: str | None) -> None:
    """--containment's value, for this grader process (None: $GRADER_CONTAINMENT, else auto)."""
    _MODE[:] = [mode] if mode else []


def mode() -> str:
    chosen = _MODE[0] if _MODE else os.environ.get(MODE_VARIABLE, "auto").strip().lower() or "auto"
    return chosen if chosen in MODES else "auto"


# -- limits -------------------------------------------------------------------

PROCESS_LIMIT = 256
"""Processes and threads of the child's user id (in its own user namespace): TensorFlow takes about 10."""
OPEN_FILES_LIMIT = 1024
FILE_SIZE_LIMIT = 64 * 1024 * 1024
"""Bytes of one file the child writes (a saved model of the exercise is under 1 MB)."""
DISK_LIMIT = 512 * 1024 * 1024
"""Bytes the child's working folder may hold before the grader stops it."""
FILES_LIMIT = 200_000
"""Files (inodes) the child may make before the grader stops it."""

# -- the kernel's constants ------------------------------------------------------

SYS_LANDLOCK = {"x86_64": (444, 445, 446), "aarch64": (444, 445, 446), "arm64": (444, 445, 446)}
LANDLOCK_CREATE_RULESET_VERSION = 1
LANDLOCK_RULE_PATH_BENEATH = 1
FS_EXECUTE, FS_WRITE_FILE, FS_READ_FILE, FS_READ_DIR = 1 << 0, 1 << 1, 1 << 2, 1 << 3
FS_REMOVE_DIR, FS_REMOVE_FILE, FS_MAKE_CHAR, FS_MAKE_DIR = 1 << 4, 1 << 5, 1 << 6, 1 << 7
FS_MAKE_REG, FS_MAKE_SOCK, FS_MAKE_FIFO, FS_MAKE_BLOCK, FS_MAKE_SYM = 1 << 8, 1 << 9, 1 << 10, 1 << 11, 1 << 12
FS_REFER, FS_TRUNCATE, FS_IOCTL_DEV = 1 << 13, 1 << 14, 1 << 15
NET_BIND_TCP, NET_CONNECT_TCP = 1 << 0, 1 << 1
SCOPE_ABSTRACT_UNIX_SOCKET, SCOPE_SIGNAL = 1 << 0, 1 << 1
FILE_RIGHTS = FS_EXECUTE | FS_WRITE_FILE | FS_READ_FILE | FS_TRUNCATE | FS_IOCTL_DEV
"""The rights that apply to a file (a rule on a file may hold only these)."""
READ = FS_EXECUTE | FS_READ_FILE | FS_READ_DIR

PR_SET_PDEATHSIG, PR_SET_DUMPABLE, PR_SET_NO_NEW_PRIVS, PR_GET_SECCOMP = 1, 4, 38, 21
CLONE_NEWNS, CLONE_NEWUSER, CLONE_NEWPID, CLONE_NEWNET = 0x00020000, 0x10000000, 0x20000000, 0x40000000
SECCOMP_SET_MODE_FILTER, SECCOMP_FILTER_FLAG_TSYNC = 1, 1
AUDIT_ARCH = {"x86_64": 0xC000003E, "aarch64": 0xC00000B7, "arm64": 0xC00000B7}
SYS_SECCOMP = {"x86_64": 317, "aarch64": 277, "arm64": 277}
DENIED_CALLS = {
    # name: (x86_64, aarch64, errno)
    "socket": (41, 198, errno.EACCES),
    "io_uring_setup": (425, 425, errno.ENOSYS),
    "ptrace": (101, 117, errno.EPERM),
    "process_vm_readv": (310, 270, errno.EPERM),
    "process_vm_writev": (311, 271, errno.EPERM),
}

_MACHINE = platform.machine().lower()
_LIBC = None


def _libc():
    global _LIBC
    if _LIBC is None:
        _LIBC = ctypes.CDLL(None, use_errno=True)
        _LIBC.syscall.restype = ctypes.c_long
    return _LIBC


def _check(result: int, what: str) -> int:
    if result < 0:
        number = ctypes.get_errno()
        raise OSError(number, f"{what}: {os.strerror(number)}")
    return result


class _RulesetAttr(ctypes.Structure):
    _fields_ = [("handled_access_fs", ctypes.c_uint64), ("handled_access_net", ctypes.c_uint64),
                ("scoped", ctypes.c_uint64)]


class _PathBeneath(ctypes.Structure):
    _pack_ = 1  # __attribute__((packed)): 12 bytes
    _fields_ = [("allowed_access", ctypes.c_uint64), ("parent_fd", ctypes.c_int32)]


def landlock_abi() -> int:
    """The kernel's Landlock ABI version (0: none, or not on Linux x86_64/aarch64)."""
    if not sys.platform.startswith("linux") or _MACHINE not in SYS_LANDLOCK:
        return 0
    create = SYS_LANDLOCK[_MACHINE][0]
    version = _libc().syscall(create, None, ctypes.c_size_t(0), ctypes.c_uint32(LANDLOCK_CREATE_RULESET_VERSION))
    return max(0, int(version))


def handled_fs(abi: int) -> int:
    rights = (1 << 13) - 1  # ABI 1: EXECUTE .. MAKE_SYM
    if abi >= 2:
        rights |= FS_REFER
    if abi >= 3:
        rights |= FS_TRUNCATE
    if abi >= 5:
        rights |= FS_IOCTL_DEV
    return rights


def restrict_landlock(abi: int, rules: list[tuple[str, int]]) -> list[str]:
    """Allow only ``rules`` ((path, rights) pairs; missing paths are skipped) from now on, for this thread and
    every thread and process it starts; no TCP (ABI 4), no signal or abstract socket outside (ABI 6).

    Returns the paths skipped (absent). Needs no_new_privs, set before.
    """
    create, add, restrict = SYS_LANDLOCK[_MACHINE]
    libc = _libc()
    fs = handled_fs(abi)
    attribute = _RulesetAttr(fs, NET_BIND_TCP | NET_CONNECT_TCP if abi >= 4 else 0,
                             SCOPE_ABSTRACT_UNIX_SOCKET | SCOPE_SIGNAL if abi >= 6 else 0)
    size = 24 if abi >= 6 else 16 if abi >= 4 else 8
    ruleset = _check(libc.syscall(create, ctypes.byref(attribute), ctypes.c_size_t(size), ctypes.c_uint32(0)),
                     "landlock_create_ruleset")
    skipped = []
    try:
        for path, rights in rules:
            try:
                descriptor = os.open(path, os.O_PATH | os.O_CLOEXEC)
            except OSError:
                skipped.append(path)
                continue
            try:
                allowed = rights & fs
                if not os.path.isdir(f"/proc/self/fd/{descriptor}"):
                    allowed &= FILE_RIGHTS
                rule = _PathBeneath(allowed, descriptor)
                _check(libc.syscall(add, ctypes.c_int(ruleset), ctypes.c_int(LANDLOCK_RULE_PATH_BENEATH),
                                    ctypes.byref(rule), ctypes.c_uint32(0)), f"landlock_add_rule({path})")
            finally:
                os.close(descriptor)
        _check(libc.syscall(restrict, ctypes.c_int(ruleset), ctypes.c_uint32(0)), "landlock_restrict_self")
    finally:
        os.close(ruleset)
    return skipped


def seccomp_filter_available() -> bool:
    return (sys.platform.startswith("linux") and _MACHINE in AUDIT_ARCH
            and _libc().prctl(PR_GET_SECCOMP, 0, 0, 0, 0) >= 0)


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_uint16), ("jt", ctypes.c_uint8), ("jf", ctypes.c_uint8), ("k", ctypes.c_uint32)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(_SockFilter))]


def deny_calls() -> None:
    """A seccomp filter, on every thread of the process: DENIED_CALLS fail with their errno, as do system calls
    of another architecture (x86's 32-bit and x32 calls from a 64-bit process)."""
    load, jump_equal, jump_above_or_equal, give = 0x20, 0x15, 0x35, 0x06
    allow, fail = 0x7FFF0000, 0x00050000
    arm = _MACHINE != "x86_64"
    program = [(load, 0, 0, 4), (jump_equal, 1, 0, AUDIT_ARCH[_MACHINE]), (give, 0, 0, fail | errno.ENOSYS),
               (load, 0, 0, 0)]
    if not arm:
        program += [(jump_above_or_equal, 0, 1, 0x40000000), (give, 0, 0, fail | errno.ENOSYS)]
    for numbers in DENIED_CALLS.values():
        program += [(jump_equal, 0, 1, numbers[1 if arm else 0]), (give, 0, 0, fail | numbers[2])]
    program.append((give, 0, 0, allow))
    filters = (_SockFilter * len(program))(*[_SockFilter(*instruction) for instruction in program])
    prog = _SockFprog(len(program), filters)
    _check(_libc().syscall(SYS_SECCOMP[_MACHINE], ctypes.c_uint(SECCOMP_SET_MODE_FILTER),
                           ctypes.c_uint(SECCOMP_FILTER_FLAG_TSYNC), ctypes.byref(prog)), "seccomp")


def no_new_privileges() -> None:
    _check(_libc().prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), "prctl(PR_SET_NO_NEW_PRIVS)")


def drop_capabilities() -> None:
    """No capability left (effective, permitted, inheritable): root's id stays, root's powers go."""

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32)]

    _check(_libc().capset(ctypes.byref(Header(0x20080522, 0)), (Data * 2)()), "capset")


def unshare(flags: int) -> None:
    _check(_libc().unshare(ctypes.c_int(flags)), "unshare")


def _write(path: str, text: str) -> None:
    descriptor = os.open(path, os.O_WRONLY)
    try:
        os.write(descriptor, text.encode())
    finally:
        os.close(descriptor)


def enter_namespaces(how: str) -> None:
    """A network namespace and a PID namespace for the processes started from now on.

    ``how``: "root" (the grader runs as root: created directly, before the
    child becomes its user id) or "user" (through a user namespace that maps
    the process's user and group ids to themselves, so ``getuid()`` is
    unchanged and nothing outside is within its capabilities).
    """
    if how == "root":
        unshare(CLONE_NEWNET | CLONE_NEWPID)
        return
    uid, gid = os.geteuid(), os.getegid()
    unshare(CLONE_NEWUSER | CLONE_NEWNET | CLONE_NEWPID)
    _write("/proc/self/uid_map", f"{uid} {uid} 1\n")
    _write("/proc/self/setgroups", "deny\n")
    _write("/proc/self/gid_map", f"{gid} {gid} 1\n")


def _quiet(keep: int) -> None:
    """fds 0-2 on /dev/null, every other one closed but ``keep``."""
    null = os.open(os.devnull, os.O_RDWR)
    for descriptor in (0, 1, 2):
        os.dup2(null, descriptor)
    for descriptor in range(3, 4096):
        if descriptor != keep:
            try:
                os.close(descriptor)
            except OSError:
                pass


def split_into_namespace() -> dict:
    """After ``enter_namespaces``: the process the grader started (the shim) forks the PID namespace's first
    process (the reaper), which forks the worker; only the worker returns from here.

    A process whose PID namespace for children is not its own cannot start
    threads, so the work is done by the worker, inside. The reaper takes in
    every orphan; when the worker ends, it tells the shim how and exits, and
    the kernel kills every process left in the namespace (one that left the
    session with ``setsid()`` and a double fork included). The shim, outside,
    ends as the worker did (the grader reads its exit code), and its death
    (killed by the grader) takes the reaper with it, and so everything inside.
    Returns the worker's and the reaper's process ids as the grader sees them.
    """
    status_read, status_write = os.pipe()
    reaper = os.fork()
    if reaper == 0:
        try:
            _libc().prctl(PR_SET_PDEATHSIG, 9, 0, 0, 0)
            os.close(status_read)
            worker = os.fork()
            if worker == 0:
                os.close(status_write)
                me = int(os.readlink("/proc/self"))  # /proc is the grader's: its numbers are the grader's
                with open("/proc/self/status", encoding="ascii") as handle:
                    parent = next(int(line.split()[1]) for line in handle if line.startswith("PPid:"))
                return {"pid": me, "reaper": parent}
            _reap(worker, status_write)
        except BaseException:  # noqa: BLE001 - never back into the caller's code from the reaper
            os._exit(70)
    os.close(status_write)
    _shim(reaper, status_read)
    raise AssertionError("unreachable")


def _reap(worker: int, status_write: int) -> None:
    """The reaper (PID 1 of the namespace): reap every process that ends; when the worker does, say how, exit."""
    _quiet(status_write)
    import time

    while True:
        try:
            pid, status = os.waitpid(-1, 0)
        except ChildProcessError:
            time.sleep(0.2)
            continue
        except BaseException:  # noqa: BLE001
            continue
        if pid == worker:
            os.write(status_write, str(status).encode())
            os._exit(0)


def _shim(reaper: int, status_read: int) -> None:
    """The process the grader started: wait for the reaper's word on the worker, then end the same way."""
    import signal

    try:
        _quiet(status_read)
        chunks = []
        while True:
            try:
                chunk = os.read(status_read, 64)
            except InterruptedError:
                continue
            if not chunk:
                break
            chunks.append(chunk)
        try:
            _pid, reaper_status = os.waitpid(reaper, 0)
        except ChildProcessError:
            reaper_status = 0
        text = b"".join(chunks).decode("ascii", "replace").strip()
        status = int(text) if text.isdigit() else reaper_status
        if os.WIFSIGNALED(status):
            number = os.WTERMSIG(status)
            signal.signal(number, signal.SIG_DFL)
            os.kill(os.getpid(), number)
        code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else 70
    except BaseException:  # noqa: BLE001
        code = 70
    os._exit(code)


# -- a pids cgroup: the process limit where the child keeps root's user id ----------------------------------------

MS_NOSUID, MS_NODEV, MS_NOEXEC, MNT_DETACH = 2, 4, 8, 2
_PIDS_PARENT: list = []
"""[the folder the children's pids cgroups are made in, or None], once found for this grader process."""
_PIDS_MOUNTED: list[str] = []
"""The private folder this grader process mounted cgroup v1's pids controller on (unmounted at its exit)."""
_PIDS_LOCK = threading.Lock()
_PIDS_NUMBER = [0]
_PIDS_EXIT: list[bool] = []
_PIDS_ALIVE: set[str] = set()
"""The children's pids cgroups not yet removed (removed at the grader's exit, whatever is left)."""


def _unescape(text: str) -> str:
    """A path of /proc/self/mountinfo (spaces and the like written as octal escapes, \\040)."""
    import re

    return re.sub(r"\\([0-7]{3})", lambda match: chr(int(match.group(1), 8)), text)


def pids_mounts() -> list[tuple[str, str]]:
    """(mount point, the hierarchy's folder it shows) of each cgroup v1 mount with the pids controller here."""
    found = []
    try:
        with open("/proc/self/mountinfo", encoding="utf-8", errors="replace") as handle:
            for line in handle:
                before, separator, after = line.partition(" - ")
                fields, tail = before.split(), after.split()
                if separator and len(fields) >= 5 and len(tail) >= 3 and tail[0] == "cgroup" and \
                        "pids" in tail[2].split(","):
                    found.append((_unescape(fields[4]), _unescape(fields[3])))
    except OSError:
        pass
    return found


def _own_pids_cgroup() -> str:
    """This process's cgroup in the v1 pids hierarchy ("/" at its root), from /proc/self/cgroup."""
    try:
        with open("/proc/self/cgroup", encoding="utf-8", errors="replace") as handle:
            for line in handle:
                _number, controllers, path = line.rstrip("\n").split(":", 2)
                if "pids" in controllers.split(","):
                    return path or "/"
    except (OSError, ValueError):
        pass
    return "/"


def _mount_pids() -> str | None:
    """cgroup v1's pids controller mounted on a private folder (where it is not mounted yet: root only), or None."""
    import tempfile

    folder = tempfile.mkdtemp(prefix="grader-pids-")
    os.chmod(folder, 0o700)
    libc = _libc()
    if libc.mount(b"cgroup", folder.encode(), b"cgroup", ctypes.c_ulong(MS_NOSUID | MS_NODEV | MS_NOEXEC),
                  b"pids") != 0:
        os.rmdir(folder)
        return None
    _PIDS_MOUNTED.append(folder)
    return folder


def release_pids_mount() -> None:
    """Remove what is left of the children's pids cgroups, and unmount the private mount (at the grader's exit)."""
    with _PIDS_LOCK:
        alive = sorted(_PIDS_ALIVE)
    for path in alive:
        PidsCgroup(path).end()
    with _PIDS_LOCK:
        while _PIDS_MOUNTED:
            folder = _PIDS_MOUNTED.pop()
            _libc().umount2(folder.encode(), MNT_DETACH)
            try:
                os.rmdir(folder)
            except OSError:
                pass
        _PIDS_PARENT.clear()


def pids_parent(mounts: list[tuple[str, str]] | None = None) -> str | None:
    """Where this grader process makes its children's pids cgroups (beneath its own), or None: not root, not Linux,
    or no cgroup v1 pids controller to be had (it is on cgroup v2, or the kernel has none). Found once, with a
    cgroup made and removed to be sure; the controller is mounted on a private folder where it is not mounted."""
    with _PIDS_LOCK:
        if _PIDS_PARENT:
            return _PIDS_PARENT[0]
        found = None
        if sys.platform.startswith("linux") and os.geteuid() == 0:
            try:
                found = _find_pids_parent(pids_mounts() if mounts is None else mounts)
            except OSError:
                found = None
        _PIDS_PARENT[:] = [found]
        if found is not None and not _PIDS_EXIT:
            import atexit

            atexit.register(release_pids_mount)  # whatever is left of the children's cgroups, and the mount
            _PIDS_EXIT.append(True)
        return found


def _find_pids_parent(mounts: list[tuple[str, str]]) -> str | None:
    own = _own_pids_cgroup()
    candidates = []
    for point, root in mounts:
        inside = own if root == "/" else own[len(root):] if _inside(own, root) else None
        if inside is not None:
            candidates.append(os.path.join(point, inside.lstrip("/")))
    if not candidates:
        mounted = _mount_pids()
        if mounted is None:
            return None
        candidates.append(os.path.join(mounted, own.lstrip("/")))
    for parent in candidates:
        trial = os.path.join(parent, f"grader-probe-{os.getpid()}-{os.urandom(4).hex()}")
        try:
            os.mkdir(trial, 0o755)
        except OSError:
            continue
        try:
            _write(os.path.join(trial, "pids.max"), str(PROCESS_LIMIT))
            return parent
        except OSError:
            continue
        finally:
            os.rmdir(trial)
    return None


class PidsCgroup:
    """One child's pids cgroup: at most ``limit`` processes and threads in it, whatever its user id (the kernel's
    RLIMIT_NPROC never limits root's). The child joins it first thing (``join_pids_cgroup``), and what it starts
    stays in it; ``end`` kills whatever is left and removes it."""

    def __init__(self, path: str):
        self.path = path

    @classmethod
    def create(cls, limit: int = PROCESS_LIMIT) -> "PidsCgroup | None":
        parent = pids_parent()
        if parent is None:
            return None
        with _PIDS_LOCK:
            _PIDS_NUMBER[0] += 1
            path = os.path.join(parent, f"grader-{os.getpid()}-{_PIDS_NUMBER[0]}")
        try:
            os.mkdir(path, 0o755)
        except OSError:
            return None
        with _PIDS_LOCK:
            _PIDS_ALIVE.add(path)
        made = cls(path)
        try:
            _write(os.path.join(path, "pids.max"), str(limit))
        except OSError:
            made.end()
            return None
        return made

    def members(self) -> list[int]:
        try:
            with open(os.path.join(self.path, "cgroup.procs"), encoding="ascii") as handle:
                return [int(line) for line in handle if line.strip().isdigit()]
        except OSError:
            return []

    def refused(self) -> int:
        """How many times a fork or a thread was refused at the limit (pids.events' max)."""
        try:
            with open(os.path.join(self.path, "pids.events"), encoding="ascii") as handle:
                return next((int(line.split()[1]) for line in handle if line.startswith("max ")), 0)
        except (OSError, ValueError, IndexError):
            return 0

    def end(self) -> None:
        """No new process in it (pids.max 0), every one in it killed, then it is removed."""
        import signal
        import time

        try:
            _write(os.path.join(self.path, "pids.max"), "0")
        except OSError:
            pass
        for _attempt in range(200):
            members = self.members()
            for pid in members:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
            try:
                os.rmdir(self.path)
                break
            except FileNotFoundError:
                break
            except OSError:
                time.sleep(0.01)
        with _PIDS_LOCK:
            _PIDS_ALIVE.discard(self.path)


def join_pids_cgroup(path: str) -> None:
    """In the child, first thing, while it is root: into its pids cgroup (OSError when it is not in it after)."""
    _write(os.path.join(path, "cgroup.procs"), str(os.getpid()))
    with open("/proc/self/cgroup", encoding="utf-8", errors="replace") as handle:
        mine = [line.rstrip("\n").split(":", 2)[2] for line in handle if "pids" in line.split(":")[1].split(",")]
    if not any(entry.rstrip("/").endswith("/" + os.path.basename(path)) for entry in mine):
        raise OSError(errno.EPERM, f"not in the pids cgroup after joining it ({mine})")


def threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 1


def tasks_of(uid: int) -> int:
    """Processes and threads whose real user id is ``uid`` (what RLIMIT_NPROC counts outside a user namespace)."""
    count = 0
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/status", encoding="ascii", errors="replace") as handle:
                fields = dict(line.split(":", 1) for line in handle if ":" in line)
            if int(fields["Uid"].split()[0]) == uid:
                count += int(fields.get("Threads", "1").strip() or 1)
        except (OSError, ValueError, KeyError, IndexError):
            continue
    return count


def set_limits(processes: int) -> None:
    for limit, value in ((resource.RLIMIT_NPROC, processes), (resource.RLIMIT_NOFILE, OPEN_FILES_LIMIT),
                         (resource.RLIMIT_FSIZE, FILE_SIZE_LIMIT), (resource.RLIMIT_CORE, 0)):
        _soft, hard = resource.getrlimit(limit)
        value = value if hard == resource.RLIM_INFINITY else min(value, hard)
        resource.setrlimit(limit, (value, value))


# -- what a child needs to read ------------------------------------------------

SYSTEM_READ = ("/usr", "/lib", "/lib64", "/lib32", "/libx32", "/bin", "/sbin")
"""The system's programs and libraries (world-readable, no user's data): a library loaded later, a subprocess."""
ETC_READ = ("/etc/ld.so.cache", "/etc/localtime", "/etc/passwd", "/etc/group", "/etc/nsswitch.conf",
            "/etc/host.conf", "/etc/hosts", "/etc/resolv.conf", "/etc/gai.conf", "/etc/mime.types",
            "/etc/os-release", "/etc/machine-id", "/etc/fonts", "/etc/matplotlibrc")
"""The few files of /etc a C library, Python or matplotlib reads; /etc as a whole holds root's secrets, which a
child running as root (its Python in a private folder) could read."""
RUNTIME_READ = ("/proc/self", "/proc/cpuinfo", "/proc/meminfo", "/proc/stat", "/sys/devices/system/cpu",
                "/sys/devices/system/node", "/sys/bus/cpu/devices", "/sys/bus/node/devices", "/sys/kernel/mm",
                "/sys/fs/cgroup", "/dev/urandom", "/dev/random")
"""Where TensorFlow looks for the machine's processors and memory; /proc/self is the child's own (a process it
starts sees none of /proc)."""
WRITE_FILES = ("/dev/null", "/dev/zero", "/dev/full")


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def python_folders(kit_root: str, private: list[str]) -> list[str]:
    """The interpreter's folders and the package folders on sys.path, less any that holds (or is) one of
    ``private`` (the user's home, the kit's folder, the working directory, the submission's folder): a folder
    of packages is read, a folder of people's files is not."""
    candidates = [sys.prefix, sys.base_prefix, sys.exec_prefix, getattr(sys, "base_exec_prefix", sys.prefix),
                  os.path.dirname(os.path.realpath(sys.executable)), os.path.dirname(os.__file__),
                  *(entry for entry in sys.path if entry)]
    found = []
    for entry in candidates:
        entry = os.path.realpath(os.path.abspath(entry))
        if entry == os.sep or not os.path.exists(entry):
            continue
        if any(_inside(place, entry) for place in private if place):
            continue  # it holds (or is) a private place: never the whole of it
        found.append(entry)
    for package in ("grader", "kitcore"):  # the grader's own code, imported before and, for a few names, after
        folder = os.path.join(kit_root, package)
        if os.path.isdir(folder):
            found.append(folder)
    return list(dict.fromkeys(found))


_NEIGHBOURS: dict[str, set[str]] = {}
_NEIGHBOURS_LOCK = threading.Lock()


def _agent_files(folder: str) -> set[str]:
    """The .py and .ipynb files of ``folder`` that define an Agent (read once per folder and grader process)."""
    with _NEIGHBOURS_LOCK:
        if folder in _NEIGHBOURS:
            return _NEIGHBOURS[folder]
    found = set()
    try:
        entries = sorted(os.listdir(folder))
    except OSError:
        entries = []
    for name in entries:
        if name.endswith((".py", ".ipynb")):
            try:
                with open(os.path.join(folder, name), "rb") as handle:
                    if b"class Agent" in handle.read(2_000_000):
                        found.add(name)
            except OSError:
                continue
    with _NEIGHBOURS_LOCK:
        _NEIGHBOURS[folder] = found
    return found


def folder_is_its_own(path: str) -> bool:
    """Whether the submission's folder is its own: no other .py or .ipynb beside it defines an Agent (in a batch
    folder of files, or the kit's folder with the solution, the others do). Then the child may read the folder
    (its helpers); else only its file."""
    folder, name = os.path.split(os.path.abspath(path))
    return not (_agent_files(folder) - {name})


def read_rules(plan: dict) -> list[tuple[str, int]]:
    """(path, rights) of everything the child may reach, from the plan the parent made."""
    rules = [(path, READ) for path in (*plan["python"], *SYSTEM_READ, *ETC_READ, *RUNTIME_READ)]
    rules += [(path, READ) for path in plan["submission"]]
    rules += [(path, FS_READ_FILE | FS_WRITE_FILE | FS_TRUNCATE | FS_IOCTL_DEV) for path in WRITE_FILES]
    rules += [(plan["workdir"], (1 << 16) - 1 & ~(FS_MAKE_CHAR | FS_MAKE_BLOCK))]
    return rules


# -- what this machine allows -----------------------------------------------------


class Features(dict):
    """What the kernel allows here: landlock (its ABI), seccomp, namespaces (how: "root", "user" or None)."""


_PROBED: dict[str, Features] = {}
_PROBING = threading.Lock()


def probe(how: str) -> Features:
    """What a child can use here, tried once per grader process in a forked copy that does what a child does.

    ``how``: how the child makes its namespaces ("root": root makes them before it becomes the child's user
    id; "user": through a user namespace).
    """
    with _PROBING:
        if how in _PROBED:
            return _PROBED[how]
        features = Features(landlock=0, seccomp=False, namespaces=None, platform=sys.platform)
        if sys.platform.startswith("linux"):
            try:
                features.update(_probe_linux(how))
            except Exception:  # noqa: BLE001 - a probe that fails means: not available
                pass
        _PROBED[how] = features
        return features


def _probe_linux(how: str) -> dict:
    abi = landlock_abi()
    seccomp = seccomp_filter_available()
    found = {"landlock": abi, "seccomp": seccomp}
    read, write = os.pipe()
    helper = os.fork()
    if helper == 0:  # only system calls, then _exit: safe in a forked copy of a threaded process
        code = 0
        try:
            try:
                enter_namespaces(how)
                code |= 1
            except OSError:
                pass
            try:
                no_new_privileges()
                if abi:
                    restrict_landlock(abi, [("/", READ)])
                    code |= 2
                if seccomp:
                    deny_calls()
                    code |= 4
            except OSError:
                pass
            os.write(write, bytes([code]))
        finally:
            os._exit(0)
    os.close(write)
    try:
        answer = os.read(read, 1)
    finally:
        os.close(read)
        os.waitpid(helper, 0)
    code = answer[0] if answer else 0
    found["namespaces"] = how if code & 1 else None
    if not code & 2:
        found["landlock"] = 0
    if not code & 4:
        found["seccomp"] = False
    return found


# -- what is and is not contained ---------------------------------------------------


def parts(features: Features, own_uid: bool, active: bool = True, root_id: bool = False,
          pids_cgroup: bool = False) -> dict[str, str | None]:
    """Each part of the containment and what ensures it here, or None where nothing does.

    ``own_uid``: the child runs as a user id of its own (the grader runs as root). ``root_id``: it runs as root's
    user id (the grader is root and Python is in a private folder), whose processes RLIMIT_NPROC never limits;
    ``pids_cgroup``: a pids cgroup limits them instead (it holds only with Landlock: a child with root's user id
    and no Landlock could write itself out of it).
    """
    if not active:
        uid = "its own user id" if own_uid else None
        return {"files": None, "network": None, "grader": None, "lifetime": uid and "its user id's processes killed",
                "processes": None, "limits": None}
    abi = features.get("landlock", 0)
    namespaces = bool(features.get("namespaces"))
    network = [name for name, present in (("no sockets", features.get("seccomp")),
                                          ("a network namespace", namespaces)) if present]
    # Signals and ptrace need a barrier (a PID namespace hides the grader's number, Landlock 6 scopes signals,
    # another user id is another user); the grader's command line in /proc needs Landlock.
    signals = [name for name, present in (("a PID namespace", namespaces), (f"Landlock ABI {abi}", abi >= 6),
                                          ("its own user id", own_uid)) if present]
    grader = ", ".join(signals) + (f", Landlock ABI {abi} for /proc" if abi < 6 else "") if signals and abi else None
    lifetime = [name for name, present in (("a PID namespace", namespaces),
                                           ("its user id's processes killed", own_uid)) if present]
    return {"files": f"Landlock ABI {abi}" if abi else None, "network": ", ".join(network) or None,
            "grader": grader, "lifetime": ", ".join(lifetime) or None,
            "processes": (f"a pids cgroup, at most {PROCESS_LIMIT}" if pids_cgroup and abi else None) if root_id
            else f"at most {PROCESS_LIMIT}", "limits": "open files, file size"}


PART_NAMES = {
    "files": "your files",
    "network": "the network",
    "grader": "the grader's process",
    "lifetime": "processes outliving the grade",
    "processes": "the number of processes",
    "limits": "limits",
}
"""What each part keeps from the submission's code."""


def summary(features: Features, own_uid: bool, chosen: str, root_id: bool = False, pids_cgroup: bool = False) -> dict:
    """The containment of this grader process's children: the report's header line and the JSON's entry."""
    linux = sys.platform.startswith("linux")
    found = parts(features, own_uid, chosen != "off" and linux, root_id, pids_cgroup)
    contained = [name for name, how in found.items() if how]
    missing = [name for name, how in found.items() if not how]
    described = "; ".join(f"{PART_NAMES[name]}: {found[name]}" for name in contained)
    if chosen == "off":
        line = ("Containment: off (--containment off): the submission's code runs with your rights"
                + (", as a user id of its own" if own_uid else "") + ".")
    elif not linux:
        line = (f"Containment: none on {platform.system() or sys.platform}: the submission's code can read and write "
                "your files and use the network; only its time and memory are limited.")
    elif not missing:
        line = f"Containment: on ({described})."
    else:
        line = (f"Containment: partial: NOT contained: {', '.join(PART_NAMES[name] for name in missing)}"
                + (f"; contained: {described}" if described else "") + ".")
    return {"mode": chosen, "summary": line, "contained": {name: found[name] for name in contained},
            "not_contained": missing, "landlock_abi": features.get("landlock", 0),
            "namespaces": bool(features.get("namespaces")), "seccomp": bool(features.get("seccomp")),
            "own_user_id": own_uid, "pids_cgroup": bool(pids_cgroup and root_id)}


# -- the child's side ------------------------------------------------------------------


def set_dumpable(value: bool) -> None:
    """The grader's own process: non-dumpable, so that its /proc entries and memory are root's alone."""
    if sys.platform.startswith("linux"):
        try:
            _libc().prctl(PR_SET_DUMPABLE, 1 if value else 0, 0, 0, 0)
        except (OSError, AttributeError):
            pass


def before_user(plan: dict | None) -> dict:
    """In the child, first thing, while it is root (when the grader is): the namespaces root creates itself."""
    applied: dict = {"failed": []}
    if plan and plan.get("pids_cgroup"):  # first: everything it starts from now on is counted
        try:
            join_pids_cgroup(plan["pids_cgroup"])
            applied["pids_cgroup"] = True
        except OSError as error:
            applied["failed"].append(f"pids cgroup: {error}")
    if plan and plan.get("namespaces") == "root":
        try:
            enter_namespaces("root")
            applied["namespaces"] = True
        except OSError as error:
            applied["failed"].append(f"namespaces: {error}")
    return applied


def after_user(plan: dict | None, applied: dict) -> None:
    """In the child, once it is its final user id: the user namespace (an ordinary user), the reaper."""
    if not plan:
        return
    if plan.get("namespaces") == "user":
        count = threads()
        if count > 1:
            applied["failed"].append(f"namespaces: the process has {count} threads")
        else:
            try:
                enter_namespaces("user")
                applied["namespaces"] = True
            except OSError as error:
                applied["failed"].append(f"namespaces: {error}")
    if applied.get("namespaces"):
        applied.update(split_into_namespace())


def confine(plan: dict | None, applied: dict) -> dict:
    """In the child, after TensorFlow is imported and before the submission is: limits, capabilities, Landlock,
    seccomp. Returns what was applied, and what failed, for the grader."""
    if not plan:
        return applied
    try:
        processes = PROCESS_LIMIT
        if not applied.get("namespaces") and plan.get("shared_uid"):
            processes += tasks_of(os.getuid())  # counted for the whole user id outside a user namespace
        set_limits(processes)
        applied["limits"] = True
    except (OSError, ValueError) as error:
        applied["failed"].append(f"limits: {error}")
    try:
        no_new_privileges()
    except OSError as error:
        applied["failed"].append(f"no_new_privs: {error}")
    if plan.get("drop_capabilities"):
        try:
            drop_capabilities()
        except OSError as error:
            applied["failed"].append(f"capabilities: {error}")
    abi = plan.get("landlock", 0)
    if abi:
        count = threads()
        if count > 1:
            applied["threads"] = count
        try:
            restrict_landlock(abi, read_rules(plan))
            applied["landlock"] = abi
        except OSError as error:
            applied["failed"].append(f"landlock: {error}")
    if plan.get("seccomp"):
        try:
            deny_calls()
            applied["seccomp"] = True
        except OSError as error:
            applied["failed"].append(f"seccomp: {error}")
    return applied
