"""Classroom 50 and plain GitHub Actions, run here as their runners run them.

Classroom 50: the teacher's config folder from ``python -m grader classroom50``, student checkouts laid out
with ``handout --classroom`` (with the solution, the untouched template, a file that crashes at import), and
``autograder.py`` run as Classroom 50's runner runs it: ``python autograder.py`` from its own folder, the
checkout as working directory, the runner's environment variables. Each ``result.json`` must pass Classroom
50's schema (a JSON-schema validator) and its cross-field rules, and its ``release-body.md`` must be the report.

Actions: ``python -m grader actions`` in the kit, the workflow read with PyYAML, and each step's command run
as the runner's bash (and Python) would run it.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from grader import registry
from grader.hosting import actions, classroom50_runner
from tests.classroom50_contract import problems
from tests.conftest import ROOT, SOLUTION, TEMPLATE

PNG = b"\x89PNG\r\n\x1a\n"
SHA = "0123456789abcdef0123456789abcdef01234567"
"""The graded commit: its short SHA is the seed (0x0123456), so the grade is fixed."""
CRASHES = "import numpy as np\n\nraise RuntimeError('this agent crashes when it is imported')\n"


def kit(tmp_path: Path, name: str, *arguments: str) -> Path:
    folder = tmp_path / name
    completed = subprocess.run([sys.executable, "-m", "grader", "handout", "--out", str(folder), *arguments],
                               cwd=ROOT, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return folder


def runner_environment(tmp_path: Path, student: str) -> dict[str, str]:
    """What Classroom 50's runner gives autograder.py (runner.py's run_entrypoint, the grade job's env)."""
    repository = f"my-org/cartpole-class-cartpole-{student}"
    tag = "submit/2026-12-15T10-00-00Z-0123456"
    environment = {
        "PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""),
        "HOME": str(tmp_path / "home"), "RUNNER_TEMP": str(tmp_path / "runner-temp"),
        "CLASSROOM": "cartpole-class", "ASSIGNMENT": "cartpole", "SUBMISSION_TAG": tag, "MODE": "individual",
        "PAGES_BASE_URL": "https://my-org.github.io/classroom50", "USERNAME": student, "OWNER": student,
        "ASSIGNMENT_TYPE": "individual", "GITHUB_ACTIONS": "true", "GITHUB_SHA": SHA,
        "GITHUB_REPOSITORY": repository, "GITHUB_SERVER_URL": "https://github.com", "GITHUB_ACTOR": student,
        "COMMIT_URL": f"https://github.com/{repository}/commit/{SHA}",
        "RELEASE_URL": f"https://github.com/{repository}/releases/tag/submit%2F2026-12-15T10-00-00Z-0123456",
        "REVIEW_URL": f"https://github.com/{repository}/compare/{'f' * 40}...{SHA}",
    }
    if os.environ.get("PYTHONPATH"):
        environment["PYTHONPATH"] = os.environ["PYTHONPATH"]
    return environment


def run_autograder(entrypoint: Path, checkout: Path, environment: dict[str, str]) -> dict:
    """runner.py's way: [python, autograder.py], cwd the checkout; then what it left there."""
    completed = subprocess.run([sys.executable, str(entrypoint)], cwd=checkout, env=environment,
                               capture_output=True, text=True, timeout=600)
    result = checkout / classroom50_runner.RESULT_FILE
    body = checkout / classroom50_runner.BODY_FILE
    plot = checkout / classroom50_runner.PLOT
    return {"code": completed.returncode, "log": completed.stdout + completed.stderr,
            "result": json.loads(result.read_text()) if result.exists() else None,
            "body": body.read_text(encoding="utf-8") if body.exists() else None,
            "plot": plot.read_bytes()[:8] if plot.exists() else None}


