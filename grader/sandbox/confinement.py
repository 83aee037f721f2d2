"""The parent's side of containing a child (grader.sandbox.containment is the child's): what this grader's
children are contained by (the report's header), the plan a child confines itself by, what it said it applied,
the limits the parent watches (the disk it fills, the forks its pids cgroup refused), and the end of it all."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import tempfile
import time

from grader.sandbox import containment
from grader.sandbox.outcome import PROTOCOL, Outcome, as_number, as_text
from grader.sandbox.processes import is_pid, parent_of, process_gone
from grader.sandbox.users import Unprivileged, can_drop_to_a_user, root_stays, runs_as_root

KIT_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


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


def free_bytes(folder: str) -> tuple[int, int] | None:
    """(bytes, files) that can still be made on ``folder``'s filesystem."""
    try:
        stats = os.statvfs(folder)
        return stats.f_bavail * stats.f_frsize, stats.f_favail
    except (OSError, AttributeError):
        return None


class Confinement:
    """What contains one sandbox's child, seen from the parent: its user, its folder, its pids cgroup, and what it
    said it applied. Made once per sandbox; ``end()`` after each child."""

    def __init__(self, path: str):
        self.path = path
        """The submission, as the grader names it (the child's user may read a copy)."""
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

    def become_user(self) -> dict | None:
        """The unprivileged user the next child becomes, for its main ({"uid", "home", "path"}), or None: where
        the grader runs as root on Linux and Python is readable by every user."""
        if runs_as_root() and sys.platform.startswith("linux") and not root_stays():
            self.user = Unprivileged(self.path)
            return {"uid": self.user.uid, "home": self.user.home, "path": self.user.path}
        return None

    def plan(self) -> dict | None:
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
        submission = containment.readable_submission(path)
        private = [os.path.expanduser("~"), KIT_ROOT, os.getcwd(), os.path.dirname(self.path)]
        if runs_as_root() and self.user is None:  # root's user id stays: a pids cgroup limits its processes
            self.cgroup = containment.PidsCgroup.create(containment.PROCESS_LIMIT)
            self.refused_at_limit = 0
        if not _DUMPABLE_OFF:  # the grader's /proc entries and memory: root's alone, even for its own user id
            containment.set_dumpable(False)
            _DUMPABLE_OFF.append(True)
        return {"mode": chosen, "namespaces": features.get("namespaces"), "ipc": bool(features.get("ipc")),
                "landlock": features.get("landlock", 0),
                "seccomp": features.get("seccomp", False), "workdir": workdir, "submission": submission,
                "python": _python_folders(private), "shared_uid": not own_uid,
                "drop_capabilities": runs_as_root() and self.user is None,
                "pids_cgroup": self.cgroup.path if self.cgroup is not None else None,
                "pids_cgroup_missing": (runs_as_root() and self.user is None and self.cgroup is None
                                        and containment.pids_parent() is not None)}

    def check(self, message: tuple, plan: dict, process_pid: int) -> Outcome | None:
        """The child's first message: what it applied of its containment (sent before any student code ran).
        None when it is as planned, or an Outcome that ends the start."""
        if message[0] != "contained":
            return Outcome(error={**PROTOCOL, "message": "its process did not say how it is contained"})
        applied = message[1]
        failed = [as_text(item, 300) for item in applied.get("failed", [])] if isinstance(
            applied.get("failed", []), list) else ["?"]
        self.contained = {"failed": failed, "landlock": applied.get("landlock", 0),
                          "namespaces": bool(applied.get("namespaces")), "seccomp": bool(applied.get("seccomp")),
                          "seconds": as_number(applied.get("seconds"))}
        worker, reaper = applied.get("pid"), applied.get("reaper")
        if applied.get("namespaces") and not (is_pid(worker) and is_pid(reaper) and parent_of(worker) == reaper
                                              and parent_of(reaper) == process_pid):
            failed.append("its process inside the namespaces could not be found")
            worker = reaper = None
        self.contained["pid"], self.contained["reaper"] = (worker, reaper) if is_pid(worker) else (None, None)
        if plan.get("pids_cgroup_missing"):  # the header says a pids cgroup limits it: say it was not made
            failed.append("its pids cgroup could not be made")
        if plan.get("pids_cgroup"):
            if not applied.get("pids_cgroup"):
                failed.append("its pids cgroup was not joined")
            elif process_pid not in self.cgroup.members():
                failed.append("its process is not in its pids cgroup")
        if isinstance(applied.get("threads"), int) and applied["threads"] > 1:
            failed.append(f"Landlock: {applied['threads']} threads were running, only one is confined")
        return self._as_planned(failed, plan)

    @staticmethod
    def _as_planned(failed: list[str], plan: dict) -> Outcome | None:
        """None when nothing failed or ``--containment auto`` grades on (with a warning, once); else the Outcome
        that ends the start."""
        if not failed:
            return None
        if plan["mode"] == "required":
            return Outcome(error={"kind": "containment", "type": "ContainmentFailed", "traceback": "",
                                  "message": "the grader could not contain the submission's process as "
                                             "--containment required demands (" + "; ".join(failed) + ")"})
        _warn_once("the submission's process could not be contained as planned: " + "; ".join(failed))
        return None

    def watched_pid(self) -> int | None:
        """The child's process inside its namespaces, whose memory counts, when it has one."""
        return (self.contained or {}).get("pid")

    def say_the_limit(self, error: dict | None) -> None:
        """An error the child met after its pids cgroup refused a fork or a thread: its message says so (the
        student's own error, BlockingIOError, would not say why)."""
        if not isinstance(error, dict) or self.cgroup is None:
            return
        refused = self.cgroup.refused()
        if refused > self.refused_at_limit:
            self.refused_at_limit = refused
            error["message"] = (f"{error.get('message', '')} (its processes and threads reached the grader's limit "
                                f"of {containment.PROCESS_LIMIT}: the kernel refused {refused:,} more)")

    def filled_disk(self) -> str | None:
        """Why the child must stop for what it wrote into its working folder, or None."""
        folder = self.user.home if self.user is not None else self.workdir
        if folder is None or self.free_at_start is None:
            return None
        free = free_bytes(folder)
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

    def end(self) -> None:
        """After the child's process ended: what is left of it killed (its PID namespace, its pids cgroup, its
        user's processes), and its cgroup, home and working folder removed."""
        reaper = (self.contained or {}).get("reaper")
        if reaper:  # its death kills every process left in the child's PID namespace
            for _attempt in range(100):
                if process_gone(reaper):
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
