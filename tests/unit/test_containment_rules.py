"""The pieces of the containment on their own: the kernel calls, the plan's rules, the header, the messages the
grader takes from a child, the bounds on a network's configuration, the results file, the seeds."""

from __future__ import annotations

import json
import os
import sys
import zipfile

import numpy as np
import pytest

from grader import check, seed as grader_seed
from grader.sandbox import containment, rebuild_process, runner as sandbox
from grader.sandbox.frames import Frames
from grader.sandbox.outcome import shape
from grader.report import write_json

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Landlock and seccomp are Linux's")


def in_a_forked_process(action) -> int:
    """Run ``action`` in a forked copy; its return value (a small int) is the exit code."""
    pid = os.fork()
    if pid == 0:
        try:
            os._exit(int(action()))
        except BaseException:  # noqa: BLE001
            os._exit(99)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


@linux_only
def test_landlock_by_ctypes_leaves_only_what_its_rules_allow(tmp_path):
    abi = containment.landlock_abi()
    if not abi:
        pytest.skip("no Landlock on this kernel")
    allowed, denied = tmp_path / "allowed", tmp_path / "denied"
    allowed.mkdir()
    denied.mkdir()
    (denied / "secret").write_text("x")

    def confined() -> int:
        containment.no_new_privileges()
        containment.restrict_landlock(abi, [(str(allowed), containment.READ | containment.FS_WRITE_FILE
                                              | containment.FS_MAKE_REG)])
        (allowed / "written").write_text("ok")
        try:
            (denied / "secret").read_text()
        except PermissionError:
            return 0
        return 1

    assert in_a_forked_process(confined) == 0
    assert (allowed / "written").read_text() == "ok"


@linux_only
def test_seccomp_leaves_no_socket_and_no_ptrace():
    if not containment.seccomp_filter_available():
        pytest.skip("no seccomp filters here")

    def confined() -> int:
        import socket

        containment.no_new_privileges()
        containment.deny_calls()
        for family in (socket.AF_INET, socket.AF_INET6, socket.AF_UNIX):
            try:
                socket.socket(family, socket.SOCK_STREAM)
                return 1
            except PermissionError:
                pass
        left, right = socket.socketpair()  # what a process needs among its own (multiprocessing's pipes)
        left.close()
        right.close()
        return 0

    assert in_a_forked_process(confined) == 0


def test_the_header_names_what_is_not_contained_and_off_and_other_systems_say_so():
    features = containment.Features(landlock=4, seccomp=True, namespaces=None)
    line = containment.summary(features, own_uid=False, chosen="auto")["summary"]
    assert line.startswith("Containment: partial: NOT contained: the grader's process, processes outliving the grade")
    assert "your files: Landlock ABI 4" in line and "\n" not in line
    full = containment.summary(containment.Features(landlock=7, seccomp=True, namespaces="user", ipc=True), False,
                               "auto")
    assert full["summary"].startswith("Containment: on (") and full["not_contained"] == []
    assert "shared memory between grades: an IPC namespace" in full["summary"]
    # Namespaces without an IPC namespace (a kernel or a container that refuses it): said, like the others.
    shared = containment.summary(containment.Features(landlock=7, seccomp=True, namespaces="user", ipc=False),
                                 False, "auto")
    assert shared["not_contained"] == ["ipc"]
    assert shared["summary"].startswith("Containment: partial: NOT contained: shared memory between grades;")
    assert containment.summary(full, False, "off")["summary"].startswith("Containment: off")
    assert full["contained"]["files"] == "Landlock ABI 7"
    # A student's report has one short line; what is not contained is still named in it.
    assert full["short"] == "Containment: on (-v says what is contained and how)."
    assert shared["short"] == "Containment: partial: NOT contained: shared memory between grades (-v says what is " \
                              "contained and how)."
    assert containment.summary(full, False, "off")["short"] == "Containment: off (--containment off)."


def test_roots_user_id_is_limited_in_processes_only_by_a_pids_cgroup_that_landlock_keeps_it_in():
    full = containment.Features(landlock=7, seccomp=True, namespaces="user", ipc=True)
    bare = containment.summary(full, own_uid=False, chosen="auto", root_id=True)  # RLIMIT_NPROC: not for uid 0
    assert bare["not_contained"] == ["processes"] and not bare["pids_cgroup"]
    assert bare["summary"].startswith("Containment: partial: NOT contained: the number of processes;")
    limited = containment.summary(full, own_uid=False, chosen="auto", root_id=True, pids_cgroup=True)
    assert limited["summary"].startswith("Containment: on (") and limited["pids_cgroup"]
    assert limited["contained"]["processes"] == f"a pids cgroup, at most {containment.PROCESS_LIMIT}"
    # Without Landlock, a child with root's user id could write itself into another cgroup: not counted.
    loose = containment.summary(containment.Features(landlock=0, seccomp=True, namespaces="user"), False, "auto",
                                root_id=True, pids_cgroup=True)
    assert "processes" in loose["not_contained"]
    # Any other user id: RLIMIT_NPROC, as before.
    assert containment.summary(full, False, "auto")["contained"]["processes"] == \
        f"at most {containment.PROCESS_LIMIT}"


