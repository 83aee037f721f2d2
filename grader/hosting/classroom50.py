"""Classroom 50, where GitHub Classroom's courses went: its autograder for the kit, and the template it grades.

``python -m grader classroom50 --classroom C --assignment SLUG --out DIR``
writes ``DIR/C/autograders/SLUG/``, the folder Classroom 50's teacher keeps in
their ``classroom50`` configuration repository: ``autograder.py``, the grader
beside it, the requirements it installs, its settings, the assignment's
``runtime.json`` and a short README with the ``gh teacher`` commands (filled in
from ``templates/classroom50-README.md``, shipped beside this module).

What ``autograder.py`` runs on Classroom 50's runner (the install, the grade,
``result.json`` and ``release-body.md``), and Classroom 50's contract for it, is
``grader.hosting.classroom50_runner``: ``autograder.py`` imports that module
first, on a Python that has only the standard library until the install.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import string
from pathlib import Path
from typing import Callable

from grader.hosting.classroom50_runner import (DEFAULT_BUDGET, LEADERBOARD_FILE, PLOT, PYTHON, RUNTIME_FILE,
                                               SETTINGS_FILE,
                                               STUDENT_FILE, requirement_lines, requirement_name)
from kitcore.arguments import positive

KIT = Path(__file__).resolve().parents[2]
README_TEMPLATE = Path(__file__).resolve().parent / "templates" / "classroom50-README.md"
"""The teacher's README, with ``string.Template`` fields (``${name}``) that ``teacher_readme`` fills; shipped
wherever the grader is (grader.hosting.packaging's ``grader_files``)."""
RESERVED_WORKFLOW = ".github/workflows/autograde.yaml"
"""Classroom 50 writes this shim into each student's repository: a template must never contain it."""
SHORT_NAME = re.compile(r"^[a-z0-9][a-z0-9-]{1,38}$")
"""Classroom 50's rule for a classroom's short name and an assignment's slug."""
JOB_SECONDS = 15 * 60
"""Classroom 50's grade job stops after 15 minutes: runtime setup, the install, the grade and publishing."""
INSTALL_SECONDS = 180.0
"""Allowed for pip to download and install the kit's packages (no pip cache on Classroom 50's hosted runner;
about 30-70 s here, TensorFlow's wheel alone is 294 MB)."""
OTHER_STEPS_SECONDS = 120.0
"""Classroom 50's own steps in the grade job: checkout, setup-python, fetching the runner and this folder,
the commit status and the Release."""
START_SECONDS = 30.0
"""Python and the grader starting, before the grade's own clock starts."""
TEST_ONLY = frozenset({"pytest", "pytest-xdist", "pyyaml", "jsonschema"})
"""Packages of requirements.txt that only the kit's own tests use: not installed to grade."""


# -- what the teacher puts in the classroom50 repository ---------------------------------------------------------

def grade_margin() -> float:
    """The grader's seconds beyond the training budget by which a grade's report exists (grader.check's)."""
    from grader.check import GRADE_MARGIN

    return GRADE_MARGIN


def largest_budget() -> float:
    """The longest training budget whose grade still fits Classroom 50's 15-minute job."""
    return JOB_SECONDS - INSTALL_SECONDS - OTHER_STEPS_SECONDS - START_SECONDS - grade_margin()


def budget_refusal(budget: float) -> str | None:
    """Why a grade with this budget would not fit the job, or None."""
    if budget > largest_budget():
        minutes = (grade_margin() + budget) / 60
        return (f"a budget of {budget:g} s makes the grade last up to {minutes:.1f} minutes, and "
                f"with the install and Classroom 50's own steps the grade job would pass its 15 minutes: give at "
                f"most {largest_budget():g} s")
    return None


def grading_requirements(text: str) -> str:
    """requirements.txt as the autograder installs it: the kit's ranges, without what only its tests use."""
    kept = [line for line in requirement_lines(text) if requirement_name(line) not in TEST_ONLY]
    return ("# The kit's packages (its requirements.txt's ranges), as the autograder installs them to grade;\n"
            "# what only the kit's own tests use is left out.\n" + "\n".join(kept) + "\n")


def runtime_block() -> dict:
    """The assignment's runtime: ubuntu-latest, with a Python the kit's TensorFlow has wheels for."""
    return {"runs-on": "ubuntu-latest", "python": PYTHON}


AUTOGRADER_PY = '''"""Classroom 50's autograder for the CartPole kit, written by `python -m grader classroom50`.

Classroom 50 runs it as `python autograder.py` in the student's checkout. It installs the kit's packages
(requirements.txt beside it; KIT_INSTALL=never skips that, and by default it is skipped when they are
installed already), grades the student's file with the grader beside it (this folder's grader/, never the
checkout's own) and writes result.json, release-body.md and learning-curve.png. Exit 0: graded (the score is
in result.json); anything else: the grader itself could not run. Nothing here is secret: see README.md.
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # this folder's grader, whatever the student's checkout holds
from grader.hosting.classroom50_runner import autograde  # noqa: E402  (the standard library only, until the install)

if __name__ == "__main__":  # the grader's child processes import this file again (the spawn method)
    sys.exit(autograde(HERE))
'''


def gh_teacher_command(org: str, classroom: str, assignment: str, template: str, name: str) -> str:
    """The exact command that registers the assignment with its runtime block."""
    return (f'gh teacher assignment add {org} {classroom} {assignment} --name "{name}" --template {template} '
            f"--runtime {classroom}/autograders/{assignment}/{RUNTIME_FILE}")


def teacher_readme(org: str, classroom: str, assignment: str, template: str, name: str, budget: float,
                   student_file: str) -> str:
    """The folder's README.md: ``README_TEMPLATE`` with this assignment's names, commands and times."""
    fields = {
        "name": name, "folder": f"{classroom}/autograders/{assignment}", "classroom": classroom,
        "student_file": student_file, "reserved_workflow": RESERVED_WORKFLOW, "python": PYTHON, "plot": PLOT,
        "runtime_file": RUNTIME_FILE, "runtime_json": json.dumps(runtime_block()),
        "gh_teacher_command": gh_teacher_command(org, classroom, assignment, template, name),
        "budget": f"{budget:g}", "report_seconds": f"{grade_margin() + budget:g}",
        "report_minutes": f"{(grade_margin() + budget) / 60:.0f}", "largest_budget": f"{largest_budget():g}",
        "install_minutes": f"{INSTALL_SECONDS / 60:g}", "other_steps_minutes": f"{OTHER_STEPS_SECONDS / 60:g}",
    }
    return string.Template(README_TEMPLATE.read_text(encoding="utf-8")).substitute(fields)


def config_files(classroom: str, assignment: str, budget: float, student_file: str, kit_files: dict[str, bytes],
                 org: str = "ORG", template: str | None = None, name: str = "CartPole",
                 standings: dict | None = None) -> dict[str, bytes | str]:
    """The files of DIR/C/autograders/SLUG/, by their path under DIR. ``standings``: the class's leaderboard
    values (a batch's PATH-leaderboard.json, no names), shipped as LEADERBOARD_FILE so that each Release says where
    the student's run stands."""
    folder = f"{classroom}/autograders/{assignment}"
    settings = {"classroom": classroom, "assignment": assignment, "budget": budget, "file": student_file,
                "python": PYTHON, "plot": PLOT, **({"leaderboard": LEADERBOARD_FILE} if standings else {})}
    files: dict[str, bytes | str] = {
        f"{folder}/autograder.py": AUTOGRADER_PY,
        f"{folder}/{SETTINGS_FILE}": json.dumps(settings, indent=2) + "\n",
        f"{folder}/requirements.txt": grading_requirements((KIT / "requirements.txt").read_text(encoding="utf-8")),
        f"{folder}/{RUNTIME_FILE}": json.dumps(runtime_block(), indent=2) + "\n",
        f"{folder}/README.md": teacher_readme(org, classroom, assignment, template or f"{org}/cartpole-template",
                                              name, budget, student_file),
    }
    if standings:
        files[f"{folder}/{LEADERBOARD_FILE}"] = json.dumps(standings, indent=2) + "\n"
    files.update({f"{folder}/{path}": content for path, content in kit_files.items()})
    return files


def read_standings(path: str) -> dict:
    """A batch's PATH-leaderboard.json (grader.hosting.leaderboard.class_values); ValueError, in one line, when
    it is not one."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ValueError(f"--leaderboard {path}: cannot be read as JSON ({error})") from None
    if not isinstance(data, dict) or data.get("schema") != "cartpole-kit/leaderboard/v1":
        raise ValueError(f"--leaderboard {path} is not a class's leaderboard values: write one with python -m "
                         "grader CLASS/ --report PATH.md --leaderboard (PATH-leaderboard.json)")
    return data


def write_config(out: str, classroom: str, assignment: str, budget: float, student_file: str,
                 kit_files: dict[str, bytes], org: str, template: str | None, name: str,
                 standings: dict | None = None) -> list[str]:
    """Write the folder under out (what an earlier run of this command wrote there is replaced); what was done."""
    folder = Path(out) / classroom / "autograders" / assignment
    entry = folder / "autograder.py"
    if entry.exists() and "python -m grader classroom50" not in entry.read_text(encoding="utf-8", errors="replace"):
        raise FileExistsError(f"{entry} is an autograder of your own: name another --out, or move it")
    replaced = entry.exists()
    for top in sorted({path.split("/", 1)[0] for path in kit_files}):  # the kit's packages, written afresh
        shutil.rmtree(folder / top, ignore_errors=True)
    for path, content in config_files(classroom, assignment, budget, student_file, kit_files, org, template,
                                      name, standings).items():
        target = Path(out) / path
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, str):
            target.write_text(content, encoding="utf-8")
        else:
            target.write_bytes(content)
    return [f"{'Replaced' if replaced else 'Wrote'} {folder}/: autograder.py, the grader, requirements.txt, "
            f"{SETTINGS_FILE} (budget {budget:g} s, grades {student_file}), {RUNTIME_FILE} (Python {PYTHON}) and "
            "README.md.",
            f"The grade's report is complete at most {grade_margin() + budget:g} s after it starts; with the install "
            f"and Classroom 50's steps the job fits its 15 minutes (the largest budget that fits: "
            f"{largest_budget():g} s).",
            "Nothing in it is secret: each submission is graded with its commit's seed (public, repeatable). For "
            "grades that must hold against a determined student, regrade locally or on Gradescope with a secret "
            "seed (see its README.md).",
            f"Commit and push it in your classroom50 repository, then register the assignment (from that "
            f"repository's root) and set its Submission release files to {PLOT}:",
            "  " + gh_teacher_command(org, classroom, assignment, template or f"{org}/cartpole-template", name)]


# -- the template repository (python -m grader handout --classroom) ----------------------------------------------

def check_template(files: dict) -> None:
    """A Classroom 50 template never holds the workflow Classroom 50 writes, nor GitHub Classroom's."""
    for reserved in (RESERVED_WORKFLOW, ".github/workflows/classroom.yml"):
        if reserved in files:
            raise RuntimeError(f"{reserved} must not be in a Classroom 50 template repository")


# -- python -m grader classroom50 --------------------------------------------------------------------------------

def _short_name(text: str) -> str:
    if not SHORT_NAME.match(text):
        raise argparse.ArgumentTypeError("must be 2-39 lowercase letters, digits or hyphens, starting with a "
                                         "letter or digit (Classroom 50's rule)")
    return text


budget_seconds = positive(float, "a positive number of seconds", finite=False, refuse_unreadable=True)
"""A budget: more than 0 seconds (each command's budget_refusal says when it is too long for its job)."""


def build_parser() -> argparse.ArgumentParser:
    """``python -m grader classroom50``'s flags (grader.cli lists them beside the other commands')."""
    parser = argparse.ArgumentParser(
        prog="python -m grader classroom50",
        description="Classroom 50's autograder for the kit: writes DIR/CLASSROOM/autograders/SLUG/ for your "
                    "classroom50 configuration repository (autograder.py, the grader, its requirements and "
                    "settings, the assignment's runtime block and a README with the gh teacher commands).")
    parser.add_argument("--classroom", required=True, type=_short_name, help="the classroom's short name")
    parser.add_argument("--assignment", required=True, type=_short_name, metavar="SLUG", help="the assignment's slug")
    parser.add_argument("--out", required=True, metavar="DIR", help="your classroom50 repository (or any folder)")
    parser.add_argument("--budget", type=budget_seconds, default=DEFAULT_BUDGET,
                        help=f"training seconds for the solved check (default: {DEFAULT_BUDGET:g}; at most "
                             f"{largest_budget():g}, for Classroom 50's 15-minute job)")
    parser.add_argument("--file", default=STUDENT_FILE, help=f"the student's file it grades (default: {STUDENT_FILE})")
    parser.add_argument("--org", default="ORG", help="your GitHub organisation, for the README's gh teacher command")
    parser.add_argument("--template", default=None, metavar="OWNER/REPO",
                        help="the assignment's template repository (default: ORG/cartpole-template)")
    parser.add_argument("--name", default="CartPole", help="the assignment's display name (default: CartPole)")
    parser.add_argument("--leaderboard", metavar="PATH.json", default=None,
                        help="the class's leaderboard values (PATH-leaderboard.json of a batch's --report with "
                             "--leaderboard; no names): each Release then says where the student's run stands "
                             "(default: none)")
    return parser


def main(argv: list[str], out, err, kit_files: Callable[[], dict[str, bytes]]) -> int:
    """``python -m grader classroom50 ...``; ``kit_files`` gives the grader's sources (grader.hosting.packaging's)."""
    parser = build_parser()
    try:
        arguments = parser.parse_args(argv[1:])
    except SystemExit as exit_request:
        return int(exit_request.code or 0)
    problem = budget_refusal(arguments.budget)
    if problem is None and os.path.isfile(arguments.out):
        problem = f"--out {arguments.out} is a file: name your classroom50 repository's folder"
    parts = arguments.file.replace("\\", "/").split("/")
    if problem is None and (not arguments.file.endswith((".py", ".ipynb")) or arguments.file.startswith("/")
                            or ".." in parts):
        problem = f"--file {arguments.file} must name a .py file or a notebook in the student's repository"
    standings = None
    if problem is None and arguments.leaderboard:
        try:
            standings = read_standings(arguments.leaderboard)
        except ValueError as error:
            problem = str(error)
    if problem:
        print(f"python -m grader classroom50: error: {problem}", file=err)
        return 2
    try:
        lines = write_config(arguments.out, arguments.classroom, arguments.assignment, arguments.budget,
                             arguments.file, kit_files(), arguments.org, arguments.template, arguments.name,
                             standings)
    except FileExistsError as error:
        print(f"python -m grader classroom50: error: {error}", file=err)
        return 2
    for line in lines:
        print(line, file=out)
    return 0
