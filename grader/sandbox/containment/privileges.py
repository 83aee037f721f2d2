"""Privileges: no new privileges (``PR_SET_NO_NEW_PRIVS``, which Landlock and seccomp need), no capability left
where the child keeps root's user id, and the grader itself non-dumpable (``PR_SET_DUMPABLE`` 0: its
``/proc/<pid>/environ``, memory and ``ptrace`` are then root's alone even for a child of the same user id).
"""

from __future__ import annotations

import ctypes
import sys

from grader.sandbox.containment._linux import _check, _libc

PR_SET_DUMPABLE, PR_SET_NO_NEW_PRIVS = 4, 38


def no_new_privileges() -> None:
    _check(_libc().prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), "prctl(PR_SET_NO_NEW_PRIVS)")


def drop_capabilities() -> None:
    """No capability left (effective, permitted, inheritable): root's id stays, root's powers go."""

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32)]

    _check(_libc().capset(ctypes.byref(Header(0x20080522, 0)), (Data * 2)()), "capset")


def set_dumpable(value: bool) -> None:
    """The grader's own process: non-dumpable, so that its /proc entries and memory are root's alone."""
    if sys.platform.startswith("linux"):
        try:
            _libc().prctl(PR_SET_DUMPABLE, 1 if value else 0, 0, 0, 0)
        except (OSError, AttributeError):
            pass
