"""Namespaces (``unshare``): a network namespace of its own (no interface but a loopback that is down), an IPC
namespace (System V shared memory, message queues and semaphores, and POSIX message queues, private to the child
and gone with it: nothing one grade leaves there reaches a later one) and a PID
namespace for everything the child starts, whose first process (a small reaper forked here) takes every orphan
in; when the child ends, the reaper dies with it and the kernel kills every process left in the namespace, one
that left the session with ``setsid()`` and a double fork included. An ordinary user gets them through an
unprivileged user namespace (its own user id mapped to itself, no capability outside); root creates them
directly, before it becomes the child's user id.
"""

from __future__ import annotations

import ctypes
import os

from grader.sandbox.containment._linux import _check, _libc, _write

PR_SET_PDEATHSIG = 1
CLONE_NEWNS, CLONE_NEWUSER, CLONE_NEWPID, CLONE_NEWNET = 0x00020000, 0x10000000, 0x20000000, 0x40000000
CLONE_NEWIPC = 0x08000000


def unshare(flags: int) -> None:
    _check(_libc().unshare(ctypes.c_int(flags)), "unshare")


def enter_namespaces(how: str, ipc: bool = True) -> None:
    """A network namespace, an IPC namespace (``ipc``) and a PID namespace for the processes started from now on.

    ``how``: "root" (the grader runs as root: created directly, before the
    child becomes its user id) or "user" (through a user namespace that maps
    the process's user and group ids to themselves, so ``getuid()`` is
    unchanged and nothing outside is within its capabilities).
    """
    flags = CLONE_NEWNET | CLONE_NEWPID | (CLONE_NEWIPC if ipc else 0)
    if how == "root":
        unshare(flags)
        return
    uid, gid = os.geteuid(), os.getegid()
    unshare(CLONE_NEWUSER | flags)
    _write("/proc/self/uid_map", f"{uid} {uid} 1\n")
    _write("/proc/self/setgroups", "deny\n")
    _write("/proc/self/gid_map", f"{gid} {gid} 1\n")


def _quiet(keep: int) -> None:
    """fds 0-2 on /dev/null, every other one closed but ``keep``."""
    null = os.open(os.devnull, os.O_RDWR)
    for descriptor in (0, 1, 2):
        os.dup2(null, descriptor)
    for descriptor in range(3, 4096):
        if descriptor != keep:
            try:
                os.close(descriptor)
            except OSError:
                pass


def split_into_namespace() -> dict:
    """After ``enter_namespaces``: the process the grader started (the shim) forks the PID namespace's first
    process (the reaper), which forks the worker; only the worker returns from here.

    A process whose PID namespace for children is not its own cannot start
    threads, so the work is done by the worker, inside. The reaper takes in
    every orphan; when the worker ends, it tells the shim how and exits, and
    the kernel kills every process left in the namespace (one that left the
    session with ``setsid()`` and a double fork included). The shim, outside,
    ends as the worker did (the grader reads its exit code), and its death
    (killed by the grader) takes the reaper with it, and so everything inside.
    Returns the worker's and the reaper's process ids as the grader sees them.
    """
    status_read, status_write = os.pipe()
    reaper = os.fork()
    if reaper == 0:
        try:
            _libc().prctl(PR_SET_PDEATHSIG, 9, 0, 0, 0)
            os.close(status_read)
            worker = os.fork()
            if worker == 0:
                os.close(status_write)
                me = int(os.readlink("/proc/self"))  # /proc is the grader's: its numbers are the grader's
                with open("/proc/self/status", encoding="ascii") as handle:
                    parent = next(int(line.split()[1]) for line in handle if line.startswith("PPid:"))
                return {"pid": me, "reaper": parent}
            _reap(worker, status_write)
        except BaseException:  # noqa: BLE001 - never back into the caller's code from the reaper
            os._exit(70)
    os.close(status_write)
    _shim(reaper, status_read)
    raise AssertionError("unreachable")


def _reap(worker: int, status_write: int) -> None:
    """The reaper (PID 1 of the namespace): reap every process that ends; when the worker does, say how, exit."""
    _quiet(status_write)
    import time

    while True:
        try:
            pid, status = os.waitpid(-1, 0)
        except ChildProcessError:
            time.sleep(0.2)
            continue
        except BaseException:  # noqa: BLE001
            continue
        if pid == worker:
            os.write(status_write, str(status).encode())
            os._exit(0)


def _shim(reaper: int, status_read: int) -> None:
    """The process the grader started: wait for the reaper's word on the worker, then end the same way."""
    import signal

    try:
        _quiet(status_read)
        chunks = []
        while True:
            try:
                chunk = os.read(status_read, 64)
            except InterruptedError:
                continue
            if not chunk:
                break
            chunks.append(chunk)
        try:
            _pid, reaper_status = os.waitpid(reaper, 0)
        except ChildProcessError:
            reaper_status = 0
        text = b"".join(chunks).decode("ascii", "replace").strip()
        status = int(text) if text.isdigit() else reaper_status
        if os.WIFSIGNALED(status):
            number = os.WTERMSIG(status)
            signal.signal(number, signal.SIG_DFL)
            os.kill(os.getpid(), number)
        code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else 70
    except BaseException:  # noqa: BLE001
        code = 70
    os._exit(code)
