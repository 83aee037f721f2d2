"""seccomp: a filter on every thread of the child by which ``socket()`` fails for every family (no TCP, UDP, DNS, or
connection to a Unix socket on disk such as a session's D-Bus or ssh-agent, which Landlock ABI 7 does not
cover), and so do ``io_uring_setup``, ``ptrace``, ``process_vm_readv``/``writev``, System V shared memory
(``shmget``, ``shmat``: a segment outlives every process that attached it, so its memory would count against no
process's limit), and every system call of another architecture.
"""

from __future__ import annotations

import ctypes
import errno
import sys

from grader.sandbox.containment._linux import _MACHINE, _check, _libc

PR_GET_SECCOMP = 21
SECCOMP_SET_MODE_FILTER, SECCOMP_FILTER_FLAG_TSYNC = 1, 1
AUDIT_ARCH = {"x86_64": 0xC000003E, "aarch64": 0xC00000B7, "arm64": 0xC00000B7}
SYS_SECCOMP = {"x86_64": 317, "aarch64": 277, "arm64": 277}
DENIED_CALLS = {
    # name: (x86_64, aarch64, errno)
    "socket": (41, 198, errno.EACCES),
    "io_uring_setup": (425, 425, errno.ENOSYS),
    "ptrace": (101, 117, errno.EPERM),
    "process_vm_readv": (310, 270, errno.EPERM),
    "process_vm_writev": (311, 271, errno.EPERM),
    "shmget": (29, 194, errno.ENOSYS),
    "shmat": (30, 196, errno.ENOSYS),
}


def seccomp_filter_available() -> bool:
    return (sys.platform.startswith("linux") and _MACHINE in AUDIT_ARCH
            and _libc().prctl(PR_GET_SECCOMP, 0, 0, 0, 0) >= 0)


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_uint16), ("jt", ctypes.c_uint8), ("jf", ctypes.c_uint8), ("k", ctypes.c_uint32)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(_SockFilter))]


def deny_calls() -> None:
    """A seccomp filter, on every thread of the process: DENIED_CALLS fail with their errno, as do system calls
    of another architecture (x86's 32-bit and x32 calls from a 64-bit process)."""
    load, jump_equal, jump_above_or_equal, give = 0x20, 0x15, 0x35, 0x06
    allow, fail = 0x7FFF0000, 0x00050000
    arm = _MACHINE != "x86_64"
    program = [(load, 0, 0, 4), (jump_equal, 1, 0, AUDIT_ARCH[_MACHINE]), (give, 0, 0, fail | errno.ENOSYS),
               (load, 0, 0, 0)]
    if not arm:
        program += [(jump_above_or_equal, 0, 1, 0x40000000), (give, 0, 0, fail | errno.ENOSYS)]
    for numbers in DENIED_CALLS.values():
        program += [(jump_equal, 0, 1, numbers[1 if arm else 0]), (give, 0, 0, fail | numbers[2])]
    program.append((give, 0, 0, allow))
    filters = (_SockFilter * len(program))(*[_SockFilter(*instruction) for instruction in program])
    prog = _SockFprog(len(program), filters)
    _check(_libc().syscall(SYS_SECCOMP[_MACHINE], ctypes.c_uint(SECCOMP_SET_MODE_FILTER),
                           ctypes.c_uint(SECCOMP_FILTER_FLAG_TSYNC), ctypes.byref(prog)), "seccomp")
