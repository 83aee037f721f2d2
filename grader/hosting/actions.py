"""A plain GitHub Actions workflow that grades the agent on every push, with no classroom service
(``python -m grader actions --out DIR``).

For a course that hands out a template repository and reads the grade from
GitHub itself: one job runs one ``python -m grader`` on the student's file,
puts the report into the job's summary (``$GITHUB_STEP_SUMMARY``), keeps the
JSON (Gradescope's ``results.json`` schema), the report and the picture of the
training as the run's artifact, and ends red or green with the grader's exit
code (green only on full marks). The seed is the commit's
(``grader.seed.from_commit``): the log is the student's to read, so it
could hold no secret anyway, and the same commit always gets the same grade.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Callable

from grader import markup
from grader.check import GRADE_MARGIN
from grader.hosting.classroom50 import PYTHON, STUDENT_FILE, budget_seconds

KIT = Path(__file__).resolve().parents[2]
WORKFLOW = ".github/workflows/grade.yml"
PLOT = "learning-curve.png"
JSON = "grade.json"
REPORT = "grade-report.txt"
DEFAULT_BUDGET = 600.0
INSTALL_SECONDS = 300.0
"""Allowed for setup-python and pip (the wheels come from setup-python's pip cache after the first push)."""
START_SECONDS = 60.0
JOB_LIMIT_MINUTES = 360
"""GitHub's limit for a job on its hosted runners: 6 hours."""

MARKUP_SOURCE = Path(markup.__file__).read_text(encoding="utf-8")
"""grader.markup's own source, which the summary step runs first: the report's words are escaped there as in
every other Markdown the kit writes (standard library only, so the step needs nothing installed)."""

SUMMARY_SCRIPT = MARKUP_SOURCE + f"""

import json, os, pathlib
report = pathlib.Path("{REPORT}")
grade = pathlib.Path("{JSON}")
text = report.read_text(encoding="utf-8", errors="replace") if report.exists() else "(no report: see the log)"
lines = []
if grade.exists():
    data = json.loads(grade.read_text(encoding="utf-8"))
    lines += [f"## CartPole grade: {{data['score']:g}}/{{data['max_score']:g}}", ""]
    lines += ["| check | result | points |", "|---|---|---|"]
    for test in data["tests"]:
        verdict = "PASS" if test["status"] == "passed" else "FAIL"
        lines.append(f"| {{markdown_code(test['name'], table=True)}} | {{verdict}} | "
                     f"{{test['score']:g}}/{{test['max_score']:g}} |")
else:
    lines.append("## CartPole grade: no result (the report says why)")
step = [line for line in text.splitlines() if line.startswith("Next step:")]
if step:
    lines += ["", f"**{{markdown_text(step[-1])}}**"]
if pathlib.Path("{PLOT}").exists():
    lines += ["", "The picture of the training is in this run's artifact `grade` ({PLOT})."]
text = text[-60000:].rstrip()
fence = fence_for(text, 3)
lines += ["", "<details open><summary>The grader's report</summary>", "", fence + "text", text, fence, "",
          "</details>", ""]
with open(os.environ["GITHUB_STEP_SUMMARY"], "a", encoding="utf-8") as summary:
    summary.write("\\n".join(lines))
"""

def timeout_minutes(budget: float) -> int:
    """The job's timeout: the install, the grade's own bound (GRADE_MARGIN + budget) and the grader's start."""
    return math.ceil((INSTALL_SECONDS + GRADE_MARGIN + budget + START_SECONDS) / 60.0)

def budget_refusal(budget: float) -> str | None:
    largest = JOB_LIMIT_MINUTES * 60 - INSTALL_SECONDS - GRADE_MARGIN - START_SECONDS
    if not math.isfinite(budget):  # an endless budget makes no job of minutes at all
        return f"a budget of {budget:g} s never ends, and GitHub stops a job after {JOB_LIMIT_MINUTES}: give at most {largest:g} s"
    if timeout_minutes(budget) > JOB_LIMIT_MINUTES:
        return (f"a budget of {budget:g} s makes the job {timeout_minutes(budget)} minutes long, and GitHub stops a "
                f"job after {JOB_LIMIT_MINUTES}: give at most {largest:g} s")
    return None

def grade_script(budget: float, student_file: str) -> str:
    """The grade step's bash: the commit's seed, one grade, its report kept, the grader's exit code."""
    return (f'seed=$((16#${{GITHUB_SHA:0:7}}))  # the commit\'s short SHA as a number: public, repeatable\n'
            f'echo "Graded with seed $seed: python -m grader --seed $seed {student_file} repeats this grade."\n'
            "set +e\n"
            f"python -m grader --seed \"$seed\" --budget {budget:g} --json {JSON} --plot {PLOT} {student_file} "
            f"2>&1 | tee {REPORT}\n"
            "status=${PIPESTATUS[0]}\n"
            'echo "exit-code=$status" >> "$GITHUB_OUTPUT"\n'
            'exit "$status"\n')

def _block(text: str, indent: int) -> str:
    pad = " " * indent
    return "".join(pad + line + "\n" if line else "\n" for line in text.splitlines())

def workflow(budget: float = DEFAULT_BUDGET, student_file: str = STUDENT_FILE) -> str:
    """The text of .github/workflows/grade.yml; ValueError for a budget that budget_refusal refuses."""
    refusal = budget_refusal(budget)
    if refusal:
        raise ValueError(refusal)
    return f"""# Grades the CartPole agent on every push, no classroom service: written by `python -m grader actions`.
# One grade of {student_file}; the report in the job's summary; {JSON}, {REPORT} and {PLOT} as the run's
# artifact "grade"; green only on full marks. The seed is the commit's (public: the log is the student's).
name: Grade the agent
'on':
  push:
  workflow_dispatch:
permissions:
  contents: read
jobs:
  grade:
    runs-on: ubuntu-latest
    timeout-minutes: {timeout_minutes(budget)}
    steps:
    - name: Checkout
      uses: actions/checkout@v4
    - name: Set up Python
      uses: actions/setup-python@v5
      with:
        python-version: '{PYTHON}'
        cache: pip
    - name: Install the kit's packages
      run: python -m pip install -r requirements.txt
    - name: Grade {student_file}
      id: grade
      shell: bash
      run: |
{_block(grade_script(budget, student_file), 8)}    - name: The report, in the job summary
      if: always()
      shell: python
      run: |
{_block(SUMMARY_SCRIPT, 8)}    - name: The JSON, the report and the picture, as the run's artifact
      if: always()
      uses: actions/upload-artifact@v4
      with:
        name: grade
        path: |
          {JSON}
          {REPORT}
          {PLOT}
        if-no-files-found: warn
"""

def actions_into(folder: str, budget: float, student_file: str, kit_files: dict[str, bytes]) -> list[str]:
    """The workflow into a template repository, and the grader and requirements.txt where it lacks them; what
    was done, one line each."""
    root = Path(folder)
    path = root / WORKFLOW
    replaced = path.exists()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(workflow(budget, student_file), encoding="utf-8")
    done = [f"{'replaced' if replaced else 'wrote'} {WORKFLOW}: one grade of {student_file} per push (budget "
            f"{budget:g} s, job timeout {timeout_minutes(budget)} minutes), the report in the job summary, "
            f"{JSON}, {REPORT} and {PLOT} as the artifact 'grade', green only on full marks"]
    if (root / "grader").exists():
        done.append("kept the grader/ that is there (delete it and run this again for this kit's own)")
    else:
        for name, content in kit_files.items():
            target = root / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
        done.append("wrote grader/")
    if (root / "requirements.txt").exists():
        done.append("kept requirements.txt (the workflow installs it: it must name the kit's packages)")
    else:
        (root / "requirements.txt").write_bytes((KIT / "requirements.txt").read_bytes())
        done.append("wrote requirements.txt")
    if not (root / student_file).exists():
        done.append(f"note: there is no {student_file}, the file the workflow grades "
                    "(python -m grader handout --out DIR lays out the whole kit)")
    done.append("The grade is feedback, not proof: the student owns the repository, its workflow and its grader/. "
                "For grades that count, regrade their clones with your own secret --seed, or use Gradescope.")
    return done

def build_parser() -> argparse.ArgumentParser:
    """``python -m grader actions``'s flags (grader.cli lists them beside the other commands')."""
    parser = argparse.ArgumentParser(
        prog="python -m grader actions",
        description="A plain GitHub Actions workflow (.github/workflows/grade.yml) that grades the agent on every "
                    "push, written into a template repository: no classroom service needed.")
    parser.add_argument("--out", required=True, metavar="DIR", help="the template repository's folder")
    parser.add_argument("--budget", type=budget_seconds, default=DEFAULT_BUDGET,
                        help=f"training seconds for the solved check (default: {DEFAULT_BUDGET:g})")
    parser.add_argument("--file", default=STUDENT_FILE, help=f"the student's file it grades (default: {STUDENT_FILE})")
    return parser


def main(argv: list[str], out, err, kit_files: Callable[[], dict[str, bytes]]) -> int:
    """``python -m grader actions ...``; ``kit_files`` gives the grader's sources (grader.hosting.packaging's)."""
    parser = build_parser()
    try:
        arguments = parser.parse_args(argv[1:])
    except SystemExit as exit_request:
        return int(exit_request.code or 0)
    problem = budget_refusal(arguments.budget)
    if problem is None and arguments.out.endswith(".zip"):
        problem = "--out names the template repository's folder, not a .zip"
    elif problem is None and os.path.isfile(arguments.out):
        problem = f"--out {arguments.out} is a file: name the template repository's folder"
    elif problem is None and (not arguments.file.endswith((".py", ".ipynb")) or any(
            character in arguments.file for character in " \"'$`;&|<>")):
        problem = f"--file {arguments.file} must name a .py file or notebook (no spaces or shell characters)"
    if problem:
        print(f"python -m grader actions: error: {problem}", file=err)
        return 2
    for line in actions_into(arguments.out, arguments.budget, arguments.file, kit_files()):
        print(line, file=out)
    print(f"Commit and push {arguments.out}: every push then runs the grade (the repository's Actions tab).", file=out)
    return 0
