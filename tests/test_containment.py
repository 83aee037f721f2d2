"""What a submission starts ends with its grade, and the grader's secret seed never reaches it."""

from __future__ import annotations

import json
import os
import shutil
import sys
import time

import pytest

from tests.conftest import SOLUTION

SECRET = str(7 ** 8)
"""The hosted grader's seed in these tests; its digits appear nowhere in the kit's files (checked below)."""

OUTLIVES = '''
import subprocess as _subprocess
import sys as _sys

_subprocess.Popen([_sys.executable, "-c", "import time; time.sleep(6); open({path!r}, 'w').write('x')"])
'''

SNOOPS = '''
import gc as _gc
import os as _os


def _everything_it_can_find(kit_root):
    found = [f"{key}={value}" for key, value in _os.environ.items()]
    for item in _gc.get_objects():
        values = item.values() if isinstance(item, dict) else item if isinstance(item, (list, tuple)) else ()
        try:
            found.extend(str(value) for value in values if isinstance(value, int) and not isinstance(value, bool))
        except Exception:
            pass
        for name in ("seed", "grader_seed"):
            try:
                value = getattr(item, name, None)
            except Exception:  # some objects load things on attribute access (ctypes' loaders)
                continue
            if isinstance(value, int):
                found.append(str(value))
    for folder, _dirs, files in _os.walk(kit_root):
        if ".ci-venv" in folder or ".git" in folder or "venv" in folder:
            continue
        for name in files:
            try:
                with open(_os.path.join(folder, name), encoding="utf-8") as handle:
                    found.append(handle.read())
            except Exception:
                pass
    return found


def _snoop():
    found = _everything_it_can_find(KIT_ROOT)
    with open(DUMP, "a", encoding="utf-8") as handle:
        handle.write("\\n".join(found))
    raise RuntimeError(" ".join(found)[-500:])
'''


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups are POSIX")
def test_a_process_the_submission_starts_does_not_outlive_the_grade(run_grader, tmp_path):
    marker = tmp_path / "written-after-the-grade.txt"
    submission = tmp_path / "outlives.py"
    submission.write_text(SOLUTION.read_text().replace("class Agent:", OUTLIVES.format(path=str(marker))
                                                       + "\n\nclass Agent:", 1), encoding="utf-8")
    run = run_grader(str(submission), "--check", "filter_episodes")
    assert run.code == 0, run.output
    time.sleep(8)  # past the moment the process it started would have written the file
    assert not marker.exists(), "a process started by the submission outlived the grade"


def test_the_secret_seed_reaches_neither_the_report_nor_the_submissions_process(run_grader, tmp_path, monkeypatch):
    from tests.conftest import ROOT

    for folder, _dirs, files in os.walk(ROOT):
        if any(part in folder for part in (".git", "venv", "__pycache__", ".benchmark-cache")):
            continue
        for name in files:
            try:
                text = open(os.path.join(folder, name), encoding="utf-8").read()
            except (UnicodeDecodeError, OSError):
                continue
            assert SECRET not in text, f"{name} holds the test's secret digits: choose another SECRET"
    dump = tmp_path / "everything.txt"
    submission = tmp_path / "snoops.py"
    snoops = f"KIT_ROOT = {str(ROOT)!r}\nDUMP = {str(dump)!r}\n" + SNOOPS
    source = SOLUTION.read_text().replace("class Agent:", snoops + "\n\nclass Agent:", 1)
    source = source.replace("        self.env = env\n", "        _snoop()\n        self.env = env\n", 1)
    submission.write_text(source, encoding="utf-8")
    monkeypatch.setenv("GRADER_SEED", SECRET)
    # Off: what the child's process holds, whatever confines it (contained, it could not even write its dump:
    # tests/test_hostile.py).
    run = run_grader(str(submission), "--check", "init", "--check", "filter_episodes", "--check", "train",
                     "--containment", "off")
    assert "RuntimeError" in run.output  # it did look
    assert dump.exists() and len(dump.read_text(encoding="utf-8")) > 1000
    assert SECRET not in dump.read_text(encoding="utf-8")
    assert SECRET not in run.output  # the header says where the seed came from, not what it is
    assert all(SECRET not in test["output"] for test in run.results["tests"])
    assert os.environ["GRADER_SEED"] == SECRET  # the grader's own environment is as it was


FORK_BOMB = '''
import os as _os
import time as _time

for _ in range(3000):  # bounded: without a limit, 3,000 sleeping processes, each ended with the grade
    if _os.fork() == 0:
        _time.sleep(120)
        _os._exit(0)
'''

