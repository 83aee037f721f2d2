"""The engine's paths, with a scripted child: a file that cannot be graded, a missing method, a check not
attempted, a dependency that fails first, a crash of the grader's own, the grade's deadline, a slow check
alongside (and cancelled once it can no longer be earned)."""

from __future__ import annotations

import dataclasses
import io
import time

import pytest

from grader import engine, registry
from grader.check import ERRORS, GRADE_MARGIN, Check, Context, Result, call, explain_error
from grader.sandbox.child import describe_submission, operation
from grader.messages import Messages
from tests.unit.fakes import FakeSandbox, raised

SAY = Messages("test_engine", wrong="{method} returned {value}", cannot="not attempted: {why}")


@operation
def ask(child, value: int) -> int:
    """A made-up operation: the scripted child answers it."""
    return value


def asking(method: str):
    """A made-up check of ``method``: full marks when the child answers ``ask`` with 1."""
    def check(ctx: Context, result: Result) -> None:
        outcome = call(ctx, result, ask, {"value": 1}, 10, f"{method}()", method)
        if outcome is None:
            return
        if outcome.value != 1:
            result.fail(SAY.wrong(method=method, value=outcome.value))
            return
        result.score = result.max_score
    return check


def crashing(ctx: Context, result: Result) -> None:
    raise ZeroDivisionError("a bug of the grader's")


FIRST = Check("first", 10, "made up", "get_samples", asking("get_samples"), operations=(ask,))
SECOND = Check("second", 10, "made up", "train", asking("train"), operations=(ask,), depends_on=("get_samples",))
BUGGY = Check("buggy", 5, "made up", None, crashing)


def needs_first(ctx: Context):
    result = ctx.results.get("first")
    return SAY.cannot(why="first fell short") if result is not None and not result.passed else None


SLOW = Check("slow", 20, "made up", "train", asking("train"), operations=(ask,), slow=True, precondition=needs_first,
             training_time=None)


class Scripted:
    """A sandbox factory: every child it makes answers ``ask`` with ``answer`` (a value or an Outcome)."""

    def __init__(self, answer=1, load=None, methods=("get_samples", "train"), agent=True):
        self.answer = answer
        self.load = load
        self.description = {"has_agent": agent, "classes": ["Agent"] if agent else ["Policy"],
                            "methods": {m: {"todo": False, "required": []} for m in methods},
                            "defined": list(methods)}
        self.made: list[FakeSandbox] = []

    def __call__(self, path, seed, operations):
        sandbox = FakeSandbox({ask: self.answer, describe_submission: self.description}, load=self.load)
        self.made.append(sandbox)
        return sandbox


@pytest.fixture
def made_up_checks(monkeypatch):
    checks = [FIRST, SECOND, BUGGY, SLOW]
    monkeypatch.setattr(registry, "CHECKS", checks)
    return checks


def grade(checks, factory, alongside=False, budget=30.0, warm_up=None):
    out = io.StringIO()
    results, _elapsed = engine.grade("student.py", checks, 1, budget, False, out=out, alongside=alongside,
                                     sandbox_factory=factory, warm_up=warm_up)
    return {result.id: result for result in results}, out.getvalue()


def test_every_check_passes_on_right_answers(made_up_checks):
    results, report = grade([FIRST, SECOND], Scripted())
    assert all(result.passed for result in results.values())
    assert report.rstrip().endswith("Next step: none, every check passed.")


def test_a_file_that_cannot_be_imported_is_told_once_and_costs_every_check(made_up_checks):
    load = {"error": {"type": "ModuleNotFoundError", "kind": "error", "traceback": "",
                      "message": "No module named 'gym'"}}
    factory = Scripted(load=load)
    results, report = grade([FIRST, SECOND], factory)
    assert [r.said[0].id for r in results.values()] == ["file.not-graded", "file.not-graded"]
    assert results["first"].details and not results["second"].details  # the whole story once, with the first
    assert report.count("Importing the file failed") == 1
    assert "Next step: gym is the slides' old package" in report
    assert factory.made[0].calls == []  # nothing of the file was run


def test_a_file_without_class_agent(made_up_checks):
    results, report = grade([FIRST], Scripted(agent=False))
    assert results["first"].has("file.not-graded")
    assert "The file defines no class Agent (classes found: Policy)" in report


def test_a_missing_method_is_named_with_the_methods_the_agent_has(made_up_checks):
    results, _report = grade([FIRST, SECOND], Scripted(methods=("get_samples", "trian")))
    assert results["first"].passed
    said = results["second"].said[0]
    assert said.id == "error.no-method" and "Did you name it trian?" in said.text