# CI time: Classroom 50's whole grade (30 s) and the Actions workflow's (26 s) are slow; their parts (the folder,
# the install, result.json, the release body, the workflow's fields, its summary script run) are unit-tested
# (tests/unit/test_classroom50.py, test_actions_workflow.py, test_markup.py). Run them with -m slow.
@pytest.mark.slow
def test_classroom50_grades_the_solution_the_template_and_a_crash_as_its_runner_runs_the_autograder(tmp_path):
    config = tmp_path / "classroom50"
    made = subprocess.run([sys.executable, "-m", "grader", "classroom50", "--classroom", "cartpole-class",
                           "--assignment", "cartpole", "--out", str(config), "--budget", "60"],
                          cwd=ROOT, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    # The runner extracts the bundle elsewhere (RUNNER_TEMP) and runs its autograder.py from there.
    bundle = tmp_path / "runner-temp" / "classroom50-runtime" / "cartpole"
    shutil.copytree(config / "cartpole-class" / "autograders" / "cartpole", bundle)
    (tmp_path / "home").mkdir()
    base = kit(tmp_path, "template-repository", "--classroom")
    assert not (base / ".github").exists()
    checkouts = {}
    for student, agent in (("solution", SOLUTION.read_text()), ("template", TEMPLATE.read_text()),
                           ("crash", CRASHES)):
        checkouts[student] = shutil.copytree(base, tmp_path / f"checkout-{student}")
        (checkouts[student] / "agent_template.py").write_text(agent)
    # The checkout's own grader is the student's to change: the autograder must never run it.
    (checkouts["solution"] / "grader" / "engine.py").write_text("raise RuntimeError('the checkout grader ran')\n")

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:  # one grade per core
        futures = {student: pool.submit(run_autograder, bundle / "autograder.py", checkout,
                                        runner_environment(tmp_path, student))
                   for student, checkout in checkouts.items()}
        runs = {student: future.result() for student, future in futures.items()}

    for student, run in runs.items():
        assert run["code"] == 0, run["log"][-4000:]  # graded: a low score or a crash is a result, not an error
        assert "the kit's packages are installed already: no install" in run["log"]
        assert "Traceback" not in run["log"].split("Grading", 1)[0]
        document = run["result"]
        assert problems(document) == [], (student, problems(document))
        assert [test["test-name"] for test in document["tests"]] == registry.check_ids()
        assert document["owner"] == student and document["submission"].startswith("submit/")
        assert document["commit"].endswith(SHA) and document["max-score"] == 100
        body = run["body"]
        assert body.startswith(f"## CartPole grade: {document['score']}/100")
        for test in document["tests"]:
            verdict = "PASS" if test["passed"] else "FAIL"
            assert f"| `{test['test-name']}` | {verdict} | {test['score']}/{test['max-score']} |" in body
        assert "**Next step: " in body and "<details><summary>The grader's whole report</summary>" in body
        assert f"python -m grader --seed {0x0123456} --budget 60 agent_template.py" in body

    solution, template, crash = runs["solution"], runs["template"], runs["crash"]
    assert solution["result"]["score"] == 100 and all(test["passed"] for test in solution["result"]["tests"])
    assert "Next step: none, every check passed." in solution["body"]
    assert "**Your training**, as the `solved` check saw it: Training, the mean reward" in solution["body"]
    assert any(block in solution["body"] for block in "▁▂▃▄▅▆▇█")
    assert solution["plot"] == PNG and "attached to this Release: `learning-curve.png`" in solution["body"]

    scores = {test["test-name"]: test["score"] for test in template["result"]["tests"]}
    assert scores == {**{check_id: 0 for check_id in registry.check_ids()}, "play": 5}  # its usual 5 points
    assert template["plot"] is None and "did not train this agent" in template["body"]

    assert crash["result"]["score"] == 0
    assert all("could not be imported" in test["output"] for test in crash["result"]["tests"])
    assert "this agent crashes when it is imported" in crash["body"]


def workflow_steps(repository: Path) -> list[dict]:
    workflow = yaml.safe_load((repository / actions.WORKFLOW).read_text())
    (job,) = workflow["jobs"].values()
    return job["steps"]


def run_step(step: dict, repository: Path, environment: dict[str, str]) -> subprocess.CompletedProcess:
    """A run: step as the runner runs it: bash -eo pipefail (GitHub's default for bash), or python for shell:
    python, the script written to a file."""
    script = repository.parent / f"step-{abs(hash(step['name']))}"
    script.write_text(step["run"])
    shell = step.get("shell", "bash")
    command = [sys.executable, str(script)] if shell == "python" else ["bash", "--noprofile", "--norc", "-eo",
                                                                        "pipefail", str(script)]
    return subprocess.run(command, cwd=repository, env=environment, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_the_actions_workflow_grades_once_reports_in_the_summary_and_goes_red_or_green(tmp_path):
    outcomes = {}
    for name, agent in (("template", TEMPLATE), ("solution", SOLUTION)):
        repository = kit(tmp_path, f"{name}-repository")
        made = subprocess.run([sys.executable, "-m", "grader", "actions", "--out", str(repository), "--budget", "60"],
                              cwd=ROOT, capture_output=True, text=True)
        assert made.returncode == 0, made.stderr
        shutil.copy(agent, repository / "agent_template.py")
        steps = workflow_steps(repository)
        summary, output = tmp_path / f"{name}-summary.md", tmp_path / f"{name}-output"
        environment = {"PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""),
                       "HOME": os.environ.get("HOME", str(tmp_path)), "GITHUB_SHA": SHA,
                       "GITHUB_STEP_SUMMARY": str(summary), "GITHUB_OUTPUT": str(output), "CI": "true"}
        if os.environ.get("PYTHONPATH"):
            environment["PYTHONPATH"] = os.environ["PYTHONPATH"]
        install = next(step for step in steps if "pip install" in step.get("run", ""))
        if name == "template":  # the install step as written (a no-op here: the packages are installed)
            assert run_step(install, repository, environment).returncode == 0
        grade = next(step for step in steps if step.get("id") == "grade")
        graded = run_step(grade, repository, environment)
        reported = run_step(steps[-2], repository, environment)  # if: always()
        assert reported.returncode == 0, reported.stderr
        outcomes[name] = (graded, summary.read_text(encoding="utf-8"), output.read_text(), repository, steps[-1])

    graded, summary, output, repository, artifact = outcomes["template"]
    assert graded.returncode == 1 and "exit-code=1" in output  # red
    assert f"Graded with seed {0x0123456}" in graded.stdout
    assert summary.startswith("## CartPole grade: 5/100")
    assert "| `play` | PASS | 5/5 |" in summary and "| `init` | FAIL | 0/10 |" in summary
    assert "**Next step: fix init: " in summary and "```text" in summary  # the first TODO that fails, named
    assert json.loads((repository / "grade.json").read_text())["score"] == 5
    assert (repository / "grade-report.txt").exists() and not (repository / "learning-curve.png").exists()
    assert artifact["with"]["if-no-files-found"] == "warn"  # no picture for an agent that never trained

    graded, summary, output, repository, _artifact = outcomes["solution"]
    assert graded.returncode == 0 and "exit-code=0" in output, graded.stdout[-3000:]  # green
    assert summary.startswith("## CartPole grade: 100/100") and "Next step: none" in summary
    assert (repository / "learning-curve.png").read_bytes()[:8] == PNG
    assert "learning-curve.png" in summary
