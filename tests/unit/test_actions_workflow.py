"""The plain GitHub Actions workflow (python -m grader actions), as GitHub reads it (PyYAML): one grade, the report
in the job summary, the JSON and the picture as artifacts, red or green with the grader's exit code.

tests/test_classroom50.py runs its steps' commands as the runner would.
"""

from __future__ import annotations

import math

import pytest
import yaml

from grader.hosting import actions
from grader.check import GRADE_MARGIN


def steps_of(text: str) -> tuple[dict, dict, list[dict]]:
    workflow = yaml.safe_load(text)
    (job,) = workflow["jobs"].values()
    return workflow, job, job["steps"]


def test_one_job_on_every_push_with_read_only_permissions_and_a_timeout_from_the_budget():
    workflow, job, steps = steps_of(actions.workflow(600.0))
    assert workflow["on"] == {"push": None, "workflow_dispatch": None}
    assert workflow["permissions"] == {"contents": "read"}
    assert job["runs-on"] == "ubuntu-latest"
    assert job["timeout-minutes"] == math.ceil((actions.INSTALL_SECONDS + GRADE_MARGIN + 600 + actions.START_SECONDS)
                                               / 60)
    assert steps[0]["uses"] == "actions/checkout@v4"
    assert steps[1]["uses"] == "actions/setup-python@v5" and steps[1]["with"] == {"python-version": "3.11",
                                                                                  "cache": "pip"}
    assert steps[2]["run"] == "python -m pip install -r requirements.txt"


def test_one_grade_whose_exit_code_is_the_jobs_colour():
    _workflow, _job, steps = steps_of(actions.workflow(300.0, "my_agent.py"))
    grade = next(step for step in steps if step.get("id") == "grade")
    assert grade["shell"] == "bash" and "if" not in grade
    script = grade["run"]
    grades = [line for line in script.splitlines() if line.startswith("python -m grader ")]
    assert len(grades) == 1  # one grade
    assert "--json grade.json --plot learning-curve.png my_agent.py" in script and "--budget 300" in script
    assert "${GITHUB_SHA:0:7}" in script  # the commit's seed
    assert "status=${PIPESTATUS[0]}" in script and script.rstrip().endswith('exit "$status"')


def test_the_summary_and_the_artifact_come_whatever_the_grade():
    _workflow, _job, steps = steps_of(actions.workflow())
    summary, artifact = steps[-2], steps[-1]
    assert summary["if"] == "always()" and summary["shell"] == "python"
    assert "GITHUB_STEP_SUMMARY" in summary["run"]
    compile(summary["run"], "summary", "exec")  # the step's Python is Python
    assert artifact["if"] == "always()" and artifact["uses"] == "actions/upload-artifact@v4"
    assert artifact["with"]["path"].split() == ["grade.json", "grade-report.txt", "learning-curve.png"]


def test_a_budget_past_githubs_six_hours_is_refused():
    assert actions.budget_refusal(600.0) is None
    assert "at most" in actions.budget_refusal(6 * 3600.0)
    assert "never ends" in actions.budget_refusal(float("inf"))  # refused in words, not an OverflowError
    with pytest.raises(ValueError):
        actions.workflow(6 * 3600.0)


def test_actions_writes_the_workflow_and_only_what_the_repository_lacks(run_grader, tmp_path):
    repository = tmp_path / "template-repo"
    repository.mkdir()
    (repository / "requirements.txt").write_text("gymnasium\n")
    run = run_grader("actions", "--out", str(repository), json_report=False)
    assert run.code == 0, run.errors
    assert (repository / actions.WORKFLOW).read_text() == actions.workflow()
    assert (repository / "grader" / "cli.py").exists()
    assert (repository / "requirements.txt").read_text() == "gymnasium\n"
    assert "kept requirements.txt" in run.output and "there is no agent_template.py" in run.output
    assert run_grader("actions", "--out", str(repository), "--file", "a b.py", json_report=False).code == 2
