"""Whatever one file of a class makes a stage of the grader do (its import, its checks, its review, the writing of
its results), it costs that file its line: the CSV, the others' results.json and the class report are complete.

The grade is engine.grade's own, on a scripted child (no process, no TensorFlow); the stage of one submission,
bob's, is made to raise."""

from __future__ import annotations

import csv
import io
import json

import pytest

from grader import engine, plots
from grader.check import Check, Context, Result
from grader.hosting import batch, class_report
from grader.sandbox.child import describe_submission
from tests.unit.fakes import FakeSandbox


def full_marks(ctx: Context, result: Result) -> None:
    result.score = result.max_score


CHECKS = [Check("whole", 10, "made up", None, full_marks)]


def factory(path, seed, operations):
    """A scripted child for the file at path: it defines class Agent, and the check needs nothing of it."""
    sandbox = FakeSandbox({describe_submission: {"has_agent": True, "classes": ["Agent"], "methods": {},
                                                 "defined": []}})
    sandbox.path = path
    return sandbox


def is_bob(path) -> bool:
    return str(path).endswith("bob.py")


def raising(error, original=None, when=is_bob, of=lambda *arguments, **keywords: arguments[0]):
    """``original`` (or nothing), except where ``when`` holds of ``of(arguments)``: there it raises ``error``."""
    def stage(*arguments, **keywords):
        if when(of(*arguments, **keywords)):
            raise error
        return original(*arguments, **keywords) if original else None
    return stage


def break_import(monkeypatch):
    monkeypatch.setattr(engine, "open_submission", raising(RecursionError("maximum recursion depth exceeded"),
                                                           engine.open_submission, of=lambda s, *a: s.path))


def break_checks(monkeypatch):
    monkeypatch.setattr(engine, "attempt", raising(RuntimeError("a bug in a check's frame"), engine.attempt,
                                                   of=lambda check, context, *a: context.sandbox.path))


def break_review(monkeypatch):
    monkeypatch.setattr(engine.review, "review_data", raising(RecursionError("maximum recursion depth exceeded"),
                                                              engine.review.review_data, of=lambda r, path, *rest: path))


def break_report(monkeypatch):
    monkeypatch.setattr(batch, "gradescope", raising(
        RuntimeError("a value that will not go into JSON"), batch.gradescope,
        when=lambda found: found[1] == "Graded bob" and found[0], of=lambda results, elapsed, header: (
            any(result.passed for result in results), header)))


def break_everything(monkeypatch):
    monkeypatch.setattr(batch.Grading, "grade_one", raising(MemoryError("out of memory"), batch.Grading.grade_one,
                                                            when=lambda s: s.name == "bob", of=lambda self, s, p: s))


STAGES = {  # how bob's stage is broken, and what his line then says (None: his points stand)
    "import": (break_import, "the grader failed on this submission at its import (RecursionError: maximum "
                             "recursion depth exceeded)"),
    "checks": (break_checks, "the grader failed on this submission in its checks (RuntimeError: a bug in a "
                             "check's frame)"),
    "review": (break_review, None),
    "report": (break_report, "the grader failed on this submission writing its results (RuntimeError: a value "
                             "that will not go into JSON)"),
    "batch": (break_everything, "the grader failed on this submission in the batch (MemoryError: out of memory)"),
}


@pytest.fixture
def scripted_grade(monkeypatch):
    """engine.grade on the scripted child; the class report's slow parts (its histogram, copydetect) left out."""
    monkeypatch.setattr(plots, "plot_totals", lambda path, *arguments: None)
    monkeypatch.setattr(class_report.review, "code_pairs", lambda paths, template, **keywords: [])
    real = engine.grade
    monkeypatch.setattr(engine, "grade", lambda path, checks, seed, budget, verbose, out=None, alongside=True: real(
        path, checks, seed, budget, verbose, out=out, alongside=False, sandbox_factory=factory, warm_up=None))


