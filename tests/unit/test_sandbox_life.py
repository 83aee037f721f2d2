"""The sandbox's child life cycle in a real process, with a scripted child (no TensorFlow): the import, an
answer, an env call served, a hang, a death, garbage on the pipe, an operation not in the table, the grade's
deadline and the stop."""

from __future__ import annotations

import time

import pytest

from grader.sandbox import runner
from grader.sandbox.runner import Sandbox, Unregistered, operation_key
from tests.unit import scripted_child
from tests.unit.scripted_child import echo, env, exit, sleep, unknown

TABLE = {operation_key(op): op for op in (echo, sleep, exit, env)}


def sandbox(name: str = "fine.py") -> Sandbox:
    return Sandbox(f"/nowhere/{name}", seed=1, operations=TABLE, child_main=scripted_child.main)


def test_an_answer_and_an_env_call_then_a_clean_close():
    box = sandbox()
    try:
        assert "error" not in box.start() and box.alive
        assert box.call(echo, {"x": 1}, timeout=10).value == {"x": 1}

        class Env:
            def handle(self, method, arguments):
                return ("env_ok", [method, arguments])

        assert box.call(env, {}, timeout=10, envs={0: Env()}).value == {"env said": ("env_ok", ["step", [1]])}
    finally:
        box.close()
    assert not box.alive and box.process is None


def test_a_hang_is_stopped_and_the_next_call_gets_a_fresh_child():
    box = sandbox()
    try:
        box.start()
        outcome = box.call(sleep, {}, timeout=0.2)
        assert outcome.error["kind"] == "timeout" and outcome.error["message"].startswith("did not finish within")
        assert box.call(echo, {"again": True}, timeout=10).value == {"again": True} and box.starts == 2
    finally:
        box.close()


def test_a_child_that_dies_is_reported_with_its_exit_code():
    box = sandbox()
    try:
        box.start()
        outcome = box.call(exit, {}, timeout=10)
        assert outcome.error["kind"] == "died" and "exit code 7" in outcome.error["message"]
    finally:
        box.close()


@pytest.mark.parametrize("name, kind", [("import-dies", "import_died"), ("garbage", "import_protocol")])
def test_an_import_that_dies_or_sends_garbage_is_the_files_problem_not_the_graders(name, kind):
    box = sandbox(name)
    try:
        load = box.start()
        assert load["error"]["kind"] == kind, load
    finally:
        box.close()


def test_an_operation_outside_the_table_is_refused_before_the_child_is_asked():
    box = sandbox()
    with pytest.raises(Unregistered):
        box.call(unknown, {})
    assert box.process is None


def test_an_operation_is_cut_at_the_grades_deadline_and_nothing_runs_after_it(monkeypatch):
    monkeypatch.setattr(runner, "LEAST_OPERATION_SECONDS", 0.1)  # so that the test waits 0.4 s, not 1.3
    box = sandbox()
    try:
        box.start()
        box.deadline = time.monotonic() + 0.4  # within the operation's own 10 s: the deadline decides
        assert box.call(sleep, {}, timeout=10).error["kind"] == "deadline"
        assert box.call(echo, {}, timeout=10).error["kind"] == "deadline" and not box.alive
    finally:
        box.close()


def test_a_stop_ends_the_running_operation():
    box = sandbox()
    try:
        box.start()
        box.stop.set()
        assert box.call(sleep, {}, timeout=10).error["kind"] == "interrupted"
    finally:
        box.close()


def test_the_fields_the_checks_read_of_an_error_survive_the_cleaning():
    """The parent keeps only what it reads of a child's error, each as its type: the student's line and the
    frames' functions are read (the contract's call hint, 'fix X first'), anything else is dropped."""
    from grader.sandbox.outcome import clean_error

    cleaned = clean_error({"type": "TypeError", "kind": "error", "message": "m", "traceback": "t",
                           "functions": ["play", "get_action"], "line": "action = self.get_action()",
                           "unknown": object()})
    assert cleaned["line"] == "action = self.get_action()" and cleaned["functions"] == ["play", "get_action"]
    assert "unknown" not in cleaned
    assert clean_error({"line": 7})["line"] == "7" and clean_error("not a dict")["kind"] == "protocol"
