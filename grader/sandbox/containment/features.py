"""What this machine allows (``probe``), and what the report says is and is not contained (``summary``).

Everything is probed first (``probe()``, once per grader process: a forked process tries exactly what a child
will do) and falls back: where a feature is missing (an old kernel, a container without user namespaces,
macOS, Windows), grading carries on without it, and the report's header says what is and is not contained
(``summary``).
"""

from __future__ import annotations

import os
import platform
import sys
import threading

from grader.sandbox.containment.landlock import READ, landlock_abi, restrict_landlock
from grader.sandbox.containment.limits import PROCESS_LIMIT
from grader.sandbox.containment.namespaces import enter_namespaces
from grader.sandbox.containment.privileges import no_new_privileges
from grader.sandbox.containment.seccomp import deny_calls, seccomp_filter_available


class Features(dict):
    """What the kernel allows here: landlock (its ABI), seccomp, namespaces (how: "root", "user" or None), ipc
    (whether an IPC namespace comes with them)."""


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
        features = Features(landlock=0, seccomp=False, namespaces=None, ipc=False, platform=sys.platform)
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
                code |= 1 | 8
            except OSError:
                try:  # a kernel (or a container's policy) without IPC namespaces: the others alone
                    enter_namespaces(how, ipc=False)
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
    found["ipc"] = bool(code & 8)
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
                "ipc": None, "processes": None, "limits": None}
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
            "ipc": "an IPC namespace" if namespaces and features.get("ipc") else None,
            "processes": (f"a pids cgroup, at most {PROCESS_LIMIT}" if pids_cgroup and abi else None) if root_id
            else f"at most {PROCESS_LIMIT}", "limits": "open files, file size"}


PART_NAMES = {
    "files": "your files",
    "network": "the network",
    "grader": "the grader's process",
    "lifetime": "processes outliving the grade",
    "ipc": "shared memory between grades",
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
    if chosen == "off":
        short = "Containment: off (--containment off)."
    elif not linux:
        short = f"Containment: none on {platform.system() or sys.platform} (only time and memory are limited)."
    else:
        short = ("Containment: on" if not missing else
                 f"Containment: partial: NOT contained: {', '.join(PART_NAMES[name] for name in missing)}") + \
            " (-v says what is contained and how)."
    return {"mode": chosen, "summary": line, "short": short, "contained": {name: found[name] for name in contained},
            "not_contained": missing, "landlock_abi": features.get("landlock", 0),
            "namespaces": bool(features.get("namespaces")), "seccomp": bool(features.get("seccomp")),
            "own_user_id": own_uid, "pids_cgroup": bool(pids_cgroup and root_id)}