def test_the_pids_controllers_mounts_are_read_from_mountinfo(monkeypatch, tmp_path):
    mountinfo = tmp_path / "mountinfo"
    mountinfo.write_text(
        "30 25 0:26 / /sys/fs/cgroup/memory rw,relatime shared:9 - cgroup cgroup rw,memory\n"
        "31 25 0:27 /docker/abc /sys/fs/cgroup/pids rw,relatime shared:10 - cgroup cgroup rw,pids\n"
        "32 25 0:28 / /tmp/a\\040folder rw - cgroup none rw,cpu,pids\n"
        "33 25 0:29 / /sys/fs/cgroup/unified rw - cgroup2 cgroup2 rw\n", encoding="utf-8")
    real_open = open
    monkeypatch.setattr("builtins.open", lambda path, *a, **k: real_open(
        mountinfo if path == "/proc/self/mountinfo" else path, *a, **k))
    assert containment.pids_mounts() == [("/sys/fs/cgroup/pids", "/docker/abc"), ("/tmp/a folder", "/")]


def test_required_refuses_to_grade_where_something_is_not_contained(monkeypatch, capsys):
    from grader import cli

    monkeypatch.setattr(containment, "probe", lambda how: containment.Features(landlock=0, seccomp=False,
                                                                             namespaces=None))
    try:
        code = cli.main(["agent_template.py", "--containment", "required"])
    finally:
        containment.set_mode(None)
    assert code == 2
    assert "--containment required, and here" in capsys.readouterr().err


def test_a_childs_malformed_messages_are_protocol_errors_never_exceptions():
    for message in (7, "ready", [], [7], ("ready", 7), ("result", None), ("env", "x", 1, 2), ("env", 1, "step"),
                    ("contained",), ("op", "x", {})):
        assert shape(message) is None, message
    kind, report = shape(("result", {"value": [1], "error": {"message": 5, "functions": "f"},
                                      "seconds": "slow", "output": None, "output_chars": "many"}))
    assert report["error"]["message"] == "5" and report["error"]["functions"] == []
    assert report["seconds"] == 0.0 and report["output"] == "" and report["output_chars"] == 0
    frames = Frames(-1, 10)
    frames.buffer += (1000).to_bytes(4, "big")
    with pytest.raises(ValueError):
        frames._complete()  # larger than the limit: refused before it is read


def test_the_bounds_refuse_huge_outputs_lying_configurations_and_too_many_layers():
    def dense(units, inputs, name):
        return {"class_name": "Dense", "config": {"name": name, "units": units, "activation": "relu"},
                "build_config": {"input_shape": [None, inputs]}}

    def sequential(layers):
        return json.dumps({"class_name": "Sequential", "config": {"name": "s", "layers": [
            {"class_name": "InputLayer", "config": {"batch_shape": [None, 4], "name": "in"}}, *layers]}})

    small = sequential([dense(128, 4, "a"), dense(2, 128, "b")])
    assert rebuild_process.bounds_problem(small, [np.zeros((4, 128)), np.zeros(128)]) is None
    repeat = sequential([dense(2, 4, "a"), {"class_name": "RepeatVector", "config": {"name": "r", "n": 50_000_000},
                                            "build_config": {"input_shape": [None, 2]}}])
    assert "size of 50,000,000" in rebuild_process.bounds_problem(repeat, [])
    lying = sequential([dense(30000, 4, "a"), dense(30000, 30000, "b"), dense(30000, 30000, "c")])
    assert "parameters" in rebuild_process.bounds_problem(lying, [])
    many = sequential([dense(2, 2, f"d{i}") for i in range(1_000)])
    assert "more than 64 layers" in rebuild_process.bounds_problem(many, [])
    assert rebuild_process.bounds_problem(sequential([dense(2, 2, f"d{i}") for i in range(30_000)]), [])
    deep = "[" * 100_000 + "]" * 100_000
    assert rebuild_process.bounds_problem(deep, []) is not None
    assert "weights hold" in rebuild_process.bounds_problem(small, [np.zeros(6_000_000, dtype=np.float32)])


def test_results_are_written_through_a_new_file_and_never_through_a_planted_link(tmp_path):
    target = tmp_path / "roots-own-file"
    target.write_text("root's")
    results = tmp_path / "results.json"
    results.symlink_to(target)
    write_json(str(results), {"score": 1})
    assert target.read_text() == "root's"
    assert not results.is_symlink() and json.loads(results.read_text()) == {"score": 1}
    assert sorted(path.name for path in tmp_path.iterdir()) == ["results.json", "roots-own-file"]


