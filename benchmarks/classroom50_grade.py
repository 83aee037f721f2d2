"""The whole Classroom 50 grade, timed from a fresh virtual environment, as its grade job runs it.

    python benchmarks/classroom50_grade.py                 # the solution and the template, each in a new venv
    python benchmarks/classroom50_grade.py --no-cache-dir  # pip downloads every wheel, as on a hosted runner

Classroom 50's grade job sets up a bare Python (setup-python, no pip cache),
fetches the teacher's folder and runs ``python autograder.py`` in the student's
checkout; the job stops after 15 minutes. Here: ``python -m grader
classroom50`` writes the folder (the default budget), ``handout --classroom``
lays out the checkout (the solution, or the untouched template, as
``agent_template.py``, committed with git), and autograder.py runs with a
new virtual environment's Python, so it installs the kit's packages itself,
then grades. The install and the grade are timed apart (the install's time
from the autograder's own log line).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def lay_out(scratch: Path, student_file: Path, name: str) -> tuple[Path, Path]:
    """The teacher's folder (as the runner extracts it) and a committed checkout with student_file in it."""
    config = scratch / f"classroom50-{name}"
    for command in (["classroom50", "--classroom", "cartpole-class", "--assignment", "cartpole", "--out",
                     str(config)], ["handout", "--out", str(scratch / f"checkout-{name}"), "--classroom"]):
        completed = subprocess.run([sys.executable, "-m", "grader", *command], cwd=ROOT, capture_output=True,
                                   text=True)
        if completed.returncode != 0:
            raise RuntimeError(completed.stdout + completed.stderr)
    checkout = scratch / f"checkout-{name}"
    shutil.copy(student_file, checkout / "agent_template.py")
    for command in (["init", "-q", "-b", "main"], ["add", "."],
                    ["-c", "user.name=student", "-c", "user.email=student@example.org", "commit", "-q", "-m", "work"]):
        subprocess.run(["git", *command], cwd=checkout, check=True)
    return config / "cartpole-class" / "autograders" / "cartpole", checkout


def grade(folder: Path, checkout: Path, python: Path, no_cache: bool) -> dict:
    sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=checkout, capture_output=True, text=True).stdout.strip()
    environment = {"PATH": str(python.parent) + os.pathsep + os.environ.get("PATH", ""),
                   "HOME": os.environ.get("HOME", "/tmp"), "CLASSROOM": "cartpole-class", "ASSIGNMENT": "cartpole",
                   "SUBMISSION_TAG": f"submit/2026-12-15T10-00-00Z-{sha[:7]}", "OWNER": "student",
                   "ASSIGNMENT_TYPE": "individual", "GITHUB_SHA": sha, "GITHUB_ACTIONS": "true"}
    if no_cache:
        environment["PIP_NO_CACHE_DIR"] = "1"
    start = time.monotonic()
    completed = subprocess.run([str(python), str(folder / "autograder.py")], cwd=checkout, env=environment,
                               capture_output=True, text=True, timeout=1800)
    seconds = time.monotonic() - start
    installed = re.search(r"installed the kit's packages in (\d+) s", completed.stdout)
    result = json.loads((checkout / "result.json").read_text()) if (checkout / "result.json").exists() else {}
    return {"code": completed.returncode, "seconds": seconds,
            "install": float(installed.group(1)) if installed else 0.0, "score": result.get("score"),
            "log": completed.stdout + completed.stderr}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-cache-dir", action="store_true", help="pip downloads every wheel (a hosted runner)")
    arguments = parser.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        for name, student_file in (("the solution", ROOT / "agent_solution.py"),
                                   ("the untouched template", ROOT / "agent_template.py")):
            key = name.split()[-1]
            folder, checkout = lay_out(scratch, student_file, key)
            venv = scratch / f"venv-{key}"
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            outcome = grade(folder, checkout, venv / "bin" / "python", arguments.no_cache_dir)
            if outcome["code"] != 0:
                print(outcome["log"][-3000:])
            rows.append((name, outcome))
            print(f"{name}: exit {outcome['code']}, score {outcome['score']}, whole run {outcome['seconds']:.0f} s "
                  f"(install {outcome['install']:.0f} s, grade {outcome['seconds'] - outcome['install']:.0f} s), "
                  f"load {os.getloadavg()[0]:.2f}", flush=True)
    print("\n| submission | install (fresh venv) | grade | whole autograder.py | score | exit |")
    print("|---|---|---|---|---|---|")
    for name, outcome in rows:
        print(f"| {name} | {outcome['install']:.0f} s | {outcome['seconds'] - outcome['install']:.0f} s | "
              f"{outcome['seconds']:.0f} s | {outcome['score']} | {outcome['code']} |")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
