"""The unprivileged user a child runs as when the grader runs as root: an unused user id of its own, its home,
and the killing of every process of that id with the grade; and where that cannot be (Python unreadable)."""

from __future__ import annotations

import os
import shutil
import signal
import stat
import sys
import tempfile
import threading
import time

from grader.sandbox.processes import processes_of, uids_in_use

CHILD_UIDS = range(2_100_000_000, 2_100_010_000)
"""Where the grader runs as root, each child runs as a user id of these that no process uses: no account, no
files of its own but a fresh home, and every process of that id ends with the grade."""
_CHOOSING_UID = threading.Lock()
_UIDS_TAKEN: set[int] = set()
"""The user ids of the children alive now (batch mode runs several)."""


def runs_as_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


_WARNED: list[str] = []
WHOLE_WARNING = [True]
"""Whether the warning below is told whole (a TA's batch, -v) or in one short line (a student's report):
``tell_warnings_whole``."""


def tell_warnings_whole(whole: bool) -> None:
    """Tell root's warning whole (True) or in one short line (False, a student's report without -v)."""
    WHOLE_WARNING[0] = whole


def root_stays() -> bool:
    """True (and a warning, once, to the grader's stderr) when the children must run as root after all."""
    unreadable = can_drop_to_a_user()
    if unreadable is None:
        return False
    if not _WARNED:
        _WARNED.append(unreadable)
        if not WHOLE_WARNING[0]:
            print("grader: warning: running as root with a Python other users cannot read: the submission runs as "
                  "root's user id, without root's capabilities (-v says more).", file=sys.stderr, flush=True)
            return True
        print(f"grader: warning: running as root, and {unreadable} cannot be read by other users, so the "
              "submissions' code runs as root's user id too (in a user namespace, with none of root's "
              "capabilities, where the kernel allows it: see the containment line of the report); install Python "
              "where every user can read it (Gradescope's image does) for the grader to run it as an unprivileged "
              "user.", file=sys.stderr, flush=True)
    return True


class Unprivileged:
    """The user a child runs as when the grader runs as root: an unused user id, a home, a readable copy of the file.

    Student code then cannot write the grader's files or its results folder,
    nor read what only root may (a hosted grader's configuration, the
    grader's own /proc entries). ``end()`` kills every process of that user
    id, however it was started (a new session, a double fork), and removes
    the home.
    """

    def __init__(self, path: str):
        with _CHOOSING_UID:
            taken = uids_in_use() | _UIDS_TAKEN
            self.uid = next(uid for uid in CHILD_UIDS if uid not in taken)
            _UIDS_TAKEN.add(self.uid)
        self.home = tempfile.mkdtemp(prefix="grader-child-")
        os.chown(self.home, self.uid, self.uid)
        self.path = path
        if not readable_by_anyone(path):  # a file in a private folder (pytest's, a notebook's scratch folder)
            self.path = os.path.join(self.home, os.path.basename(path))
            shutil.copyfile(path, self.path)
            os.chmod(self.path, 0o644)

    def end(self) -> None:
        """Kill every process of the user id, however it was started, then remove its home."""
        for _attempt in range(5):
            if not processes_of(self.uid):
                break
            kill_every_process_of(self.uid)
            time.sleep(0.05)
        shutil.rmtree(self.home, ignore_errors=True)
        with _CHOOSING_UID:
            _UIDS_TAKEN.discard(self.uid)


def end_every_child() -> None:
    """Kill every process of every child's user that is still about (before a hosted grader writes results)."""
    with _CHOOSING_UID:
        taken = sorted(_UIDS_TAKEN)
    for uid in taken:
        kill_every_process_of(uid)


def kill_every_process_of(uid: int) -> None:
    """kill(-1, SIGKILL) as ``uid``: every process of that user id at once, new sessions and double forks included.

    A forked helper becomes that user and signals everything it may signal,
    which is exactly that user's processes (Linux spares the caller itself).
    """
    helper = os.fork()
    if helper == 0:  # only system calls here, then _exit: safe in a forked copy of a threaded process
        try:
            os.setgroups([])
            os.setgid(uid)
            os.setuid(uid)
            os.kill(-1, signal.SIGKILL)
        finally:
            os._exit(0)
    os.waitpid(helper, 0)


def can_drop_to_a_user() -> str | None:
    """Why a child cannot run as an unprivileged user here, or None: it must read Python and the kit's packages."""
    needed = [os.path.dirname(os.__file__), os.path.realpath(sys.executable),
              *(entry for entry in sys.path if entry and os.path.isdir(entry))]
    for path in needed:
        if not readable_by_anyone(path):
            return path
    return None


def readable_by_anyone(path: str) -> bool:
    """Whether a user with no rights of its own can read ``path``: o+r on it (and o+x on a folder), o+x on every
    folder above it."""
    path = os.path.abspath(path)
    mode = os.stat(path).st_mode
    if not mode & stat.S_IROTH or (stat.S_ISDIR(mode) and not mode & stat.S_IXOTH):
        return False
    folder = os.path.dirname(path)
    while True:
        if not os.stat(folder).st_mode & stat.S_IXOTH:
            return False
        parent = os.path.dirname(folder)
        if parent == folder:
            return True
        folder = parent
