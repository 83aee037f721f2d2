"""What ``autograder.py`` runs on Classroom 50's runner: install the kit's packages, grade the student's checkout,
write ``result.json`` and ``release-body.md``. ``grader.hosting.classroom50`` writes the folder it runs from.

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

import datetime
import importlib
import importlib.metadata
import io
import json
import math
import os
import re
import site
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Callable

from grader import seed as grader_seed  # the standard library only, as everything imported here first
from grader.markup import fence_for, markdown_cell, markdown_code, markdown_text  # likewise

SCHEMA = "classroom50/result/v1"
RESULT_FILE = "result.json"
BODY_FILE = "release-body.md"
PLOT = "learning-curve.png"
"""Written into the checkout, where the assignment's ``release_assets`` attaches it to the submission's Release."""
STUDENT_FILE = "agent_template.py"
SETTINGS_FILE = "settings.json"
LEADERBOARD_FILE = "leaderboard.json"
"""The class's leaderboard values, no names (grader.hosting.leaderboard.class_values), where the teacher gave them:
each Release then says where the student's run stands among the class's."""
RUNTIME_FILE = "runtime.json"
PYTHON = "3.11"
"""The runtime block's Python: the kit's TensorFlow has wheels for it, and the kit is measured and tested on it
(Classroom 50's default, 3.14, is newer than the kit supports)."""
DEFAULT_BUDGET = 360.0
"""The solved check's training budget: the report exists at most GRADE_MARGIN + 360 s = 8 minutes after the
grade starts, so the whole job ends within about 13 minutes even with a slow install."""
INSTALL_VARIABLE = "KIT_INSTALL"
"""auto (the default): install unless the packages are there already; always; never."""
REPORT_LIMIT = 60_000
"""Characters of the grader's report kept in the release body (GitHub takes 125,000)."""


def requirement_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip() and not line.strip().startswith("#")]


def requirement_name(line: str) -> str:
    return re.split(r"[\s\[;<>=!~]", line, maxsplit=1)[0].lower()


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
    """A message in the table: shortened (whole sentences where they fit), then escaped (grader.markup): the
    student's words in it are shown, never rendered."""
    text = " ".join(text.split())
    if len(text) > 200:
        cut = text.rfind(". ", 0, 200)
        text = text[:cut + 1] if cut > 60 else text[:197] + "..."
    return markdown_cell(text)


def _fence(text: str) -> str:
    return fence_for(text, 3)


def release_body(document: dict, results, report: str, seed: int | None, sha: str, student_file: str,
                 plotted: bool, shape: str | None, next_step: str, budget: float = DEFAULT_BUDGET,
                 standing: list[str] | None = None) -> str:
    """release-body.md: what the student reads on the submission's Release; ``standing``: where the run stands
    among the class's (leaderboard.standing), where the teacher shipped the class's values."""
    lines = [f"## CartPole grade: {document['score']}/{document['max-score']}", "",
             markdown_code(student_file) + (f" at commit {markdown_code(sha[:7])}" if sha else "")
             + ", check by check:", "",
             "| check | result | points | what the grader says |", "|---|---|---|---|"]
    for result, test in zip(results, document["tests"]):
        said = result.first("problem") or result.first("hint")  # what went wrong, not a note beside it
        message = said.line if said is not None else ""
        lines.append(f"| {markdown_code(result.id, table=True)} | {'PASS' if result.passed else 'FAIL'} | "
                     f"{test['score']}/{test['max-score']} "
                     f"| {_cell(message)} |")
    lines.append("")
    if any(not float(test["exact-score"]).is_integer() for test in document["tests"]):
        lines += ["Points are whole numbers here: a check's partial points round down (the grader's own are in "
                  "its report below).", ""]
    if shape:
        lines += [f"**Your training**, as the `solved` check saw it: {markdown_text(shape)}", ""]
    else:
        lines += ["**Your training**: the `solved` check did not train this agent, so there is no learning curve.",
                  ""]
    if plotted:
        lines += [f"The picture of it is attached to this Release: `{PLOT}`.", ""]
    if standing:
        lines += ["**Where you stand** among the class's graded runs (anonymous, the same training for everyone): "
                  + "; ".join(markdown_text(line) for line in standing) + ".", ""]
    lines += [f"**{markdown_text(next_step)}**", ""]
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
                        told_next_step(report) or next_step(results), float(settings.get("budget", DEFAULT_BUDGET)),
                        standing_of(results, settings.get("leaderboard_values")))
    return document, body


def class_values(here: Path, settings: dict) -> dict | None:
    """The class's leaderboard values shipped beside autograder.py (LEADERBOARD_FILE), or None: none shipped, or
    not readable (then the Release has no standing, and the grade is the same)."""
    try:
        return json.loads((here / settings["leaderboard"]).read_text(encoding="utf-8")) if settings.get(
            "leaderboard") else None
    except (OSError, ValueError, TypeError):
        return None


def standing_of(results, values: dict | None) -> list[str] | None:
    """Where this run stands among the class's leaderboard values (None without them); never raises: the standing
    is extra, and costs the grade nothing."""
    if not values:
        return None
    try:
        from grader.hosting import designs, leaderboard

        return leaderboard.standing(designs.read(results), values, own_included=False)
    except Exception:  # noqa: BLE001 - a standing not computed is left out
        return None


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
        settings["leaderboard_values"] = class_values(here, settings)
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