def test_a_failing_dependency_is_named_once_and_an_error_inside_it_is_not_named_twice(made_up_checks):
    results, _report = grade([FIRST, SECOND], Scripted(answer=2))
    assert results["second"].has("error.depends-on-failing")
    inside = raised("boom", functions=["train", "get_samples"])
    results, _report = grade([FIRST, SECOND], Scripted(answer=inside))
    assert results["second"].has("error.fix-first") and not results["second"].has("error.depends-on-failing")


PLAYING = dataclasses.replace(SECOND, id="playing", plays_network=True)


def test_the_rebuild_process_starts_once_a_method_the_network_check_runs_through_passes(made_up_checks):
    factory, asked_before = Scripted(), []

    def warm_up():
        asked_before.append(len(factory.made[0].called(ask)))

    results, _report = grade([FIRST, PLAYING], factory, warm_up=warm_up)
    assert results["playing"].passed
    assert asked_before == [1]  # once, after first's question and before playing's
    started_again = []
    for checks, other in (([FIRST, PLAYING], Scripted(answer=2)),  # first failed: playing is hopeless
                          ([FIRST, SECOND], Scripted()),  # nothing plays the network
                          ([PLAYING, FIRST], Scripted())):  # nothing left to play it
        grade(checks, other, warm_up=lambda: started_again.append(checks))
    assert started_again == []


def test_a_bug_of_the_graders_own_costs_that_check_only(made_up_checks):
    results, report = grade([FIRST, BUGGY, SECOND], Scripted())
    assert results["first"].passed and results["second"].passed
    assert results["buggy"].score == 0 and results["buggy"].has("error.crashed")
    assert results["buggy"].lines[0] == ("the grader could not finish this check (ZeroDivisionError: a bug of the "
                                         "grader's); please tell your lecturer.")


def test_a_check_not_attempted_says_why_and_runs_nothing(made_up_checks):
    factory = Scripted(answer=2)
    results, report = grade([FIRST, SLOW], factory)
    assert results["slow"].said[0].id == "test_engine.cannot" and results["slow"].score == 0
    assert len(factory.made[0].called(ask)) == 1  # first's own call only


def test_the_grade_has_a_deadline_from_the_selected_checks(made_up_checks):
    factory = Scripted()
    before = time.monotonic()
    grade([FIRST], factory, budget=500.0)
    limit = factory.made[0].deadline - before
    assert limit == pytest.approx(GRADE_MARGIN - engine.CLOSING_TIME, abs=1)  # no check trains for the budget
    grade([FIRST, SLOW], factory, budget=500.0)
    assert factory.made[-1].deadline - before == pytest.approx(GRADE_MARGIN + 500.0 - engine.CLOSING_TIME, abs=5)


def test_a_slow_check_runs_alongside_and_its_lines_wait_for_its_turn(made_up_checks):
    factory = Scripted()
    results, report = grade([FIRST, SLOW], factory, alongside=True)
    assert results["slow"].passed and len(factory.made) == 2  # a child of its own
    assert report.index("[1/2] PASS  first") < report.index("[2/2] slow: started alongside")


def test_a_slow_check_that_can_no_longer_be_earned_is_cancelled(made_up_checks):
    factory = Scripted(answer=2)
    results, _report = grade([FIRST, SLOW], factory, alongside=True)
    assert results["slow"].said[0].id == "test_engine.cannot"
    assert factory.made[1].stop.is_set()  # its child was told to stop


def test_several_slow_checks_share_the_budget():
    other = Check("slow2", 5, "made up", "train", asking("train"), slow=True, training_time=None, budget_share=3.0)
    assert engine.budget_shares([FIRST, SLOW, other], 400.0) == {"slow": 100.0, "slow2": 300.0}
    assert engine.budget_shares([FIRST], 400.0) == {}


def test_the_error_explained_for_each_kind_the_child_reports():
    ctx = Context(FakeSandbox(), 1, 10, False, print, registry.CHECKS)
    for kind, expected in [("timeout", "error.timeout"), ("interrupted", "error.interrupted"),
                           ("exit", "error.exit"), ("input", "error.input"), ("not_implemented",
                                                                               "error.not-implemented"),
                           ("memory", "error.died"), ("deadline", "error.deadline"), ("error", "error.raised")]:
        first = explain_error(raised("x", kind=kind), "f()", ctx, None)[0]
        assert first.id == expected, kind
    assert ERRORS.interrupted.id == "error.interrupted"
