"""The registry is the only list of checks, and the child's operations are found through it."""

from __future__ import annotations

import ast
import csv
import io
import re
from pathlib import Path

import pytest

from grader import cli, messages, registry
from grader.hosting import batch, gradescope
from grader.check import Check, Context, Result
from grader.engine import run_check
from grader.sandbox.runner import Sandbox, operation_key
from grader.sandbox.worker import run_operation

GRADER = Path(__file__).resolve().parents[2] / "grader"


def extra_check(ctx: Context, result: Result) -> None:
    """A made-up check: full marks."""
    result.score = result.max_score


EXTRA = Check("docstrings", 7, "every method has a docstring", None, extra_check)


@pytest.fixture
def with_extra_check(monkeypatch):
    monkeypatch.setattr(registry, "CHECKS", [*registry.CHECKS, EXTRA])


def test_every_check_module_defines_one_check_and_is_registered():
    helpers = ("__init__", "training", "rounds", "trainee")  # what train and solved share: no check of their own
    modules = sorted(p.stem for p in (GRADER / "checks").glob("*.py") if p.stem not in helpers)
    assert sorted(check.function.__module__.rsplit(".", 1)[1] for check in registry.CHECKS) == modules
    assert len(set(registry.check_ids())) == len(registry.CHECKS)
    assert sum(check.points for check in registry.CHECKS) == 100


def test_a_new_check_is_one_line_in_the_registry(with_extra_check, tmp_path):
    out = io.StringIO()
    assert cli.main(["--list"], out=out) == 0
    assert re.search(r"^docstrings\s+7\s+every method has a docstring$", out.getvalue(), re.M)
    assert re.search(r"^total\s+107$", out.getvalue(), re.M)
    parser_help = cli.build_parser().format_help()
    assert "docstrings" in parser_help
    assert EXTRA in cli.selected_checks(cli.build_parser().parse_args(["--quick"]))
    rows = [{"name": "s", "total": 7, "max": 107, "points": {"docstrings": 7}, "seconds": 1.0, "reasons": {}}]
    summary = tmp_path / "summary.csv"
    batch.write_csv(str(summary), rows, registry.CHECKS)
    header, row = list(csv.reader(summary.open(encoding="utf-8")))
    assert header == ["name", "total", *registry.check_ids(), "seconds", "lost"] and header[-3] == "docstrings"
    assert row[header.index("docstrings")] == "7"
    problem = gradescope.results_for_problem("nothing submitted")
    assert problem["max_score"] == 107 and problem["tests"][-1]["name"] == "docstrings"


def test_no_module_outside_the_checks_names_a_check_id():
    """Ids are the checks' own business: the engine, the CLI, the batch and the reports go by the registry."""
    ids = set(registry.check_ids())
    for path in GRADER.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and node.value in ids:
                pytest.fail(f"{path.name}:{node.lineno} names the check id {node.value!r}")


def test_operations_are_found_by_the_function_itself():
    table = registry.operations()
    for check in registry.CHECKS:
        for operation in check.operations:
            assert table[operation_key(operation)] is operation
            assert isinstance(getattr(operation, "reseed", None), bool), f"{operation.__name__} is not an @operation"


def test_an_unregistered_operation_is_the_graders_error_never_the_students():
    def typo_operation(child):
        return {}

    def broken_check(ctx, result):
        ctx.sandbox.call(typo_operation, {})

    sandbox = Sandbox("never_started.py", seed=1, operations=registry.operations())  # refused before any child is started
    result = Result("broken", 10)
    run_check(Check("broken", 10, "", None, broken_check), Context(sandbox, 1, 10, False, print), result)
    assert result.score == 0
    assert "the grader could not finish this check (Unregistered" in result.lines[0]
    assert "please tell your lecturer" in result.lines[0]
    assert sandbox.process is None


def test_the_child_refuses_an_unknown_operation_as_the_graders_error():
    class FakeChild:
        seed = 1
        path = "/nowhere.py"
        operations = registry.operations()

    answer = run_operation(FakeChild(), "grader.checks.init.no_such_operation", {})
    assert answer["error"]["kind"] == "grader" and "unknown operation" in answer["error"]["message"]


def test_a_new_check_is_one_module_in_grader_checks(tmp_path, monkeypatch):
    """Nothing else to write: the registry finds the module's CHECK and puts it in report order."""
    import sys

    from grader import checks as check_modules

    (tmp_path / "docstrings_made_up.py").write_text(
        "from grader.check import Check\n"
        "from grader.messages import Messages\n"
        "MESSAGES = Messages('docstrings', missing='{method} has no docstring')\n"
        "def check(ctx, result):\n"
        "    result.score = result.max_score\n"
        "CHECK = Check('docstrings', 7, 'every method has a docstring', None, check, messages=MESSAGES)\n",
        encoding="utf-8")
    monkeypatch.setattr(check_modules, "__path__", [*check_modules.__path__, str(tmp_path)])
    try:
        found = registry.discover()
        assert [check.id for check in found] == [*registry.check_ids()[:-1], "docstrings", "solved"]
        monkeypatch.setattr(registry, "CHECKS", found)
        out = io.StringIO()
        assert cli.main(["--list-messages"], out=out) == 0 and "docstrings.missing" in out.getvalue()
        out = io.StringIO()
        assert cli.main(["--list"], out=out) == 0
        assert re.search(r"^total\s+107$", out.getvalue(), re.M)
    finally:
        sys.modules.pop("grader.checks.docstrings_made_up", None)
        messages.ALL.pop("docstrings", None)
