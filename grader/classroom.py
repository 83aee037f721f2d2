"""GitHub Classroom's autograding workflow, one step per check (``python -m grader classroom``, in
``grader.packaging``, writes it).

GitHub Classroom runs ``.github/workflows/classroom.yml`` of each student's
repository on every push, on a runner of its own. The workflow written here
is in the format Classroom generates: one
``classroom-resources/autograding-command-grader`` step per check of
``grader.registry.CHECKS`` (``python -m grader --check ID``; exit code 0
earns the step's points, anything else none, so each check is all or
nothing), then ``classroom-resources/autograding-grading-reporter``, which
adds them up for Classroom.

Two things the command grader does not pass on shape the steps: it runs a
command with only ``PATH`` and ``HOME`` in its environment, so the seed (the
secret ``GRADER_SEED``) goes to the grader through a file an earlier step
writes (``--seed-file``); and each step's ``timeout`` is in whole minutes, so
it is the check's own time limit (``grader.check.time_limit``) plus the
grader's start, rounded up.
"""

from __future__ import annotations

import math

from grader import registry
from grader.check import time_limit

WORKFLOW = ".github/workflows/classroom.yml"
COMMAND_GRADER = "classroom-resources/autograding-command-grader@v1"
REPORTER = "classroom-resources/autograding-grading-reporter@v1"
PYTHON_VERSION = "3.11"
STUDENT_FILE = "agent_template.py"
PLOT = "learning-curve.png"
STARTUP_SECONDS = 60.0
"""Allowed for Python, the grader and the first child's TensorFlow import, on top of a check's time limit:
about 5 s here (benchmarks/README.md has the table), a dozen times that for a slow runner."""
SEED_FILE_NAME = "grader-seed"
SEED_FILE = "${{ runner.temp }}/" + SEED_FILE_NAME
"""Where the seed step writes the secret: an Actions expression, filled in before the step runs, so it works
whatever environment and shell the command grader gives its command."""
SETUP_COMMAND = "python -m pip install --quiet -r requirements.txt"
"""Each grading step's setup: a no-op after the install step (a few seconds), so that a step also stands alone."""


def step_minutes(check, budget: float) -> int:
    """The step's timeout: the check's time limit alone plus the grader's start, in whole minutes."""
    return math.ceil((time_limit([check], budget) + STARTUP_SECONDS) / 60.0)


def command(check, budget: float) -> str:
    """The step's command: one check of the student's file, with the secret seed (and, for solved, the budget
    and the picture of the training)."""
    parts = ["python -m grader --check", check.id, "--seed-file", SEED_FILE]
    if check.training_time is None:
        parts += ["--budget", f"{budget:g}", "--plot", PLOT]
    return " ".join(parts + [STUDENT_FILE])


STEP_LIMIT_MINUTES = 60
"""The longest timeout the command grader takes."""


def budget_refusal(budget: float) -> str | None:
    """Why a workflow cannot be written for this budget (a step would outlast Classroom's limit), or None."""
    for check in registry.CHECKS:
        if step_minutes(check, budget) > STEP_LIMIT_MINUTES:
            return (f"a budget of {budget:g} s makes the {check.id} step {step_minutes(check, budget)} minutes "
                    f"long, and Classroom's steps stop at {STEP_LIMIT_MINUTES}: give at most "
                    f"{STEP_LIMIT_MINUTES * 60 - STARTUP_SECONDS - (time_limit([check], 0)):g} s")
    return None


def workflow(budget: float = 600.0) -> str:
    """The text of .github/workflows/classroom.yml; ValueError for a budget that budget_refusal refuses."""
    refusal = budget_refusal(budget)
    if refusal:
        raise ValueError(refusal)
    for check in registry.CHECKS:
        if check.points != int(check.points):
            raise ValueError(f"{check.id} is worth {check.points} points: Classroom's max-score is a whole number")
    steps = []
    for check in registry.CHECKS:
        steps.append(f"""    - name: {check.id}
      id: {check.id}
      uses: {COMMAND_GRADER}
      with:
        test-name: {check.id}
        setup-command: {SETUP_COMMAND}
        command: {command(check, budget)}
        timeout: {step_minutes(check, budget)}
        max-score: {int(check.points)}
""")
    results = "".join(f'        {check.id.upper()}_RESULTS: "${{{{steps.{check.id}.outputs.result}}}}"\n'
                      for check in registry.CHECKS)
    runners = ",".join(check.id for check in registry.CHECKS)
    return f"""# GitHub Classroom's autograding for the CartPole kit, written by `python -m grader classroom`.
# GitHub Classroom was retired on 2026-08-28: these steps still run, but nothing reads the points they post.
# Its successors: `python -m grader classroom50` (Classroom 50) and `python -m grader actions` (plain Actions).
# One step per check of the grader: a step earns its points when the check passes, none otherwise.
# The seed: a repository or organisation secret called GRADER_SEED (Settings > Secrets and variables >
# Actions), 128 random bits (python -c 'import secrets; print(secrets.randbits(128))'); without it the
# grader uses its public default seed and the seed step says so.
name: Autograding Tests
'on':
- push
- repository_dispatch
permissions:
  checks: write
  actions: read
  contents: read
jobs:
  run-autograding-tests:
    runs-on: ubuntu-latest
    if: github.actor != 'github-classroom[bot]'
    steps:
    - name: Checkout code
      uses: actions/checkout@v4
    - name: Set up Python
      uses: actions/setup-python@v5
      with:
        python-version: '{PYTHON_VERSION}'
        cache: pip
    - name: Install the kit's packages
      run: python -m pip install -r requirements.txt
    - name: The grading seed
      env:
        GRADER_SEED: ${{{{ secrets.GRADER_SEED }}}}
      run: |
        printf '%s' "$GRADER_SEED" > "$RUNNER_TEMP/{SEED_FILE_NAME}"
        if [ -z "$GRADER_SEED" ]; then echo "::warning::no GRADER_SEED secret: graded with the public default seed"; fi
{"".join(steps)}    - name: Autograding Reporter
      uses: {REPORTER}
      env:
{results}      with:
        runners: {runners}
    - name: The picture of the training
      if: always()
      uses: actions/upload-artifact@v4
      with:
        name: learning-curve
        path: {PLOT}
        if-no-files-found: ignore
"""
