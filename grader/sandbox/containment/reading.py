"""What the child may read and write (the Landlock rules): the interpreter's folders and packages, the system's
libraries, the grader's own package and the submission's file (or its folder, where no other submission sits
beside it), a few files of ``/etc``, ``/proc/self`` and ``/sys/devices/system/cpu``; writes only its own fresh
working folder and ``/dev/null`` (and ``/dev/zero``, ``/dev/full``).
"""

from __future__ import annotations

import os
import sys
import threading

from grader.sandbox.containment._linux import _inside
from grader.sandbox.containment.landlock import (FS_IOCTL_DEV, FS_MAKE_BLOCK, FS_MAKE_CHAR, FS_READ_FILE,
                                                 FS_TRUNCATE, FS_WRITE_FILE, READ)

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
