"""Linux's C library, called through ``ctypes``, and the few helpers every mechanism of the containment shares.

``_libc`` loads the C library once (errno kept, ``syscall`` returning a long), ``_check`` turns a negative result
into an OSError with the kernel's errno, ``_write`` writes a short text to a file of /proc or /sys, and
``_inside`` tells whether a path is a folder or beneath it.
"""

from __future__ import annotations

import ctypes
import os
import platform

_MACHINE = platform.machine().lower()
_LIBC = None


def _libc():
    global _LIBC
    if _LIBC is None:
        _LIBC = ctypes.CDLL(None, use_errno=True)
        _LIBC.syscall.restype = ctypes.c_long
    return _LIBC


def _check(result: int, what: str) -> int:
    if result < 0:
        number = ctypes.get_errno()
        raise OSError(number, f"{what}: {os.strerror(number)}")
    return result


def _write(path: str, text: str) -> None:
    descriptor = os.open(path, os.O_WRONLY)
    try:
        os.write(descriptor, text.encode())
    finally:
        os.close(descriptor)


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)