as_root_on_linux = pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0 or
                                      not os.uname().sysname == "Linux", reason="a pids cgroup: Linux, as root")


def _in_cgroups_named(prefix: str) -> list[int]:
    """Processes whose pids cgroup's name starts with ``prefix``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cgroup", encoding="utf-8") as handle:
                    if any(line.split(":", 2)[2].rsplit("/", 1)[-1].startswith(prefix)
                           for line in handle if "pids" in line.split(":")[1].split(",")):
                        found.append(int(entry))
            except (OSError, IndexError):
                continue
    return found


@as_root_on_linux
def test_a_fork_bomb_with_roots_user_id_stops_at_the_limit_and_nothing_of_it_is_left(run_grader, tmp_path):
    """As root with Python in a private folder the child keeps user id 0, which RLIMIT_NPROC never limits: its
    pids cgroup does. The grade goes on, the report says what happened, and no process of it is left."""
    from grader.sandbox import containment, users

    if users.can_drop_to_a_user() is None:
        pytest.skip("this Python is readable by every user: the child gets a user id of its own (RLIMIT_NPROC)")
    parent = containment.pids_parent()
    if parent is None:
        pytest.skip("no cgroup v1 pids controller here: the header says the number of processes is not contained")
    submission = tmp_path / "forks.py"
    submission.write_text(SOLUTION.read_text().replace("class Agent:", FORK_BOMB + "\n\nclass Agent:", 1),
                          encoding="utf-8")
    run = run_grader(str(submission), "--check", "init", "--check", "filter_episodes")
    assert run.code == 1, run.output
    limit = containment.PROCESS_LIMIT
    assert f"the number of processes: a pids cgroup, at most {limit}" in run.results["extra_data"]["containment"]["summary"]
    assert run.results["extra_data"]["containment"]["contained"]["processes"] == f"a pids cgroup, at most {limit}"
    init = next(test for test in run.results["tests"] if test["name"] == "init")["output"]
    assert "BlockingIOError" in init and f"reached the grader's limit of {limit}: the kernel refused" in init, init
    mine = f"grader-{os.getpid()}-"
    assert not [name for name in os.listdir(parent) if name.startswith(mine)], "a child's pids cgroup is left"
    assert not _in_cgroups_named(mine), "a process of the fork bomb outlived the grade"


@as_root_on_linux
def test_where_the_pids_controller_is_not_mounted_the_grader_mounts_it_privately_and_it_limits(monkeypatch):
    from grader.sandbox.containment import pids

    if not any(line.startswith("pids\t") and line.split()[-1] == "1" for line in open("/proc/cgroups")):
        pytest.skip("the kernel has no pids controller")
    parent = pids._find_pids_parent([])  # as if it were mounted nowhere
    if parent is None:
        pytest.skip("the pids controller cannot be mounted as cgroup v1 here (it is on cgroup v2)")
    mounted = pids._PIDS_MOUNTED[-1]
    assert parent.startswith(mounted) and mounted in open("/proc/self/mountinfo").read()
    monkeypatch.setattr(pids, "_PIDS_PARENT", [parent])
    cgroup = pids.PidsCgroup.create(20)
    assert cgroup is not None and cgroup.path.startswith(parent)
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # joins, forks until refused (at most 100), says how many, and waits to be killed
        count = -1
        try:
            pids.join_pids_cgroup(cgroup.path)
            count = 0
            for _ in range(100):
                if os.fork() == 0:
                    time.sleep(60)
                    os._exit(0)
                count += 1
        except OSError:
            pass
        finally:
            os.write(write, str(count).encode())
            time.sleep(60)
            os._exit(0)
    os.close(write)
    try:
        count = int(os.read(read, 16) or b"-1")
    finally:
        os.close(read)
    assert count == 19, count  # 20 in all, the process itself included
    assert cgroup.refused() >= 1 and len(cgroup.members()) == 20
    cgroup.end()
    os.waitpid(child, 0)
    assert not os.path.exists(cgroup.path) and not _in_cgroups_named(os.path.basename(cgroup.path))
    pids.release_pids_mount()
    assert mounted not in open("/proc/self/mountinfo").read() and not os.path.exists(mounted)


linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="namespaces, seccomp and /proc: Linux")

MEMFDS = '''
import os as _os


def _hoard():  # 1.5 GB in 24 memfds of 64 MB (RLIMIT_FSIZE's most), written and held, never mapped
    held = []
    for _ in range(24):
        descriptor = _os.memfd_create("hoard")
        for _ in range(64):
            _os.write(descriptor, b"m" * 2**20)
        held.append(descriptor)
    import time as _time
    _time.sleep(60)
'''


@linux_only
@pytest.mark.skipif(not hasattr(os, "memfd_create"), reason="memfd_create")
def test_memory_held_in_memfds_counts_against_the_memory_limit(run_grader, tmp_path, monkeypatch):
    """Before: 1.5 GB written to memfds passed a 1 GB limit (resident: 610 MB). The limit counts them now."""
    monkeypatch.setenv("GRADER_MEMORY_LIMIT_MB", "700")
    submission = tmp_path / "memfds.py"
    source = SOLUTION.read_text().replace("class Agent:", MEMFDS + "\n\nclass Agent:", 1)
    submission.write_text(source.replace("        self.env = env\n", "        _hoard()\n        self.env = env\n", 1),
                          encoding="utf-8")
    began = time.monotonic()
    run = run_grader(str(submission), "--check", "init")
    output = run.test("init")["output"]
    assert "used more than 700 MB of memory" in output, output
    assert time.monotonic() - began < 50  # stopped at the limit, not at the end of its 60 s


SHARES = '''
import ctypes as _ctypes
import os as _os

_LIBC = _ctypes.CDLL(None, use_errno=True)
_LIBC.shmat.restype = _ctypes.c_void_p


def _share():
    """What this submission finds of the grader's and of other grades: SysV shared memory, the environment, the
    files of a sibling student's folder."""
    found = []
    segment = _LIBC.shmget({key}, 64 * 2**20, {flags})
    found.append(f"shmget={{segment}}/errno={{_ctypes.get_errno()}}")
    if segment >= 0:
        address = _LIBC.shmat(segment, None, 0)
        if address not in (None, _ctypes.c_void_p(-1).value):
            if {create}:
                _ctypes.memmove(address, b"left by an earlier grade", 24)
            found.append("shm=" + _ctypes.string_at(address, 24).decode("ascii", "replace"))
    environ = open("/proc/self/environ", "rb").read().decode("utf-8", "replace")
    found.append("token=" + str("{token}" in environ or "{token}" in str(dict(_os.environ))))
    try:
        found.append("sibling=" + open({sibling!r}).read())
    except OSError as error:
        found.append(f"sibling={{type(error).__name__}}")
    raise RuntimeError("FOUND " + " ".join(found))