@pytest.mark.parametrize("stage", list(STAGES))
def test_a_stage_that_raises_on_one_file_costs_that_file_its_line_and_nothing_else(stage, tmp_path, monkeypatch,
                                                                                   scripted_grade):
    folder = tmp_path / "class"
    folder.mkdir()
    for name in ("alice", "bob", "carol"):
        (folder / f"{name}.py").write_text("class Agent:\n    pass\n", encoding="utf-8")
    breaking, said = STAGES[stage]
    breaking(monkeypatch)
    out, summary, results, report = io.StringIO(), tmp_path / "summary.csv", tmp_path / "json", tmp_path / "class.md"
    code = batch.grade_batch([str(folder)], CHECKS, 1, 10.0, 1, str(summary), str(results), False, out, str(report))
    rows = {row["name"]: row for row in csv.DictReader(summary.open(encoding="utf-8"))}
    assert list(rows) == ["alice", "bob", "carol"]
    for name in ("alice", "carol"):  # the others: complete, as if bob were not there
        assert rows[name]["total"] == "10" and rows[name]["lost"] == ""
        data = json.loads((results / f"{name}.json").read_text(encoding="utf-8"))
        assert data["score"] == 10 and data["tests"][0]["status"] == "passed"
        if stage != "batch":
            assert f"Graded {name}" in data["output"]
    text = report.read_text(encoding="utf-8")
    assert "# Class report" in text and "3 submissions" in text and "## Review list" in text
    assert "Traceback" not in out.getvalue()
    if said is None:  # the review is extra: bob keeps his points, and staff are told to read his file
        assert code == 0 and rows["bob"]["total"] == "10"
        assert "review: the review of this file failed (RecursionError: maximum recursion depth exceeded)" in (
            rows["bob"]["lost"])
        assert "| bob | the review of this file failed (RecursionError: maximum recursion depth exceeded)" in text
        flags = json.loads((results / "bob.json").read_text(encoding="utf-8"))["extra_data"]["review"]["flags"]
        assert flags[0]["kind"] == engine.REVIEW_FAILED
    else:
        assert code == 1 and rows["bob"]["total"] == "0" and said in rows["bob"]["lost"]
        assert "| 1 | the grader failed on this submission" in text  # the class report's mistakes table names it
        if stage != "batch":  # a stage that fails still leaves bob's results.json, saying why
            bob = json.loads((results / "bob.json").read_text(encoding="utf-8"))
            assert bob["score"] == 0 and said in bob["tests"][0]["output"]


def test_resume_reads_back_a_failed_review_as_it_was_graded(tmp_path, monkeypatch, scripted_grade):
    folder = tmp_path / "class"
    folder.mkdir()
    (folder / "bob.py").write_text("class Agent:\n    pass\n", encoding="utf-8")
    break_review(monkeypatch)
    batch.grade_batch([str(folder)], CHECKS, 1, 10.0, 1, None, str(tmp_path / "json"), False, io.StringIO())
    summary = tmp_path / "again.csv"
    batch.grade_batch([str(folder)], CHECKS, 1, 10.0, 1, str(summary), str(tmp_path / "json"), True, io.StringIO())
    (row,) = csv.DictReader(summary.open(encoding="utf-8"))
    assert row["total"] == "10" and row["lost"].startswith("review: the review of this file failed")


def test_similar_code_leaves_out_the_file_copydetect_cannot_read_and_compares_the_others(monkeypatch):
    real = class_report.review.code_pairs

    def code_pairs(paths, template, **keywords):
        if any(is_bob(path) for path in paths.values()):
            raise RecursionError("maximum recursion depth exceeded")
        return [{"names": sorted(paths), "similarity": [1.0, 1.0]}] if len(paths) > 1 else []

    monkeypatch.setattr(class_report.review, "code_pairs", code_pairs)
    found = class_report.similar_code({"alice": "alice.py", "bob": "bob.py", "carol": "carol.py"})
    assert found == [{"names": ["alice", "carol"], "similarity": [1.0, 1.0]}]
    assert real is not code_pairs


def test_the_review_of_a_single_file_never_raises(monkeypatch):
    break_review(monkeypatch)
    data = engine.review_of([Result("whole", 10, score=10)], "bob.py")
    assert data["flags"] == [{"kind": engine.REVIEW_FAILED, "why": "RecursionError: maximum recursion depth exceeded"}]
    assert engine.review_of([Result("whole", 10, score=10)], "alice.py")["flags"] == []