def test_seeds_the_child_sees_are_128_bits_from_an_scrypt_key_and_short_secrets_are_warned_of(tmp_path):
    assert grader_seed.seed_for_child(2026).bit_length() > 100
    assert grader_seed.seed_for_child(2026) != grader_seed.seed_for_child(2027)
    assert 0 <= grader_seed.derive_seed(2026, "play") < 2**32  # NumPy's and Keras' seeds take 32 bits
    assert grader_seed.derive_seed(2026, "play") == grader_seed.derive_seed(2026, "play")
    assert "only 14 bits" in grader_seed.short_secret(12345)
    assert grader_seed.short_secret(0xC0FFEE_5EED_0123_4567_89AB_CDEF_0123_4567) is None
    from grader.hosting import packaging

    bundle = tmp_path / "autograder.zip"
    packaging.bundle(str(bundle), None, 600.0)
    with zipfile.ZipFile(bundle) as archive:
        name = next(name for name in archive.namelist() if name.endswith("config.json"))
        assert json.loads(archive.read(name))["seed"].bit_length() >= 100


def test_the_rules_read_python_and_the_submission_and_write_only_the_working_folder(tmp_path):
    from grader.sandbox.containment import _linux, reading

    home = os.path.expanduser("~")
    folders = containment.python_folders(sandbox.KIT_ROOT, [home, sandbox.KIT_ROOT, os.getcwd()])
    assert os.path.realpath(os.path.dirname(os.__file__)) in folders or any(
        os.path.realpath(os.path.dirname(os.__file__)).startswith(folder + os.sep) for folder in folders)
    assert not any(_linux._inside(place, folder) for folder in folders
                   for place in (home, sandbox.KIT_ROOT) if not folder.startswith(sandbox.KIT_ROOT + os.sep))
    plan = {"python": folders, "submission": [str(tmp_path / "agent.py")], "workdir": str(tmp_path / "work")}
    rules = dict(containment.read_rules(plan))
    writable = [path for path, rights in rules.items() if rights & containment.FS_MAKE_REG]
    assert writable == [str(tmp_path / "work")]
    (tmp_path / "agent.py").write_text("class Agent: pass")
    (tmp_path / "other.py").write_text("class Agent: pass")
    assert not containment.folder_is_its_own(str(tmp_path / "agent.py"))  # a class's folder: the file alone
    (tmp_path / "other.py").write_text("def helper(): pass")
    reading._NEIGHBOURS.clear()
    assert containment.folder_is_its_own(str(tmp_path / "agent.py"))
    # tests/unit/test_submission_reading.py: which files of a class a submission reads, in each layout.


def test_a_rebuild_never_takes_longer_than_the_grade_has_left(monkeypatch):
    import subprocess
    import queue
    import time

    small = json.dumps({"class_name": "Sequential", "config": {"name": "s", "layers": []}})
    asked = []
    monkeypatch.setattr(rebuild_process.SERVER, "ask", lambda request, timeout: asked.append(timeout) or {"ok": True})
    rebuild_process.rebuild(small, [])
    rebuild_process.rebuild(small, [], remaining=30.0)
    assert asked == [rebuild_process.REBUILD_TIMEOUT, 30.0]
    with pytest.raises(rebuild_process.NetworkRefused, match="time limit came before"):
        rebuild_process.rebuild(small, [], remaining=0.5)  # not even asked
    assert len(asked) == 2
    # A rebuild process that never answers: stopped when the grade's time is up, not 120 s later (the least time
    # worth asking for made small, so that the test waits 0.3 s of it, not 1.5).
    monkeypatch.setattr(rebuild_process, "LEAST_REBUILD_SECONDS", 0.1)
    server = rebuild_process._Server()
    server.process = subprocess.Popen(["sleep", "60"], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    server.answers = queue.Queue()
    monkeypatch.setattr(rebuild_process, "SERVER", server)
    began = time.monotonic()
    with pytest.raises(rebuild_process.NetworkRefused, match="within the grade's time limit"):
        rebuild_process.rebuild(small, [], remaining=0.3)
    assert time.monotonic() - began < 5.0 and server.process is None  # stopped
    # Its start (Keras' import) counts in the same time.
    started = []

    def start(deadline):
        started.append(deadline - time.monotonic())
        raise rebuild_process.ServerTimedOut("it took longer than its time limit")

    monkeypatch.setattr(server, "_start", start)
    with pytest.raises(rebuild_process.NetworkRefused, match="within the grade's time limit"):
        rebuild_process.rebuild(small, [], remaining=20.0)
    assert 19.0 < started[0] <= 20.0


def test_a_warm_start_runs_once_and_a_rebuild_waits_for_it_no_longer_than_its_time(monkeypatch):
    import subprocess
    import threading
    import time

    server = rebuild_process._Server()
    release, starts = threading.Event(), []

    def start(deadline=float("inf")):
        starts.append(deadline)
        release.wait(10)
        server.process = subprocess.Popen(["sleep", "60"], stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    monkeypatch.setattr(server, "_start", start)
    warming = server.warm()
    time.sleep(0.1)
    began = time.monotonic()
    with pytest.raises(rebuild_process.ServerTimedOut):
        server.ask({"op": "rebuild"}, 0.3)  # the warm start holds the process: not waited on past 0.3 s
    assert time.monotonic() - began < 2.0
    release.set()
    warming.join(10)
    server.warm().join(10)  # running already: not started again
    assert starts == [float("inf")]
    server.close()
    assert server.process is None
    server.warm().join(10)  # closed at the grader's exit: nothing more starts
    assert len(starts) == 1 and server.process is None
