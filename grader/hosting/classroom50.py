"""Classroom 50, where GitHub Classroom's courses went: its autograder for the kit, and the template it grades.

``python -m grader classroom50 --classroom C --assignment SLUG --out DIR``
writes ``DIR/C/autograders/SLUG/``, the folder Classroom 50's teacher keeps in
their ``classroom50`` configuration repository: ``autograder.py``, the grader
beside it, the requirements it installs, its settings, the assignment's
``runtime.json`` and a short README with the ``gh teacher`` commands.

Classroom 50's contract (its wiki, Advanced-Autograding, and
``schemas/result-v1.schema.json``): the runner fetches that folder and runs
``python autograder.py`` with the student's checkout as the working directory
and ``CLASSROOM``, ``ASSIGNMENT``, ``SUBMISSION_TAG``, ``COMMIT_URL``,
``RELEASE_URL``, ``REVIEW_URL``, ``OWNER``, ``ASSIGNMENT_TYPE`` and the
``GITHUB_*`` variables in its environment; it must write ``./result.json``
(schema ``classroom50/result/v1``, every score a whole number) and may write
``./release-body.md``; exit 0 means it graded, anything else is an
infrastructure error. The grade job stops after 15 minutes, install and
publishing included. The folder is served publicly and the job runs in the
student's repository, so nothing in it is secret: the grade's seed is the
submission's commit (``grader.seed.from_commit``), which anyone can repeat.

``autograde`` is what ``autograder.py`` runs: this module imports only the
standard library at its top (a bare Python on the runner has nothing else
until ``install``), the grader's own modules inside the functions that need
them (``tests/unit/test_classroom50.py`` imports it with ``python -S``).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import importlib.metadata
import io
import json
import math
import os
import re
import shutil
import site
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Callable

from grader import seed as grader_seed  # the standard library only, as everything imported here first

KIT = Path(__file__).resolve().parents[2]
SCHEMA = "classroom50/result/v1"
RESULT_FILE = "result.json"
BODY_FILE = "release-body.md"
PLOT = "learning-curve.png"
"""Written into the checkout, where the assignment's ``release_assets`` attaches it to the submission's Release."""
STUDENT_FILE = "agent_template.py"
SETTINGS_FILE = "settings.json"
RUNTIME_FILE = "runtime.json"
RESERVED_WORKFLOW = ".github/workflows/autograde.yaml"
"""Classroom 50 writes this shim into each student's repository: a template must never contain it."""
SHORT_NAME = re.compile(r"^[a-z0-9][a-z0-9-]{1,38}$")
"""Classroom 50's rule for a classroom's short name and an assignment's slug."""
PYTHON = "3.11"
"""The runtime block's Python: the kit's TensorFlow has wheels for it, and the kit is measured and tested on it
(Classroom 50's default, 3.14, is newer than the kit supports)."""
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
DEFAULT_BUDGET = 360.0
"""The solved check's training budget: the report exists at most GRADE_MARGIN + 360 s = 8 minutes after the
grade starts, so the whole job ends within about 13 minutes even with a slow install."""
TEST_ONLY = frozenset({"pytest", "pyyaml", "jsonschema"})
"""Packages of requirements.txt that only the kit's own tests use: not installed to grade."""
INSTALL_VARIABLE = "KIT_INSTALL"
"""auto (the default): install unless the packages are there already; always; never."""
REPORT_LIMIT = 60_000
"""Characters of the grader's report kept in the release body (GitHub takes 125,000)."""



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


def requirement_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip() and not line.strip().startswith("#")]


def requirement_name(line: str) -> str:
    return re.split(r"[\s\[;<>=!~]", line, maxsplit=1)[0].lower()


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
from grader.hosting.classroom50 import autograde  # noqa: E402  (the standard library only, until the install)

if __name__ == "__main__":  # the grader's child processes import this file again (the spawn method)
    sys.exit(autograde(HERE))
