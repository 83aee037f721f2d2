"""Limits (``setrlimit``): processes (per user id, counted in its own user namespace), open files, the size of one
file, no core files; and the numbers the grader itself watches (the working folder's bytes and files).

The grader also stops a child whose working folder grows past ``DISK_LIMIT``. Where the child keeps root's user
id, which RLIMIT_NPROC never limits, a pids cgroup holds it to ``PROCESS_LIMIT`` instead (``pids``). ``threads``
counts this process's threads (Landlock and a user namespace need it to have one).
"""

from __future__ import annotations

import os

try:
    import resource
except ImportError:  # Windows: no limits of this kind, and nothing here is called there
    resource = None

PROCESS_LIMIT = 256
"""Processes and threads of the child's user id (in its own user namespace): TensorFlow takes about 10."""
OPEN_FILES_LIMIT = 1024
FILE_SIZE_LIMIT = 64 * 1024 * 1024
"""Bytes of one file the child writes (a saved model of the exercise is under 1 MB)."""
DISK_LIMIT = 512 * 1024 * 1024
"""Bytes the child's working folder may hold before the grader stops it."""
FILES_LIMIT = 200_000
"""Files (inodes) the child may make before the grader stops it."""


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
