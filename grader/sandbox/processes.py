"""Processes as Linux's /proc tells them, cheaply: every process's user id, a process's resident memory, its
parent, whether it has ended (the child's memory limit, its user's processes, its PID namespace's reaper)."""

from __future__ import annotations

import os


def memory_limit() -> int:
    """Resident bytes a submission's process may use (TensorFlow alone takes about 0.5 GB).

    4 GB, or GRADER_MEMORY_LIMIT_MB; enforced where the OS tells a process's
    memory cheaply (Linux's /proc), not elsewhere.
    """
    return int(os.environ.get("GRADER_MEMORY_LIMIT_MB", "4096")) * 1024 * 1024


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


def resident_bytes(pid: int) -> int | None:
    """The process's resident memory, where the OS tells it cheaply (Linux); None elsewhere."""
    try:
        with open(f"/proc/{pid}/statm", encoding="ascii") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def is_pid(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def parent_of(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as handle:
            return next(int(line.split()[1]) for line in handle if line.startswith("PPid:"))
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def process_gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as handle:
            return handle.read().rsplit(")", 1)[-1].split()[0] in ("Z", "X")
    except (OSError, IndexError):
        return True
