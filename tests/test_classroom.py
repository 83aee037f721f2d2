"""GitHub Classroom end to end, here: the handout laid out as a repository, and every step of its workflow run
as the command grader runs it (benchmarks/classroom_steps.py), on the template and on the solution.

The steps' exit codes are the points GitHub gives: each must say what the step's own report says.
"""

from __future__ import annotations

import concurrent.futures
import re

import pytest

from benchmarks.classroom_steps import graded_steps, lay_out, run_command, workflow_steps, write_seed
from grader.classroom import PLOT
from tests.conftest import SOLUTION

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow  # 16 grades, about 90 s: GitHub Classroom was retired in 2026; its steps are unit-tested
def test_every_workflow_step_earns_what_its_check_says_on_the_template_and_the_solution(tmp_path):
    kits = {"template": tmp_path / "template-kit", "solution": tmp_path / "solution-kit"}
    lay_out(kits["template"])
    lay_out(kits["solution"], SOLUTION)
    steps = workflow_steps(kits["template"])
    graded = graded_steps(steps)
    runner_temp = tmp_path / "runner-temp"
    runner_temp.mkdir()
    write_seed(steps, runner_temp, "4242")
    setup = run_command(graded[0]["with"]["setup-command"], kits["template"], runner_temp, 600)
    assert setup["code"] == 0, setup["output"] + setup["errors"]

    # Two at a time (one per core), the long solved step of the solution first.
    jobs = [(name, step) for step in reversed(graded) for name in ("solution", "template")]
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        futures = {(name, step["id"]): pool.submit(run_command, step["with"]["command"], kits[name], runner_temp,
                                                   float(step["with"]["timeout"]) * 60) for name, step in jobs}
        outcomes = {key: future.result() for key, future in futures.items()}

    passed_on_template = set()
    for step in graded:
        check_id = step["id"]
        solution = outcomes[("solution", check_id)]
        assert solution["code"] == 0, solution["output"][-3000:]
        assert re.search(rf"^\[1/1\] PASS\s+{check_id}\s+(\d+)/\1\b", solution["output"], re.M), solution["output"]
        # The seed came from the secret, through the file: told as secret, never printed.
        assert "Grading agent_template.py (the secret seed)" in solution["output"] and "4242" not in solution["output"]
        template = outcomes[("template", check_id)]
        verdict = re.search(rf"^\[1/1\] (PASS|FAIL)\s+{check_id}\b", template["output"], re.M)
        assert verdict, template["output"]
        assert template["code"] == (0 if verdict.group(1) == "PASS" else 1), template["output"]
        assert "Traceback" not in template["output"] + template["errors"]
        if verdict.group(1) == "PASS":
            passed_on_template.add(check_id)
    assert passed_on_template == {"play"}  # the untouched template plays at random: only play's 5 points

    # The solved step drew the training (the run's artifact); on the template nothing trained.
    assert (kits["solution"] / PLOT).read_bytes()[:8] == PNG
    assert re.search(r"^  solved round 1: .*; training [▁▂▃▄▅▆▇█]{5} \(", outcomes[("solution", "solved")]["output"],
                     re.M), outcomes[("solution", "solved")]["output"]
    assert not (kits["template"] / PLOT).exists()
    assert "No plot" in outcomes[("template", "solved")]["output"]


def test_classroom_writes_into_a_template_repository_only_what_it_lacks(run_grader, tmp_path):
    repository = tmp_path / "template-repo"
    repository.mkdir()
    (repository / "requirements.txt").write_text("gymnasium\n")
    run = run_grader("classroom", "--out", str(repository), json_report=False)
    assert run.code == 0
    assert (repository / ".github" / "workflows" / "classroom.yml").exists()
    assert (repository / "grader" / "cli.py").exists()
    assert (repository / "requirements.txt").read_text() == "gymnasium\n"  # the lecturer's own is kept
    assert "kept requirements.txt" in run.output and "there is no agent_template.py" in run.output
    again = run_grader("classroom", "--out", str(repository), json_report=False)
    assert "replaced .github/workflows/classroom.yml" in again.output and "kept the grader/" in again.output


def test_the_handout_folder_is_a_repository_and_never_overwrites(run_grader, tmp_path):
    folder = tmp_path / "kit"
    assert run_grader("handout", "--out", str(folder), json_report=False).code == 0
    names = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
    assert {"agent_template.py", "README.md", "requirements.txt", ".gitignore", "grader/cli.py"} <= names
    assert ".github/workflows/classroom.yml" not in names  # only with --classroom
    assert "git init" in run_grader("handout", "--out", str(tmp_path / "other"), json_report=False).output
    again = run_grader("handout", "--out", str(folder), json_report=False)
    assert again.code == 2 and "not empty" in again.errors
