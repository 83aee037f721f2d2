"""Containing a submission's process on Linux: what it may read, write, reach and start, and how long it may outlive.

It imports nothing of the grader but its own modules, one per mechanism; this one combines them in the child.
"""

from __future__ import annotations

import os
import sys

from grader.sandbox.containment import (_linux, features, landlock, limits, namespaces, pids, privileges, reading,
                                        seccomp)
from grader.sandbox.containment.features import Features, parts, probe, summary
from grader.sandbox.containment.landlock import (FS_MAKE_REG, FS_WRITE_FILE, READ, landlock_abi,
                                                 restrict_landlock)
from grader.sandbox.containment.limits import (DISK_LIMIT, FILES_LIMIT, PROCESS_LIMIT, set_limits, tasks_of,
                                               threads)
from grader.sandbox.containment.namespaces import enter_namespaces, split_into_namespace
from grader.sandbox.containment.pids import PidsCgroup, join_pids_cgroup, pids_mounts, pids_parent, release_pids_mount
from grader.sandbox.containment.privileges import drop_capabilities, no_new_privileges, set_dumpable
from grader.sandbox.containment.reading import (folder_is_its_own, imported_helpers, python_folders, read_rules,
                                                readable_submission)
from grader.sandbox.containment.seccomp import deny_calls, seccomp_filter_available

__all__ = [
    "MODES", "MODE_VARIABLE", "set_mode", "mode", "before_user", "after_user", "confine", "MODULES",
    "FS_MAKE_REG", "FS_WRITE_FILE", "READ", "landlock_abi", "restrict_landlock",
    "DISK_LIMIT", "FILES_LIMIT", "PROCESS_LIMIT", "set_limits", "tasks_of", "threads",
    "enter_namespaces", "split_into_namespace",
    "PidsCgroup", "join_pids_cgroup", "pids_mounts", "pids_parent", "release_pids_mount",
    "drop_capabilities", "no_new_privileges", "set_dumpable",
    "Features", "parts", "probe", "summary",
    "folder_is_its_own", "imported_helpers", "python_folders", "read_rules", "readable_submission",
    "deny_calls", "seccomp_filter_available",
]
"""What callers use, re-exported from the module of each mechanism. A patch holds where the name is looked up:
here for what callers and this module call, in its own module for what that module calls."""

MODULES = (_linux, limits, landlock, seccomp, privileges, namespaces, pids, reading, features, sys.modules[__name__])
"""The package's modules, each after those it imports, and the package last: the order in which a process handed
their sources runs them (grader.sandbox.rebuild_process, through grader.sandbox.network.SERVER_MODULES)."""

# ``--containment required`` refuses to grade where a part is not contained; ``--containment off`` (or
# ``GRADER_CONTAINMENT=off``) turns all of this off, for debugging the grader itself.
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


# -- the child's side ------------------------------------------------------------------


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
            enter_namespaces("root", bool(plan.get("ipc")))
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
                enter_namespaces("user", bool(plan.get("ipc")))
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
