"""Nothing shared between grades, on its own: the environment a child inherits, which files of a class a
submission may read, the memory it holds outside its resident pages, and the rebuild process's life cycle when it
is stopped while it starts (grader.sandbox.spawning, containment.reading, processes, rebuild_process)."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from grader.sandbox import processes, rebuild_process, spawning
from grader.sandbox.containment import reading

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux's")


def test_a_child_inherits_the_allowlist_and_never_a_secret():
    grader = {"PATH": "/usr/bin", "HOME": "/home/ta", "LANG": "C.UTF-8", "LC_ALL": "C.UTF-8", "TMPDIR": "/tmp",
              "PYTHONPATH": "/kit", "TF_CPP_MIN_LOG_LEVEL": "2", "OMP_NUM_THREADS": "2", "OPENBLAS_VERBOSE": "1",
              "CUDA_VISIBLE_DEVICES": "", "KERAS_BACKEND": "tensorflow",
              "GRADER_SEED": "123456789", "GITHUB_TOKEN": "ghp_secret", "AWS_SECRET_ACCESS_KEY": "aws-secret",
              "AWS_ACCESS_KEY_ID": "AKIA", "SSH_AUTH_SOCK": "/run/agent", "DISPLAY": ":0", "PYTHONSTARTUP": "/x.py",
              "GRADER_MEMORY_LIMIT_MB": "700", "OPENAI_API_KEY": "sk-secret", "LD_PRELOAD": "/evil.so"}
    child = spawning.child_environment(grader)
    assert set(child) == {"PATH", "HOME", "LANG", "LC_ALL", "TMPDIR", "PYTHONPATH", "TF_CPP_MIN_LOG_LEVEL",
                          "OMP_NUM_THREADS", "OPENBLAS_VERBOSE", "CUDA_VISIBLE_DEVICES", "KERAS_BACKEND"}
    assert "secret" not in repr(child) and "123456789" not in repr(child)
    assert "OPENBLAS_NUM_THREADS" not in child  # as the grader has it: not set
    assert spawning.child_environment(grader, {"plan": 1})["OPENBLAS_NUM_THREADS"] == "1"  # until it confines itself


@pytest.mark.skipif(not hasattr(os, "unsetenv"), reason="os.unsetenv")
def test_spawning_leaves_os_environ_as_it_was(monkeypatch):
    monkeypatch.setenv("GITHUB_TOKEN", "ghp_secret")
    monkeypatch.setenv("GRADER_SEED", "42")
    before = dict(os.environ)
    seen = []

    class Started:
        def start(self):
            seen.append(dict(os.environ))  # what a thread of the grader reads meanwhile: all of it

    spawning.spawn(Started(), {"plan": 1})
    assert seen == [before] and dict(os.environ) == before


def _write(path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return str(path)


AGENT = "class Agent:\n    pass\n"


def test_a_single_file_reads_itself_and_the_helpers_it_imports_never_a_siblings_folder_or_file(tmp_path):
    reading._NEIGHBOURS.clear()
    class_ = tmp_path / "submissions"
    alice = _write(class_ / "alice.py", "import os\nimport alice_utils\nfrom bob import Agent as _A\n"
                                       "import carol, numpy\ntry:\n    from helpers.deep import x\nexcept Exception:\n"
                                       "    pass\n" + AGENT)
    utils = _write(class_ / "alice_utils.py", "import alice_maths\n")
    maths = _write(class_ / "alice_maths.py", "X = 1\n")
    _write(class_ / "not_imported.py", "X = 2\n")
    _write(class_ / "carol.py", AGENT)  # another student's file, even when imported
    _write(class_ / "bob" / "agent_template.py", AGENT)  # another student's folder
    _write(class_ / "bob" / "secret.txt", "bob's own notes")
    _write(class_ / "helpers" / "deep.py", "x = 1\n")  # a folder: never read whole for a single file
    assert reading.readable_submission(alice) == [alice, utils, maths]
    # A class of files without any folder beside them: the same, the folder is never read.
    reading._NEIGHBOURS.clear()
    lone = _write(tmp_path / "files" / "alice.py", "import helper\n" + AGENT)
    helper = _write(tmp_path / "files" / "helper.py", "Y = 1\n")
    _write(tmp_path / "files" / "dave.py", AGENT)
    assert reading.readable_submission(lone) == [lone, helper]


def test_a_student_folder_reads_that_folder_and_a_folder_with_another_students_does_not(tmp_path):
    reading._NEIGHBOURS.clear()
    bob = tmp_path / "class" / "bob"
    agent = _write(bob / "agent_template.py", "import helper\n" + AGENT)
    _write(bob / "helper.py", "Z = 1\n")
    _write(bob / "data" / "weights.txt", "1 2 3")
    _write(bob / "tools" / "__init__.py", "")  # a helper package of his own
    _write(bob / "tools" / "more.py", "W = 1\n")
    assert reading.readable_submission(agent) == [str(bob)]
    # His folder holding another student's (a folder of code that is not a helper package): his files only.
    reading._NEIGHBOURS.clear()
    _write(bob / "eve" / "agent_template.py", AGENT)
    assert reading.readable_submission(agent) == [agent, str(bob / "helper.py")]
    # A notebook's imports are read from its code cells.
    reading._NEIGHBOURS.clear()
    notebook = _write(tmp_path / "nb" / "agent.ipynb", '{"cells": [{"cell_type": "code", "source": ["%pip x\\n", '
                                                       '"import nb_helper\\n"]}, {"cell_type": "code", "source": '
                                                       '"class Agent: pass"}]}')
    nb_helper = _write(tmp_path / "nb" / "nb_helper.py", "")
    _write(tmp_path / "nb" / "other.ipynb", '{"cells": [{"cell_type": "code", "source": "class Agent: pass"}]}')
    assert reading.readable_submission(notebook) == [notebook, nb_helper]


@linux_only
@pytest.mark.skipif(not hasattr(os, "memfd_create"), reason="memfd_create")
def test_memory_in_memfds_counts_once_whether_held_or_mapped(monkeypatch):
    import mmap

    monkeypatch.setattr(processes, "MAPS_EVERY", 0.0)  # its maps read at each call
    me = os.getpid()
    before = processes.held_outside(me)
    size = 4 * 2**20
    descriptor = os.memfd_create("grader-test")
    try:
        os.write(descriptor, b"x" * size)
        assert processes.held_outside(me) - before == size  # held by a descriptor, never touched
        mapping = mmap.mmap(descriptor, size)
        mapping[: size // 2] = b"y" * (size // 2)  # half of it now among the resident pages: not counted twice
        assert processes.held_outside(me) - before == size // 2
        os.close(descriptor)
        descriptor = None
        assert processes.held_outside(me) - before == size // 2  # mapped only: the rest still counts
        mapping.close()
    finally:
        if descriptor is not None:
            os.close(descriptor)
    assert processes.held_outside(me) == before


class _FakeProcess:
    """A rebuild process that a stop kills at once (a moment's wait widens the old race's window)."""

    class _Stream:
        def close(self):
            pass

    def __init__(self):
        self.stdin, self.stdout = self._Stream(), self._Stream()

    def kill(self):
        threading.Event().wait(0.0005)

    def wait(self, timeout=None):
        return 0

    def poll(self):
        return None


def test_closing_the_rebuild_process_while_it_starts_never_raises(monkeypatch):
    """close() (the grader's exit) while warm()'s thread starts the rebuild process and its start fails (its
    own stop): before, one stop read self.process after the other had cleared it (AttributeError: 'NoneType'
    object has no attribute 'stdin', printed after the report)."""
    raised = []
    monkeypatch.setattr(threading, "excepthook", lambda hook: raised.append(hook.exc_value))
    for _ in range(40):  # the code before raised in about 9 of 10 of these
        server = rebuild_process._Server()

        def start(deadline=float("inf"), server=server):
            server.process = _FakeProcess()
            raise rebuild_process.ServerFailed("it did not start")  # warm() then stops it, as a failed start does

        server._start = start
        warming = server.warm()
        try:
            server.close()
        except Exception as error:  # noqa: BLE001 - what the old race raised here, in the main thread
            raised.append(error)
        warming.join(5)
        assert server.process is None
    assert raised == []


def test_a_student_folder_with_a_namespace_package_of_its_own_reads_it(tmp_path):
    """``from envs.cartpole import ...`` with no __init__.py: the student's own code, never another student's."""
    from grader.sandbox.containment import reading

    student = tmp_path / "stud"
    (student / "envs").mkdir(parents=True)
    (student / "agent.py").write_text("from envs.cartpole import X\nclass Agent:\n    pass\n", encoding="utf-8")
    (student / "envs" / "cartpole.py").write_text("X = 1\n", encoding="utf-8")
    reading._NEIGHBOURS.clear()
    assert reading.readable_submission(str(student / "agent.py")) == [str(student)]
    (student / "envs" / "other.py").write_text("class Agent:\n    pass\n", encoding="utf-8")  # another's folder now
    reading._NEIGHBOURS.clear()
    assert reading.readable_submission(str(student / "agent.py")) == [str(student / "agent.py")]
