"""What the child may read and write (the Landlock rules): the interpreter's folders and packages, the system's
libraries, the grader's own package and the submission (its folder, where nothing else in it is a submission;
else its file and the helpers beside it that it imports), a few files of ``/etc``, ``/proc/self`` and
``/sys/devices/system/cpu``; writes only its own fresh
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
_MOST_READ = 2_000_000
"""Bytes of a file read to tell whether it defines an Agent, or to find its imports."""
_MOST_FILES = 2_000
"""Files a package folder beside a submission may hold for the grader to look through it (more: not its own)."""


def _defines_an_agent(path: str) -> bool:
    try:
        with open(path, "rb") as handle:
            return b"class Agent" in handle.read(_MOST_READ)
    except OSError:
        return False


def _agent_files(folder: str) -> set[str]:
    """The .py and .ipynb files of ``folder`` that define an Agent, and ``name/`` for each sub-folder one of whose
    files does (another student's folder, as the grader sees it). Read once per folder and grader process."""
    with _NEIGHBOURS_LOCK:
        if folder in _NEIGHBOURS:
            return _NEIGHBOURS[folder]
    found = set()
    try:
        entries = sorted(os.listdir(folder))
    except OSError:
        entries = []
    for name in entries:
        path = os.path.join(folder, name)
        if name.endswith((".py", ".ipynb")) and os.path.isfile(path):
            if _defines_an_agent(path):
                found.add(name)
        elif not name.startswith((".", "__")) and os.path.isdir(path) and not _a_helper_package(path):
            found.add(name + "/")
    with _NEIGHBOURS_LOCK:
        _NEIGHBOURS[folder] = found
    return found


def _a_helper_package(folder: str) -> bool:
    """Whether ``folder`` can only be a helper of the submission beside it: none of its files defines an Agent (a
    few thousand files at most). A package with an ``__init__.py`` or a namespace package without one alike: a
    student's ``envs/cartpole.py`` imported as ``from envs.cartpole import ...`` is theirs to read."""
    seen = 0
    for below, folders, files in os.walk(folder):
        folders[:] = [name for name in folders if not name.startswith(".")]
        for name in files:
            seen += 1
            if seen > _MOST_FILES:
                return False
            if name.endswith((".py", ".ipynb")) and _defines_an_agent(os.path.join(below, name)):
                return False
    return True


def folder_is_its_own(path: str) -> bool:
    """Whether the submission's folder is its own (a student's folder): nothing else in it is a submission, that
    is no other .py or .ipynb beside it defines an Agent (as in a class's folder of files, or the kit's folder
    with the solution) and no sub-folder holds code that is not a helper package (another student's folder).
    Then the child may read the folder; else only its file and the helpers it imports (``imported_helpers``)."""
    folder, name = os.path.split(os.path.abspath(path))
    return not (_agent_files(folder) - {name})


def _sources(path: str) -> list[str]:
    """The code of a .py file, or of each code cell of a notebook (its magics and shell lines left out)."""
    try:
        with open(path, "rb") as handle:
            text = handle.read(_MOST_READ).decode("utf-8", "replace")
    except OSError:
        return []
    if not path.endswith(".ipynb"):
        return [text]
    import json

    try:
        cells = json.loads(text).get("cells", [])
        sources = ["".join(cell.get("source", [])) if isinstance(cell.get("source"), list) else
                   str(cell.get("source", "")) for cell in cells if cell.get("cell_type") == "code"]
    except (ValueError, AttributeError, TypeError):
        return []
    return ["\n".join(line for line in source.splitlines() if not line.lstrip().startswith(("%", "!")))
            for source in sources]


def imported_names(path: str) -> set[str]:
    """The top-level names of the modules the file imports, wherever it imports them (``import a.b``, ``from a
    import b``: "a"; ``importlib.import_module("a")``, ``__import__("a")`` with a literal name), read with ``ast``
    (nothing of it runs); an empty set for a file that does not parse."""
    import ast

    names: set[str] = set()
    for source in _sources(path):
        try:
            tree = ast.parse(source)
        except (SyntaxError, ValueError):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
            elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
                  and isinstance(node.args[0].value, str)
                  and getattr(node.func, "attr", getattr(node.func, "id", "")) in ("import_module", "__import__")):
                names.add(node.args[0].value.split(".")[0])
    return names


def imported_helpers(path: str) -> list[str]:
    """The .py files beside ``path`` that it imports, and those they import, beside it too: never one that defines
    an Agent (another student's file), never a folder."""
    folder = os.path.dirname(os.path.abspath(path))
    found: list[str] = []
    pending = [os.path.abspath(path)]
    while pending:
        for name in sorted(imported_names(pending.pop())):
            helper = os.path.join(folder, name + ".py")
            if helper in found or helper == os.path.abspath(path) or not os.path.isfile(helper):
                continue
            if _defines_an_agent(helper):
                continue
            found.append(helper)
            pending.append(helper)
    return found


def readable_submission(path: str) -> list[str]:
    """What of the submission the child may read: its folder where the folder is its own (``folder_is_its_own``),
    else the file and the helpers beside it that it imports (``imported_helpers``)."""
    if folder_is_its_own(path):
        return [os.path.dirname(os.path.abspath(path))]
    return [os.path.abspath(path), *imported_helpers(path)]


def read_rules(plan: dict) -> list[tuple[str, int]]:
    """(path, rights) of everything the child may reach, from the plan the parent made."""
    rules = [(path, READ) for path in (*plan["python"], *SYSTEM_READ, *ETC_READ, *RUNTIME_READ)]
    rules += [(path, READ) for path in plan["submission"]]
    rules += [(path, FS_READ_FILE | FS_WRITE_FILE | FS_TRUNCATE | FS_IOCTL_DEV) for path in WRITE_FILES]
    rules += [(plan["workdir"], (1 << 16) - 1 & ~(FS_MAKE_CHAR | FS_MAKE_BLOCK))]
    return rules
