"""Landlock (``landlock_create_ruleset``/``add_rule``/``restrict_self``): what the child may read and write, no TCP
bind or connect (ABI 4), no signal to and no abstract socket of a process outside (ABI 6), and, since ABI 1, no
``ptrace`` of a process outside.

It restricts the calling thread and those it starts later (ABI 7 has no way to restrict threads already
running), so it is applied after TensorFlow, Keras and gymnasium are imported, while the process still has one
thread (the parent sets ``OPENBLAS_NUM_THREADS=1`` for it, and the child checks). Landlock is called through
``ctypes``, in a few lines, with the structures and flags of the kernel's ``include/uapi/linux/landlock.h`` (the
syscall numbers 444-446 are those of every architecture's unified table). The ``landlock`` package of PyPI would
be one more dependency for every student's machine and CI, is a development release (1.0.0.dev5), and would
still leave seccomp, namespaces and limits to ``ctypes``; the calls themselves are three, with structures of two
or three 64-bit fields. What the rules allow is ``reading``'s.
"""

from __future__ import annotations

import ctypes
import os
import sys

from grader.sandbox.containment._linux import _MACHINE, _check, _libc

SYS_LANDLOCK = {"x86_64": (444, 445, 446), "aarch64": (444, 445, 446), "arm64": (444, 445, 446)}
LANDLOCK_CREATE_RULESET_VERSION = 1
LANDLOCK_RULE_PATH_BENEATH = 1
FS_EXECUTE, FS_WRITE_FILE, FS_READ_FILE, FS_READ_DIR = 1 << 0, 1 << 1, 1 << 2, 1 << 3
FS_REMOVE_DIR, FS_REMOVE_FILE, FS_MAKE_CHAR, FS_MAKE_DIR = 1 << 4, 1 << 5, 1 << 6, 1 << 7
FS_MAKE_REG, FS_MAKE_SOCK, FS_MAKE_FIFO, FS_MAKE_BLOCK, FS_MAKE_SYM = 1 << 8, 1 << 9, 1 << 10, 1 << 11, 1 << 12
FS_REFER, FS_TRUNCATE, FS_IOCTL_DEV = 1 << 13, 1 << 14, 1 << 15
NET_BIND_TCP, NET_CONNECT_TCP = 1 << 0, 1 << 1
SCOPE_ABSTRACT_UNIX_SOCKET, SCOPE_SIGNAL = 1 << 0, 1 << 1
FILE_RIGHTS = FS_EXECUTE | FS_WRITE_FILE | FS_READ_FILE | FS_TRUNCATE | FS_IOCTL_DEV
"""The rights that apply to a file (a rule on a file may hold only these)."""
READ = FS_EXECUTE | FS_READ_FILE | FS_READ_DIR


class _RulesetAttr(ctypes.Structure):
    _fields_ = [("handled_access_fs", ctypes.c_uint64), ("handled_access_net", ctypes.c_uint64),
                ("scoped", ctypes.c_uint64)]


class _PathBeneath(ctypes.Structure):
    _pack_ = 1  # __attribute__((packed)): 12 bytes
    _fields_ = [("allowed_access", ctypes.c_uint64), ("parent_fd", ctypes.c_int32)]


def landlock_abi() -> int:
    """The kernel's Landlock ABI version (0: none, or not on Linux x86_64/aarch64)."""
    if not sys.platform.startswith("linux") or _MACHINE not in SYS_LANDLOCK:
        return 0
    create = SYS_LANDLOCK[_MACHINE][0]
    version = _libc().syscall(create, None, ctypes.c_size_t(0), ctypes.c_uint32(LANDLOCK_CREATE_RULESET_VERSION))
    return max(0, int(version))


def handled_fs(abi: int) -> int:
    rights = (1 << 13) - 1  # ABI 1: EXECUTE .. MAKE_SYM
    if abi >= 2:
        rights |= FS_REFER
    if abi >= 3:
        rights |= FS_TRUNCATE
    if abi >= 5:
        rights |= FS_IOCTL_DEV
    return rights


def restrict_landlock(abi: int, rules: list[tuple[str, int]]) -> list[str]:
    """Allow only ``rules`` ((path, rights) pairs; missing paths are skipped) from now on, for this thread and
    every thread and process it starts; no TCP (ABI 4), no signal or abstract socket outside (ABI 6).

    Returns the paths skipped (absent). Needs no_new_privs, set before.
    """
    create, add, restrict = SYS_LANDLOCK[_MACHINE]
    libc = _libc()
    fs = handled_fs(abi)
    attribute = _RulesetAttr(fs, NET_BIND_TCP | NET_CONNECT_TCP if abi >= 4 else 0,
                             SCOPE_ABSTRACT_UNIX_SOCKET | SCOPE_SIGNAL if abi >= 6 else 0)
    size = 24 if abi >= 6 else 16 if abi >= 4 else 8
    ruleset = _check(libc.syscall(create, ctypes.byref(attribute), ctypes.c_size_t(size), ctypes.c_uint32(0)),
                     "landlock_create_ruleset")
    skipped = []
    try:
        for path, rights in rules:
            try:
                descriptor = os.open(path, os.O_PATH | os.O_CLOEXEC)
            except OSError:
                skipped.append(path)
                continue
            try:
                allowed = rights & fs
                if not os.path.isdir(f"/proc/self/fd/{descriptor}"):
                    allowed &= FILE_RIGHTS
                rule = _PathBeneath(allowed, descriptor)
                _check(libc.syscall(add, ctypes.c_int(ruleset), ctypes.c_int(LANDLOCK_RULE_PATH_BENEATH),
                                    ctypes.byref(rule), ctypes.c_uint32(0)), f"landlock_add_rule({path})")
            finally:
                os.close(descriptor)
        _check(libc.syscall(restrict, ctypes.c_int(ruleset), ctypes.c_uint32(0)), "landlock_restrict_self")
    finally:
        os.close(ruleset)
    return skipped
