"""Messages are the checks' tables, and no decision reads their words.

The proof is in two parts: every decision that reads another check's outcome
gives the same answer when every message of every table is reworded
(``reworded``), and no module outside the report's presentation reads a
result's rendered lines at all.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import io
import re
from pathlib import Path

import pytest

from grader import cli, messages, registry
from grader.hosting import class_report
from grader.check import ERRORS, Context, Result, explain_error, failing_before, hangs
from grader.checks import solved, train
from grader.report import next_step
from tests.unit.fakes import FakeSandbox, raised

GRADER = Path(__file__).resolve().parents[2] / "grader"
PRESENTATION = {"report.py", "batch.py", "gradescope.py", "classroom50_runner.py"}
"""The modules that show a result's lines (the report, the CSV's reason column, results.json's output, Classroom
50's result.json and release body)."""
FIELD = re.compile(r"\{[a-z_][a-z0-9_]*[^{}]*\}")


def tables():
    registry.message_tables()  # imports nothing new: the tables of the modules imported so far
    return list(messages.ALL.values())


@contextlib.contextmanager
def reworded():
    """Every message's words replaced by a token and its values: what a rewording could do at worst."""
    saved = {}
    for table in tables():
        for message in table:
            saved[message] = message.text
            token = hashlib.sha1(message.id.encode()).hexdigest()[:8]  # no word of the id or the text is left
            object.__setattr__(message, "text", f"<{token}> " + " ".join(FIELD.findall(message.text)))
    try:
        yield
    finally:
        for message, text in saved.items():
            object.__setattr__(message, "text", text)


def test_message_ids_are_unique_and_every_check_has_its_table():
    ids = [message.id for table in registry.message_tables() for message in table]
    assert len(ids) == len(set(ids))
    for check in registry.CHECKS:
        assert check.messages is not None and check.messages.area == check.id, check.id
        assert all(message.id.startswith(check.id + ".") for message in check.messages)


def test_list_messages_prints_every_table():
    out = io.StringIO()
    assert cli.main(["--list-messages"], out=out) == 0
    listed = [line.split()[0] for line in out.getvalue().splitlines()[1:]]
    assert sorted(listed) == sorted(message.id for table in registry.message_tables() for message in table)


def context(**results: Result) -> Context:
    ctx = Context(FakeSandbox(), 1, 10, False, print, registry.CHECKS)
    ctx.results = dict(results)
    return ctx


def decisions() -> dict:
    """What the grader decides from other checks' outcomes, in ids and scores only."""
    timed_out = Result("get_samples", 15).fail(*explain_error(raised("x", kind="timeout"), "get_samples(5)",
                                                              context(), "get_samples"))
    crashed_train = Result("train", 10).fail(*explain_error(raised("boom"), "train(...)", context(), "train"))
    not_done = Result("train", 10).fail(*explain_error(raised("", kind="not_implemented"), "train(...)", context(),
                                                       "train"))
    inside = explain_error(raised("boom", functions=["train", "get_samples"]), "train(...)",
                           context(get_samples=timed_out), "train")
    lost = [Result("init", 10, score=10), Result("get_action", 10).fail(ERRORS.raised(call="x", type="T", message="m"),
                                                                         ERRORS.old_gym_step())]
    rows = [{"name": name, "total": 0, "max": 100, "points": {}, "mistakes": {r.id: class_report.mistake(r)
                                                                             for r in lost if not r.passed}}
            for name in ("alice", "bob")]
    return {
        "train attempted": train.not_attempted(context(get_samples=timed_out)) is None,
        "hangs": hangs(context(get_samples=timed_out), train.CHECK),
        "solved after a crashed train": getattr(solved.not_attempted(context(train=crashed_train)), "id", None),
        "solved after an unwritten train": getattr(solved.not_attempted(context(train=not_done)), "id", None),
        "fix first": [said.id for said in inside],
        "failing before": failing_before(context(get_samples=timed_out), train.CHECK).id,
        "next step names": next_step(lost).split(":")[0],
        "class groups": [(g["id"], g["names"]) for g in class_report.summarise(rows, registry.CHECKS)["mistakes"]],
    }


def test_no_decision_changes_when_every_message_is_reworded():
    plain = decisions()
    with reworded():
        assert decisions() == plain
    assert plain["hangs"] == "get_samples" and plain["train attempted"] is False
    assert plain["solved after a crashed train"] is not None and plain["solved after an unwritten train"] is not None
    assert "error.fix-first" in plain["fix first"]


def test_the_engine_decides_the_same_when_every_message_is_reworded(monkeypatch):
    from tests.unit import test_engine

    monkeypatch.setattr(registry, "CHECKS", [test_engine.FIRST, test_engine.SECOND, test_engine.BUGGY,
                                             test_engine.SLOW])
    scenarios = [test_engine.Scripted(), test_engine.Scripted(answer=2),
                 test_engine.Scripted(answer=raised("boom", functions=["train", "get_samples"])),
                 test_engine.Scripted(methods=("get_samples",))]

    def outcomes():
        found = []
        for factory in scenarios:
            results, _report = test_engine.grade(list(registry.CHECKS), factory)
            found.append([(r.id, r.score, [s.id for s in r.said]) for r in results.values()])
        return found

    plain = outcomes()
    with reworded():
        assert outcomes() == plain


def test_only_the_presentation_reads_a_results_rendered_lines():
    """Decisions read ``said`` ids; ``result.lines`` (the words) is for the report, the CSV and results.json."""
    for path in sorted(GRADER.rglob("*.py")):
        if path.name in PRESENTATION:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr == "lines" and isinstance(node.ctx, ast.Load):
                pytest.fail(f"{path.relative_to(GRADER.parent)}:{node.lineno} reads .lines: decide by message id")
