"""GitHub Classroom's workflow, as GitHub reads it (PyYAML): every field Classroom's own format has.

The steps' commands run for real in tests/test_classroom.py; here, the file itself.
"""

from __future__ import annotations

import math
import shlex

import pytest
import yaml

from grader import classroom, registry
from grader.check import GRADE_MARGIN, time_limit
from grader.checks import train


RUNNER_TEMP = "/home/runner/work/_temp"


def words_of(command: str) -> list[str]:
    """The command's words once Actions has filled in its expressions, as the runner's shell sees them."""
    return shlex.split(command.replace("${{ runner.temp }}", RUNNER_TEMP))


def parsed(budget: float = 600.0) -> dict:
    return yaml.safe_load(classroom.workflow(budget))


def steps_of(workflow: dict) -> list[dict]:
    (job,) = workflow["jobs"].values()
    return job["steps"]


def test_triggers_permissions_and_the_job_are_classrooms():
    workflow = parsed()
    assert workflow["on"] == ["push", "repository_dispatch"]
    assert workflow["permissions"] == {"checks": "write", "actions": "read", "contents": "read"}
    (job,) = workflow["jobs"].values()
    assert job["runs-on"] == "ubuntu-latest"
    assert job["if"] == "github.actor != 'github-classroom[bot]'"
    steps = job["steps"]
    assert steps[0]["uses"] == "actions/checkout@v4"
    python = next(step for step in steps if step.get("uses", "").startswith("actions/setup-python@"))
    assert python["with"]["cache"] == "pip"  # the wheels are cached between pushes


def test_one_command_grader_step_per_check_with_its_id_points_and_timeout():
    graded = [step for step in steps_of(parsed()) if step.get("uses") == classroom.COMMAND_GRADER]
    assert [step["id"] for step in graded] == registry.check_ids()
    for step, check in zip(graded, registry.CHECKS):
        inputs = step["with"]
        assert inputs["test-name"] == check.id == step["name"]
        assert inputs["max-score"] == check.points
        assert "pip install" in inputs["setup-command"] and "-r requirements.txt" in inputs["setup-command"]
        words = words_of(inputs["command"])
        assert words[:5] == ["python", "-m", "grader", "--check", check.id]
        assert words[-1] == "agent_template.py"
        assert words[words.index("--seed-file") + 1] == classroom.SEED_FILE.replace("${{ runner.temp }}", RUNNER_TEMP)
        assert inputs["timeout"] == math.ceil((time_limit([check], 600.0) + classroom.STARTUP_SECONDS) / 60)
        assert inputs["timeout"] <= classroom.STEP_LIMIT_MINUTES


@pytest.mark.parametrize("budget", [300.0, 600.0, 1800.0])
def test_the_solved_steps_budget_fits_its_timeout(budget):
    solved = next(step for step in steps_of(parsed(budget)) if step.get("id") == "solved")
    words = words_of(solved["with"]["command"])
    assert float(words[words.index("--budget") + 1]) == budget
    # The grade's own deadline ends it first, with time for the grader's start.
    assert budget + GRADE_MARGIN + classroom.STARTUP_SECONDS <= solved["with"]["timeout"] * 60
    assert words[words.index("--plot") + 1] == classroom.PLOT


def test_the_reporter_lists_every_step_and_reads_each_result():
    steps = steps_of(parsed())
    reporter = next(step for step in steps if step.get("uses") == classroom.REPORTER)
    assert reporter["with"]["runners"].split(",") == registry.check_ids()
    for check_id in registry.check_ids():
        assert reporter["env"][f"{check_id.upper()}_RESULTS"] == f"${{{{steps.{check_id}.outputs.result}}}}"
    assert steps.index(reporter) > max(steps.index(s) for s in steps if s.get("uses") == classroom.COMMAND_GRADER)


def test_the_seed_comes_from_the_secret_never_from_the_file():
    text = classroom.workflow()
    assert "${{ secrets.GRADER_SEED }}" in text
    seed_step = next(step for step in steps_of(parsed()) if "GRADER_SEED" in step.get("env", {}))
    assert seed_step["env"]["GRADER_SEED"] == "${{ secrets.GRADER_SEED }}"
    assert "--seed " not in text and "GRADER_SEED=" not in text


def test_a_budget_beyond_classrooms_step_limit_is_refused_with_the_largest_that_fits():
    with pytest.raises(ValueError, match="stop at 60"):
        classroom.workflow(budget=4000.0)


def test_a_checks_time_limit_is_its_own_training_not_another_checks_budget():
    checks = {check.id: check for check in registry.CHECKS}
    assert time_limit([checks["init"]], 600.0) == GRADE_MARGIN
    assert time_limit([checks["train"]], 600.0) == GRADE_MARGIN + train.TRAIN_TIME_LIMIT
    assert time_limit([checks["solved"]], 600.0) == GRADE_MARGIN + 600.0
    assert time_limit(registry.CHECKS, 5.0) == GRADE_MARGIN + 5.0  # --budget bounds a grade with solved
    quick = [check for check in registry.CHECKS if not check.slow]
    assert time_limit(quick, 600.0) == GRADE_MARGIN + train.TRAIN_TIME_LIMIT