'''


def gh_teacher_command(org: str, classroom: str, assignment: str, template: str, name: str) -> str:
    """The exact command that registers the assignment with its runtime block."""
    return (f'gh teacher assignment add {org} {classroom} {assignment} --name "{name}" --template {template} '
            f"--runtime {classroom}/autograders/{assignment}/{RUNTIME_FILE}")


def teacher_readme(org: str, classroom: str, assignment: str, template: str, name: str, budget: float,
                   student_file: str) -> str:
    folder = f"{classroom}/autograders/{assignment}"
    return f"""# {name}: Classroom 50's autograder for the CartPole kit

Written by `python -m grader classroom50`. This folder belongs in your `classroom50` configuration repository
at `{folder}/`; commit and push it there, and Classroom 50 publishes it with the rest of your classroom.

## Setting the assignment up

1. The template repository the students get: `python -m grader handout --out cartpole-template --classroom`,
   pushed to GitHub and marked as a template (Settings, General, Template repository). It holds the kit
   without the solution and never `{RESERVED_WORKFLOW}`, which Classroom 50 writes itself.
2. Register the assignment with its runtime (Python {PYTHON}: the kit's TensorFlow has wheels for it and the kit
   is tested on it; Classroom 50's default, Python 3.14, is newer than the kit supports):

   ```sh
   {gh_teacher_command(org, classroom, assignment, template, name)}
   ```

   (from the root of your `classroom50` repository; `{RUNTIME_FILE}` holds `{json.dumps(runtime_block())}`).
3. Attach the picture of each student's training to their submission's Release: in the web app's assignment
   settings, **Submission release files**: `{PLOT}` (the entry's `release_assets` in
   `{classroom}/assignments.json`: `["{PLOT}"]`). `gh teacher assignment add` has no flag for it and rewrites
   the whole entry when run again: set it again after that.

## What a submission gets

`autograder.py` installs the kit's packages (`requirements.txt` here: the kit's ranges), grades the student's
`{student_file}` with the grader in this folder (never the copy in the student's repository) and writes
`result.json` (one test per check, each with its message in `output`), `release-body.md` (the report the
student reads on the Release: each check's PASS or FAIL, points and message, the learning curve as a sparkline,
the next step, the grader's whole report) and `{PLOT}`. A file that cannot be imported, or no
`{student_file}`, is a result (0 points, and why); the script exits non-zero only when the grader itself
could not run (the install failed, say), which Classroom 50 shows as an error.

Points are whole numbers on Classroom 50: each check's points round down (the `solved` check at 92.4 % of 25
is 23.1, so 23; `train`'s half points are 5 of 10), and the total is the sum of the checks'. The grader's exact
points are kept in each test's `exact-score`.

## Time

The `solved` check trains for at most {budget:g} s, so the grader's report is complete at most
{grade_margin() + budget:g} s ({(grade_margin() + budget) / 60:.0f} minutes) after the grade starts, whatever the
submission does. Classroom 50's grade job stops after 15 minutes, including the install (Classroom 50's runner
keeps no pip cache: every grade downloads the packages, TensorFlow's wheel alone is 294 MB) and its own steps:
allowing {INSTALL_SECONDS / 60:g} minutes for the install and {OTHER_STEPS_SECONDS / 60:g} for those, the
largest budget that fits is {largest_budget():g} s (`python -m grader classroom50 --budget SECONDS` refuses a
larger one). On a self-hosted runner (`runs-on` in `{RUNTIME_FILE}`) pip's cache is kept between grades, and
where the packages are installed already (a self-hosted runner, or a `container` image with them) the install
is skipped.

## Nothing here is secret

Classroom 50 serves this folder publicly, and the grade runs in the student's own repository, where its log
is theirs to read, so it holds no secret. The grade's seed is the submission's commit (its short SHA read as a
hexadecimal number): the same commit always gets the same grade, two students' commits different episodes,
and the Release tells the student the command that repeats the grade on their machine. Their code also runs
in the same job as the grader, as the same user. A course whose grades must hold against a determined student
regrades with a secret seed where students cannot reach it: locally (`python -m grader` on a folder of their
clones, `gh teacher download` fetches them, with your own `--seed`), or on Gradescope
(`python -m grader bundle --seed YOUR-SECRET`).

## Trying it without Classroom 50

In a checkout of a student's repository: `KIT_INSTALL=never python path/to/{folder}/autograder.py`
(leave out `KIT_INSTALL=never` to let it install), then read `result.json` and `release-body.md`.
"""


def config_files(classroom: str, assignment: str, budget: float, student_file: str, kit_files: dict[str, bytes],
                 org: str = "ORG", template: str | None = None, name: str = "CartPole") -> dict[str, bytes | str]:
    """The files of DIR/C/autograders/SLUG/, by their path under DIR."""
    folder = f"{classroom}/autograders/{assignment}"
    settings = {"classroom": classroom, "assignment": assignment, "budget": budget, "file": student_file,
                "python": PYTHON, "plot": PLOT}
    files: dict[str, bytes | str] = {
        f"{folder}/autograder.py": AUTOGRADER_PY,
        f"{folder}/{SETTINGS_FILE}": json.dumps(settings, indent=2) + "\n",
        f"{folder}/requirements.txt": grading_requirements((KIT / "requirements.txt").read_text(encoding="utf-8")),
        f"{folder}/{RUNTIME_FILE}": json.dumps(runtime_block(), indent=2) + "\n",
        f"{folder}/README.md": teacher_readme(org, classroom, assignment, template or f"{org}/cartpole-template",
                                              name, budget, student_file),
    }
    files.update({f"{folder}/{path}": content for path, content in kit_files.items()})
    return files


def write_config(out: str, classroom: str, assignment: str, budget: float, student_file: str,
                 kit_files: dict[str, bytes], org: str, template: str | None, name: str) -> list[str]:
    """Write the folder under out (what an earlier run of this command wrote there is replaced); what was done."""
    folder = Path(out) / classroom / "autograders" / assignment
    entry = folder / "autograder.py"
    if entry.exists() and "python -m grader classroom50" not in entry.read_text(encoding="utf-8", errors="replace"):
        raise FileExistsError(f"{entry} is an autograder of your own: name another --out, or move it")
    replaced = entry.exists()
    for top in sorted({path.split("/", 1)[0] for path in kit_files}):  # the kit's packages, written afresh
        shutil.rmtree(folder / top, ignore_errors=True)
    for path, content in config_files(classroom, assignment, budget, student_file, kit_files, org, template,
                                      name).items():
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


# -- what autograder.py runs, on Classroom 50's runner ----------------------------------------------------------

class InstallFailed(Exception):
    pass


def _requirement_class():
    """packaging's Requirement (pip vendors it), or None where neither is importable."""
    for module in ("packaging.requirements", "pip._vendor.packaging.requirements"):
        try:
            return importlib.import_module(module).Requirement
        except ImportError:
            continue
    return None


def unmet_requirements(text: str) -> list[str]:
    """What of these requirements this Python lacks: missing, or outside its range (markers honoured)."""
    requirement = _requirement_class()
    unmet = []
    for line in requirement_lines(text):
        parsed = None
        if requirement is not None:
            try:
                parsed = requirement(line)
            except Exception:  # noqa: BLE001 - a line packaging cannot read: fall back to its name
                parsed = None
        if parsed is not None and parsed.marker is not None and not parsed.marker.evaluate():
            continue
        name = parsed.name if parsed is not None else requirement_name(line)
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            unmet.append(f"{name} is not installed")
            continue
        if parsed is not None and parsed.specifier and not parsed.specifier.contains(version, prereleases=True):
            unmet.append(f"{name} {version} is outside {parsed.specifier}")
    return unmet


def install_command(requirements: Path, python: str = sys.executable) -> list[str]:
    """pip, for this Python, installing the kit's ranges quietly, preferring wheels to building from source."""
    return [python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-warn-script-location",
            "--progress-bar", "off", "--prefer-binary", "-r", str(requirements)]


def install(here: Path, environ, out, run: Callable = subprocess.run) -> str:
    """The kit's packages for this Python, unless they are there already; what was done, or InstallFailed."""
    mode = (environ.get(INSTALL_VARIABLE) or "auto").strip().lower()
    requirements = here / "requirements.txt"
    if mode == "never":
        return f"{INSTALL_VARIABLE}=never: no install"
    if mode not in ("auto", "always"):
        raise InstallFailed(f"{INSTALL_VARIABLE} must be auto, always or never, not {mode!r}")
    if mode == "auto":
        unmet = unmet_requirements(requirements.read_text(encoding="utf-8"))
        if not unmet:
            return "the kit's packages are installed already: no install"
    start = time.monotonic()
    print("::group::Installing the kit's packages (pip install -r requirements.txt)", file=out, flush=True)
    try:
        try:
            out.flush()
            streams = {"stdout": out.fileno(), "stderr": out.fileno()}  # pip's output straight into the job's log
        except (AttributeError, OSError, ValueError):
            streams = {"capture_output": True, "text": True}
        completed = run(install_command(requirements), check=False, **streams)
        if getattr(completed, "stdout", None):
            out.write(completed.stdout + (completed.stderr or ""))
    finally:
        print("::endgroup::", file=out, flush=True)
    if completed.returncode != 0:
        version = f"{sys.version_info.major}.{sys.version_info.minor}"
        raise InstallFailed(f"pip could not install the kit's packages on Python {version} (exit code "
                            f"{completed.returncode}, see the log above): give the assignment the runtime block of "
                            f"{RUNTIME_FILE} (Python {PYTHON}), a Python the kit's TensorFlow has wheels for")
    importlib.invalidate_caches()
    user_site = site.getusersitepackages()
    if os.path.isdir(user_site) and user_site not in sys.path:  # pip fell back to --user
        site.addsitedir(user_site)
    return f"installed the kit's packages in {time.monotonic() - start:.0f} s"


def _git(cwd: Path, *arguments: str) -> str | None:
    try:
        completed = subprocess.run(["git", "-c", "safe.directory=*", "-C", str(cwd), *arguments],
                                   capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return completed.stdout.strip() if completed.returncode == 0 and completed.stdout.strip() else None


def _utc(moment: datetime.datetime) -> str:
    return moment.astimezone(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def identity(environ, settings: dict, cwd: Path) -> dict:
    """result.json's fields other than the scores, from Classroom 50's environment (with stand-ins when run
    elsewhere, so that a teacher can try it in any checkout)."""
    sha = (environ.get("GITHUB_SHA") or _git(cwd, "rev-parse", "HEAD") or "").strip()
    committed = _git(cwd, "log", "-1", "--format=%ct", sha or "HEAD")
    when = (datetime.datetime.fromtimestamp(int(committed), datetime.timezone.utc) if committed and committed.isdigit()
            else datetime.datetime.now(datetime.timezone.utc))
    server = environ.get("GITHUB_SERVER_URL") or "https://github.com"
    repository = environ.get("GITHUB_REPOSITORY") or ""
    submission = environ.get("SUBMISSION_TAG") or f"submit/local-{sha[:7] or 'unknown'}"
    commit = environ.get("COMMIT_URL") or (f"{server}/{repository}/commit/{sha}" if repository else
                                           f"commit {sha or 'unknown'}")
    release = environ.get("RELEASE_URL") or (f"{server}/{repository}/releases/tag/{submission}" if repository else
                                             f"release {submission}")
    kind = environ.get("ASSIGNMENT_TYPE") or "individual"
    return {
        "schema": SCHEMA,
        "classroom": environ.get("CLASSROOM") or settings["classroom"],
        "assignment": environ.get("ASSIGNMENT") or settings["assignment"],
        # owner and assignment_type: the runner stamps both anyway; given here so the file stands alone.
        "assignment_type": kind if kind in ("individual", "group", "team") else "individual",
        "owner": environ.get("OWNER") or environ.get("USERNAME") or environ.get("GITHUB_ACTOR") or "unknown",
        "submission": submission,
        "commit": commit,
        "release": release,
        "review": environ.get("REVIEW_URL") or commit,
        "datetime": _utc(when),  # the submission instant: the commit's committer date (the runner's rule)
        "graded_at": _utc(datetime.datetime.now(datetime.timezone.utc)),
        "sha": sha,
    }


def whole_points(score: float) -> int:
    """A check's points on Classroom 50, which takes whole numbers: rounded down (never more than earned)."""
    return max(0, int(math.floor(score + 1e-9)))


def bounded(text: str, limit: int) -> str:
    if len(text) <= limit:
        return text
    half = limit // 2
    return text[:half] + f"\n... ({len(text) - limit:,} characters left out) ...\n" + text[-half:]


def tests_of(results) -> list[dict]:
    """One test per check: its id, whole points, and the grader's message and exact points beside them."""
    tests = []
    for result in results:
        tests.append({"test-name": result.id, "passed": bool(result.passed), "score": whole_points(result.score),
                      "max-score": whole_points(result.max_score),
                      "output": bounded("\n".join([*result.lines, *result.details]), 4000),
                      "exact-score": round(float(result.score), 3)})
    return tests


def result_document(fields: dict, tests: list[dict]) -> dict:
    """result.json: Classroom 50's fields (no others at the top), the scores the sums of the tests'."""
    document = {key: value for key, value in fields.items() if key != "sha"}
    document["score"] = sum(test["score"] for test in tests)
    document["max-score"] = sum(test["max-score"] for test in tests)
    document["tests"] = tests
    return document


def _cell(text: str) -> str:
    text = " ".join(text.split())
    if len(text) > 200:
        cut = text.rfind(". ", 0, 200)
        text = text[:cut + 1] if cut > 60 else text[:197] + "..."
    return text.replace("|", "\\|")


def _fence(text: str) -> str:
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    return "`" * max(3, longest + 1)


def release_body(document: dict, results, report: str, seed: int | None, sha: str, student_file: str,
                 plotted: bool, shape: str | None, next_step: str, budget: float = DEFAULT_BUDGET) -> str:
    """release-body.md: what the student reads on the submission's Release."""
    lines = [f"## CartPole grade: {document['score']}/{document['max-score']}", "",
             f"`{student_file}`" + (f" at commit `{sha[:7]}`" if sha else "") + ", check by check:", "",
             "| check | result | points | what the grader says |", "|---|---|---|---|"]
    for result, test in zip(results, document["tests"]):
        said = result.first("problem") or result.first("hint")  # what went wrong, not a note beside it
        message = said.line if said is not None else ""
        lines.append(f"| `{result.id}` | {'PASS' if result.passed else 'FAIL'} | {test['score']}/{test['max-score']} "
                     f"| {_cell(message)} |")
    lines.append("")
    if any(not float(test["exact-score"]).is_integer() for test in document["tests"]):
        lines += ["Points are whole numbers here: a check's partial points round down (the grader's own are in "
                  "its report below).", ""]
    if shape:
        lines += [f"**Your training**, as the `solved` check saw it: {shape.replace('|', '')}", ""]
    else:
        lines += ["**Your training**: the `solved` check did not train this agent, so there is no learning curve.",
                  ""]
    if plotted:
        lines += [f"The picture of it is attached to this Release: `{PLOT}`.", ""]
    lines += [f"**{next_step}**", ""]
    if seed is not None:
        lines += [f"Graded with seed {seed}, this commit's short SHA read as a hexadecimal number: nothing in "
                  "this grade is secret, so the same command on your machine gives the same report:", "",
                  f"    python -m grader --seed {seed} --budget {budget:g} {student_file}", ""]
    report = bounded(report.rstrip(), REPORT_LIMIT)
    fence = _fence(report)
    lines += ["<details><summary>The grader's whole report</summary>", "", fence + "text", report, fence, "",
              "</details>", ""]
    return "\n".join(lines)


def problem_results(problem: str):
    """Every check at 0 with why, when there is nothing to grade (no such file)."""
    from grader import registry
    from grader.check import Result

    return [Result(check.id, check.points, lines=[problem]) for check in registry.CHECKS]


def told_next_step(report: str) -> str | None:
    """The report's own last line, "Next step: ...", unwrapped (the report wraps it at 100 columns)."""
    lines = report.rstrip().splitlines()
    starts = [number for number, line in enumerate(lines) if line.startswith("Next step:")]
    if not starts:
        return None
    block = [lines[starts[-1]]]
    for line in lines[starts[-1] + 1:]:
        if not line.startswith("  "):
            break
        block.append(line.strip())
    return " ".join(block)


class _Tee:
    """The report to the job's log as it is printed, and kept for the release body."""

    encoding = "utf-8"

    def __init__(self, stream):
        self.stream = stream
        self.kept = io.StringIO()

    def write(self, text: str) -> int:
        self.kept.write(text)
        try:
            self.stream.write(text)
        except UnicodeEncodeError:
            self.stream.write(text.encode("ascii", "replace").decode("ascii"))
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


def grade_checkout(cwd: Path, settings: dict, environ, out) -> tuple[dict, str]:
    """Grade the checkout's file: (result.json's document, release-body.md's text); writes the picture."""
    from grader import engine, plots, registry
    from grader.checks.training import training_shape
    from grader.report import next_step

    fields = identity(environ, settings, cwd)
    sha = fields["sha"]
    seed = grader_seed.from_commit(sha)
    student_file = settings.get("file", STUDENT_FILE)
    path = cwd / student_file
    tee = _Tee(out)
    plot_path = cwd / settings.get("plot", PLOT)
    if plot_path.exists():
        plot_path.unlink()  # only this grade's picture goes to the Release
    if not path.is_file():
        found = sorted(p.name for p in cwd.iterdir() if p.suffix in (".py", ".ipynb")) if cwd.is_dir() else []
        listed = ", ".join(found) or "no .py or .ipynb file"
        problem = (f"There is no {student_file} in your repository (found: {listed}): the grader grades "
                   f"{student_file}; put your agent there.")
        print(problem, file=tee)
        results = problem_results(problem)
        shape, plotted = None, False
    else:
        if seed is None:
            print(f"No commit SHA (GITHUB_SHA, or git in {cwd}): graded with the grader's default seed "
                  f"{grader_seed.DEFAULT_SEED}.", file=out)
        results, _elapsed = engine.grade(str(path), registry.CHECKS, seed if seed is not None else grader_seed.DEFAULT_SEED,
                                         float(settings.get("budget", DEFAULT_BUDGET)), False, out=tee)
        try:
            plotted = plots.plot_training_of(results, str(plot_path), student_file) is not None
        except Exception as error:  # noqa: BLE001 - the picture is extra: its failure costs the grade nothing
            print(f"::warning::the learning curve could not be drawn ({type(error).__name__}: {error})", file=out)
            plotted = False
        curve = next((r.facts.get("curve") for r in results if r.facts.get("curve")), None)
        shape = training_shape(curve).text if curve else None
    document = result_document(fields, tests_of(results))
    report = tee.kept.getvalue()
    body = release_body(document, results, report, seed, sha, student_file, plotted, shape,
                        told_next_step(report) or next_step(results), float(settings.get("budget", DEFAULT_BUDGET)))
    return document, body


def autograde(here: Path, environ=None, cwd: Path | None = None, out=None) -> int:
    """What autograder.py runs: install, grade, write result.json and release-body.md. 0 when it graded,
    1 when the grader itself could not run."""
    environ = os.environ if environ is None else environ
    cwd = Path.cwd() if cwd is None else Path(cwd)
    out = out or sys.stdout
    try:
        settings = json.loads((here / SETTINGS_FILE).read_text(encoding="utf-8"))
        running = f"{sys.version_info.major}.{sys.version_info.minor}"
        if running != settings.get("python", PYTHON):
            print(f"::warning::this runs on Python {running}; the assignment's runtime block ({RUNTIME_FILE}) pins "
                  f"Python {settings.get('python', PYTHON)}", file=out, flush=True)
        print(f"autograder: {install(here, environ, out)}", file=out, flush=True)
        document, body = grade_checkout(cwd, settings, environ, out)
        from grader.report import write_text  # installed now: no symbolic link planted there is followed

        write_text(str(cwd / BODY_FILE), body)
        write_text(str(cwd / RESULT_FILE), json.dumps(document, indent=2) + "\n")
        print(f"autograder: wrote {RESULT_FILE} ({document['score']}/{document['max-score']}) and {BODY_FILE}",
              file=out, flush=True)
        return 0
    except InstallFailed as error:
        print(f"::error::{error}", file=out, flush=True)
        return 1
    except Exception:  # noqa: BLE001 - the grader's own failure: an infrastructure error, told as one
        print("::error::the grader could not run (an error of the grader's own, not of the submission):\n"
              + traceback.format_exc(), file=out, flush=True)
        return 1


# -- python -m grader classroom50 --------------------------------------------------------------------------------

def _short_name(text: str) -> str:
    if not SHORT_NAME.match(text):
        raise argparse.ArgumentTypeError("must be 2-39 lowercase letters, digits or hyphens, starting with a "
                                         "letter or digit (Classroom 50's rule)")
    return text


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("must be a positive number of seconds")
    return value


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
    parser.add_argument("--budget", type=_positive, default=DEFAULT_BUDGET,
                        help=f"training seconds for the solved check (default: {DEFAULT_BUDGET:g}; at most "
                             f"{largest_budget():g}, for Classroom 50's 15-minute job)")
    parser.add_argument("--file", default=STUDENT_FILE, help=f"the student's file it grades (default: {STUDENT_FILE})")
    parser.add_argument("--org", default="ORG", help="your GitHub organisation, for the README's gh teacher command")
    parser.add_argument("--template", default=None, metavar="OWNER/REPO",
                        help="the assignment's template repository (default: ORG/cartpole-template)")
    parser.add_argument("--name", default="CartPole", help="the assignment's display name (default: CartPole)")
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
    if problem:
        print(f"python -m grader classroom50: error: {problem}", file=err)
        return 2
    try:
        lines = write_config(arguments.out, arguments.classroom, arguments.assignment, arguments.budget,
                             arguments.file, kit_files(), arguments.org, arguments.template, arguments.name)
    except FileExistsError as error:
        print(f"python -m grader classroom50: error: {error}", file=err)
        return 2
    for line in lines:
        print(line, file=out)
    return 0
