"""A pids cgroup: the process limit where the child keeps root's user id (the grader is root, its Python in a
private folder), which RLIMIT_NPROC never limits.

Each child gets a pids cgroup of its own (``PidsCgroup``: cgroup v1's pids controller, mounted on a private
folder where it is not mounted) that holds it to ``PROCESS_LIMIT``: the child joins it first thing, and the
grader kills what is left in it and removes it when the child ends.
"""

from __future__ import annotations

import ctypes
import errno
import os
import sys
import threading

from grader.sandbox.containment._linux import _inside, _libc, _write
from grader.sandbox.containment.limits import PROCESS_LIMIT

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
        for _attempt in range(1000):  # up to 10 s: 256 killed processes take a while to go on a loaded machine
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
