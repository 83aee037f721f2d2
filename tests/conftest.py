"""Shared fixtures: the kit's paths, the grader run in-process, the solution's Agent."""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")

SOLUTION = ROOT / "agent_solution.py"
TEMPLATE = ROOT / "agent_template.py"


class GraderRun:
    """What one in-process run of ``python -m grader`` printed, returned and wrote."""

    def __init__(self, code: int, output: str, errors: str, results: dict | None):
        self.code = code
        self.output = output
        self.errors = errors
        self.results = results

    def test(self, check_id: str) -> dict:
        return next(t for t in self.results["tests"] if t["name"] == check_id)

    def lost(self) -> set[str]:
        return {t["name"] for t in self.results["tests"] if t["score"] < t["max_score"]}


@pytest.fixture
def run_grader(tmp_path):
    """Run the grader's main() in-process; returns a GraderRun with its JSON report."""
    from grader.cli import main

    def run(*arguments: str, json_report: bool = True) -> GraderRun:
        json_path = tmp_path / f"results-{len(list(tmp_path.iterdir()))}.json"
        stdout, stderr = io.StringIO(), io.StringIO()
        extra = ["--json", str(json_path)] if json_report else []
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main([*arguments, *extra])
        results = json.loads(json_path.read_text()) if json_path.exists() else None
        return GraderRun(code, stdout.getvalue(), stderr.getvalue(), results)

    return run


def lecturer_error(*arguments: str) -> tuple[int, list[str], str]:
    """The lecturer's command line (agent_solution.main) in this process, given arguments it refuses: (its exit
    code, the lines of stderr that say "error", all of stderr). Argparse's own errors exit, those found after
    parsing are returned; either way the code is the process's."""
    import agent_solution

    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        try:
            code = agent_solution.main(["--no-render", *arguments])
        except SystemExit as exited:
            code = exited.code
    return code, [line for line in stderr.getvalue().splitlines() if "error" in line], stderr.getvalue()


@pytest.fixture(scope="session")
def solution():
    """The solution module, imported once (TensorFlow's import costs ~3 s)."""
    import importlib

    return importlib.import_module("agent_solution")


SHARED_GROUPS = {"test_hostile": "child-users", "test_unprivileged": "child-users"}
"""Test files that must not run beside each other on two workers (``python -m pytest -n 2 --dist loadgroup``):
both grade as the grader's child users and then look for any process of those users left running."""


def pytest_collection_modifyitems(items):
    """One xdist group per test file (its module-scoped fixtures, the catalogue's grades, computed once), files of
    SHARED_GROUPS together."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module is not None else item.nodeid
        item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(module, module)))
