"""Processes as Linux's /proc tells them, cheaply: every process's user id, a process's resident memory, its
parent, whether it has ended (the child's memory limit, its user's processes, its PID namespace's reaper), and the
shared memory it holds outside its resident pages (memfds: ``memory_bytes``)."""

from __future__ import annotations

import os


def memory_limit() -> int:
    """Bytes a submission's process may use (``memory_bytes``: TensorFlow alone takes about 0.5 GB).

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


SHARED_FILES = ("/memfd:", "/SYSV", "/dev/shm/")
"""Where a process's memory can live outside its resident pages: a memfd, a System V segment, a file of /dev/shm
(pages of the kernel's shared memory, which a process holds by a descriptor or a mapping without touching them)."""


def memory_bytes(pid: int) -> int | None:
    """What the process's memory costs the machine: its resident memory, and the pages of the shared-memory files
    it holds (``SHARED_FILES``, by a descriptor or a mapping) that are not already among its resident pages. None
    where the OS does not tell (not Linux)."""
    resident = resident_bytes(pid)
    if resident is None:
        return None
    return resident + held_outside(pid)


def held_outside(pid: int) -> int:
    """Bytes of the shared-memory files ``pid`` holds beyond what of them it has resident: each file counted once,
    at its size (a descriptor's ``st_blocks``; a file it only maps, at the length of its mappings), less the
    resident pages of its mappings (``/proc/PID/smaps``, read only where there is such a mapping)."""
    sizes: dict[int, int] = {}
    try:
        descriptors = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        descriptors = []
    for descriptor in descriptors:
        try:
            if os.readlink(f"/proc/{pid}/fd/{descriptor}").startswith(SHARED_FILES):
                status = os.stat(f"/proc/{pid}/fd/{descriptor}")
                sizes[status.st_ino] = status.st_blocks * 512
        except OSError:
            continue  # closed while being read
    mapped = _maps_now_and_then(pid)
    for inode, (length, _resident) in mapped.items():
        sizes.setdefault(inode, length)
    resident = {inode: found for inode, (_length, found) in _shared_mappings(pid, "smaps").items()} if mapped else {}
    return sum(max(0, size - resident.get(inode, 0)) for inode, size in sizes.items())


MAPS_EVERY = 1.0
"""Seconds between two readings of a process's ``maps`` (2-25 ms for TensorFlow's thousand mappings, where its
descriptors and ``statm`` take a tenth of a millisecond): a file it only maps is found within this time."""
_MAPS: dict[int, tuple[float, dict]] = {}


def _maps_now_and_then(pid: int) -> dict[int, tuple[int, int]]:
    """``_shared_mappings(pid, "maps")``, read again once MAPS_EVERY has passed since the last time."""
    import time

    now = time.monotonic()
    last = _MAPS.get(pid)
    if last is not None and now - last[0] < MAPS_EVERY:
        return last[1]
    for old in [key for key, (when, _found) in list(_MAPS.items()) if now - when > 60]:
        _MAPS.pop(old, None)
    found = _shared_mappings(pid, "maps")
    _MAPS[pid] = (now, found)
    return found


def _shared_mappings(pid: int, table: str) -> dict[int, tuple[int, int]]:
    """{inode: (bytes mapped, bytes resident)} of the process's mappings of shared-memory files, from its ``maps``
    (resident: 0) or its ``smaps`` (each mapping's Rss)."""
    found: dict[int, list[int]] = {}
    current = None
    try:
        with open(f"/proc/{pid}/{table}", "rb") as handle:
            data = handle.read()
        if not any(name.encode() in data for name in SHARED_FILES):  # an honest child's: read once, not parsed
            return {}
        for line in data.decode("utf-8", "replace").splitlines():
            fields = line.split(None, 5)
            if len(fields) >= 5 and "-" in fields[0] and not fields[0].endswith(":"):
                current = None
                if len(fields) == 6 and fields[5].startswith(SHARED_FILES) and fields[4].isdigit():
                    start, _dash, end = fields[0].partition("-")
                    current = found.setdefault(int(fields[4]), [0, 0])
                    current[0] += int(end, 16) - int(start, 16)
            elif current is not None and line.startswith("Rss:"):
                current[1] += int(line.split()[1]) * 1024
    except (OSError, ValueError):
        return {}
    return {inode: (length, resident) for inode, (length, resident) in found.items()}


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