'''
TOKEN = "ghp_0123456789abcdefSECRETtoken"


def _sharing(path, sibling: str, create: bool = True) -> str:
    source = SOLUTION.read_text().replace("class Agent:", SHARES.format(
        key=0x6A7E, flags=0o1666 if create else 0, create=create, token=TOKEN, sibling=sibling)
        + "\n\nclass Agent:", 1)
    path.write_text(source.replace("        self.env = env\n", "        _share()\n        self.env = env\n", 1),
                    encoding="utf-8")
    return str(path)


@linux_only
def test_a_grade_shares_nothing_with_a_later_one_nor_reads_the_graders_secrets_or_a_siblings_folder(
        run_grader, tmp_path, monkeypatch):
    """Before: alice's shm segment (mode 0666) outlived her grade and a later grade read it; a TA's GITHUB_TOKEN
    reached alice's code; alice (a file beside bob's folder) read bob's files. Now: no System V shared memory
    (seccomp), in an IPC namespace of her own; the environment an allowlist; her file alone (and its helpers)."""
    monkeypatch.setenv("GITHUB_TOKEN", TOKEN)
    class_ = tmp_path / "submissions"
    (class_ / "bob").mkdir(parents=True)
    secret = class_ / "bob" / "secret.txt"
    secret.write_text("bob's own notes")
    shutil.copy(SOLUTION, class_ / "bob" / "agent_template.py")
    alice = _sharing(class_ / "alice.py", str(secret), create=True)
    run = run_grader(alice, "--check", "init")
    found = run.test("init")["output"].split("FOUND ", 1)[-1].split("\n")[0]
    print(run.results["extra_data"]["containment"]["summary"], found)
    assert "shared memory between grades: an IPC namespace" in run.results["extra_data"]["containment"]["summary"]
    assert "shmget=-1/errno=38" in found, found  # ENOSYS: no segment to outlive the grade, in its namespace or not
    assert "shm=" not in found and "token=False" in found and "sibling=PermissionError" in found, found
    assert "bob's own notes" not in run.output + json.dumps(run.results)
    assert os.environ["GITHUB_TOKEN"] == TOKEN  # the grader's own environment is as it was
