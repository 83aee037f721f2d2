"""Grading a whole class: many submissions side by side, a CSV, one results.json each.

Each submission gets its own child process (see :mod:`grader.sandbox.runner`), so a
broken, hanging or memory-hungry one costs only its own time limits; this
module only schedules them, ``jobs`` at a time, and writes what they earned
as soon as each is done, so an interrupted batch keeps every finished result.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import io
import json
import linecache
import os
import re
import sys
import threading
import time
import traceback
from pathlib import Path

from grader import engine, plots
from grader.hosting import class_report, designs, leaderboard, lms
from grader.sandbox import runner as sandbox
from grader.check import Result
from grader.messages import Messages, Said
from grader.report import CannotWrite, gradescope, write_json, write_text
from grader.seed import GraderSeed, as_grader_seed

CANDIDATE_SUFFIXES = (".py", ".ipynb")
PREFERRED_NAME = "agent_template.py"

BATCH = Messages(
    "batch",
    no_file="no .py or .ipynb file in {folder}/",
    several_files="{count} candidate files in {folder}/ ({names}) and no {preferred}: not guessed, rename the one "
                  "to grade",
    grader_failed="the grader failed on this submission {stage} ({type}: {message}); please tell your lecturer",
    review_failed="the review of this file failed ({why}): its points stand; read the file",
)
"""Why a submission of a class could not be graded at all."""
STAGES = {"import": "at its import", "checks": "in its checks", "report": "writing its results",
          "batch": "in the batch"}
"""Where a grade failed, in the words of its problem line."""


@dataclasses.dataclass
class Submission:
    name: str
    path: str | None
    problem: Said | None = None
    file_stem: str = ""
    """What its results.json and report are called: from the name, and unique (also where case does not count)."""
    folder: str | None = None
    """The student's folder, where the submission is one (what it may read; a link out of it is a finding)."""


def safe_name(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name, flags=re.UNICODE).strip("_") or "submission"


def find_submissions(paths: list[str]) -> list[Submission]:
    """Files as given; a folder's files, and its sub-folders (one student each)."""
    submissions: list[Submission] = []
    for path in paths:
        if os.path.isfile(path):
            submissions.append(Submission(Path(path).stem, path))
            continue
        for entry in sorted(Path(path).iterdir(), key=lambda p: p.name.lower()):
            if entry.name.startswith((".", "__")):
                continue
            if entry.is_file() and entry.suffix in CANDIDATE_SUFFIXES:
                submissions.append(Submission(entry.stem, str(entry)))
            elif entry.is_dir():
                submissions.append(_from_folder(entry))
    names: set[str] = set()
    for submission in submissions:  # two students' files of the same name get distinct rows
        submission.name = _unused(submission.name, names, str)
        names.add(submission.name)
    stems: set[str] = set()
    for submission in submissions:  # "Anne Marie" and "Anne_Marie" are two students: two files
        submission.file_stem = _unused(safe_name(submission.name), stems, str.lower)
        stems.add(submission.file_stem.lower())
    return submissions


def _unused(name: str, taken: set[str], key) -> str:
    """name, or name-2, name-3... : the first that is not taken (compared by key)."""
    candidate, number = name, 1
    while key(candidate) in taken:
        number += 1
        candidate = f"{name}-{number}"
    return candidate


def default_jobs() -> int:
    """Submissions graded at once: one per core, and no more than the memory holds at each child's limit."""
    cores = os.cpu_count() or 1
    available = available_memory()
    if available is None:
        return cores
    return max(1, min(cores, available // sandbox.memory_limit()))


def available_memory() -> int | None:
    """Bytes of memory available for new processes, where the OS tells it (Linux's /proc/meminfo); else None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _from_folder(folder: Path) -> Submission:
    candidates = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix in CANDIDATE_SUFFIXES
                        and not p.name.startswith("."))
    preferred = [p for p in candidates if p.name == PREFERRED_NAME]
    if preferred:
        return Submission(folder.name, str(preferred[0]), folder=str(folder))
    if len(candidates) == 1:
        return Submission(folder.name, str(candidates[0]), folder=str(folder))
    if not candidates:
        return Submission(folder.name, None, BATCH.no_file(folder=folder.name))
    return Submission(folder.name, None, BATCH.several_files(count=len(candidates), folder=folder.name,
                                                             names=", ".join(p.name for p in candidates),
                                                             preferred=PREFERRED_NAME))


def problem_results(checks, problem: Said) -> list:
    results = []
    for check in checks:
        result = Result(check.id, check.points)
        result.fail(problem)
        results.append(result)
    return results


def short_reason(result) -> str:
    text = result.lines[0] if result.lines else ""
    text = " ".join(text.split())
    return text[:140] + ("..." if len(text) > 140 else "")


class Progress:
    """done/total, elapsed and an estimate of what remains, on one line."""

    def __init__(self, total: int, out, jobs: int):
        self.total = total
        self.done = 0
        self.out = out
        self.jobs = jobs
        self.start = time.monotonic()
        self.lock = threading.Lock()

    def tick(self, name: str, score: float, maximum: float) -> None:
        with self.lock:
            self.done += 1
            elapsed = time.monotonic() - self.start
            remaining = elapsed / self.done * (self.total - self.done)
            print(f"[{self.done}/{self.total}] {name}: {score:g}/{maximum:g}   elapsed {elapsed:.0f} s, "
                  f"about {remaining:.0f} s left", file=self.out, flush=True)


@dataclasses.dataclass
class Grading:
    """How every submission of the batch is graded, and where its results go."""

    checks: list
    seed: GraderSeed
    budget: float
    jobs: int
    json_dir: str | None
    containment: dict | None = None
    """What the children are contained by (grader.sandbox.runner.containment_summary): each results.json carries it."""
    unwritten: list = dataclasses.field(default_factory=list)
    """Why each file that could not be written was not (said as it happened; the batch then exits 2)."""
    extras: class_report.Extras = dataclasses.field(default_factory=class_report.Extras)
    """What the report adds and the batch writes beside it (the design section, the leaderboard, the LMS's CSV)."""

    def write(self, writer, *arguments) -> None:
        """``writer(*arguments)``; a file that cannot be written (for any reason, the picture of a training the
        plot cannot draw too) is said in one line (never a traceback) and noted."""
        try:
            writer(*arguments)
        except Exception as error:  # noqa: BLE001 - one file unwritten is said, and the batch goes on
            said = str(error) if isinstance(error, CannotWrite) else (
                f"could not write a file: {error}" if isinstance(error, OSError) else
                f"could not write a file ({getattr(writer, '__name__', 'a writer')}): {type(error).__name__}: "
                f"{' '.join(str(error).split())}")
            self.unwritten.append(said)
            print(f"python -m grader: error: {said}", file=sys.stderr, flush=True)

    def json_path(self, submission: Submission) -> str | None:
        return os.path.join(self.json_dir, submission.file_stem + ".json") if self.json_dir else None

    def grade_one(self, submission: Submission, progress: Progress) -> dict:
        """One submission's row; its results.json, report and picture written as soon as it is done. Whatever
        the file makes a stage of the grader do (import, checks, review, report) costs this row alone: a stage
        that raises makes it a problem line that names the stage."""
        start = time.monotonic()
        if submission.problem:
            results, elapsed = problem_results(self.checks, submission.problem), 0.0
        else:
            report = io.StringIO()
            results, elapsed = self.graded(submission, report, start)
            if sandbox.STOP.is_set():  # cut short by Ctrl-C: not a result, so nothing for --resume to skip
                return {"name": submission.name, "interrupted": True}
            if self.json_dir:
                self.write(write_text, os.path.join(self.json_dir, submission.file_stem + ".txt"), report.getvalue())
        flagged = engine.review_of(results, submission.path if not submission.problem else None, submission.folder)
        try:
            row = self.recorded(submission, results, elapsed or time.monotonic() - start, flagged, progress)
        except Exception as error:  # noqa: BLE001 - its results could not be recorded: a problem line instead
            failed = problem_results(self.checks, failure("report", error))
            row = self.recorded(submission, failed, elapsed or time.monotonic() - start, flagged, progress)
        return row

    def graded(self, submission: Submission, report, start: float) -> tuple[list, float]:
        """engine.grade's results; the grader's own failure (at the file's import or in its checks) costs this row,
        never the batch or its CSV."""
        try:
            # With several jobs the cores are busy already: no second child for solved.
            return engine.grade(submission.path, self.checks, self.seed, self.budget, False, out=report,
                                alongside=self.jobs == 1)
        except Exception as error:  # noqa: BLE001
            return problem_results(self.checks, failure(grading_stage(error), error)), time.monotonic() - start

    def recorded(self, submission: Submission, results, elapsed: float, flagged: dict, progress: Progress) -> dict:
        """Its results.json and picture written, its progress line; its row."""
        data = gradescope(results, elapsed, header=f"Graded {submission.name}")
        design = designs.read(results)  # what it built and how it learned, for the class report
        data["extra_data"] = {"review": flagged, "design": design}  # for course staff (grader.evidence)
        if self.extras.leaderboard:
            data["leaderboard"] = leaderboard.entries(design)  # Gradescope's field, the same values
        if self.containment is not None:
            data["extra_data"]["containment"] = self.containment  # as --json's: for the instructor
        row = {**_row(submission.name, results, elapsed, flagged), "review": flagged, "path": submission.path,
               "root": submission.folder, "design": design}
        json_path = self.json_path(submission)
        if json_path:
            self.write(write_json, json_path, data)
            self.write(plots.plot_training_of, results, os.path.join(self.json_dir, submission.file_stem + ".png"),
                       submission.name)
        progress.tick(submission.name, data["score"], data["max_score"])
        return row

    def failed_row(self, submission: Submission, error: BaseException) -> dict:
        """The row of a submission whose grading raised where nothing else caught it: a problem line."""
        results = problem_results(self.checks, failure("batch", error))
        return {**_row(submission.name, results, 0.0), "review": {}, "path": submission.path}


IMPORT_STAGE = ("_notebook_as_file", "open_submission", "load_problem", "_describe")
"""grader.engine's functions that import the file and ask what it defines: a failure there is the import's."""


def grading_stage(error: BaseException) -> str:
    """Where in engine.grade an exception came from: a line of the engine's that calls the file's import, else
    its checks."""
    lines = [linecache.getline(frame.f_code.co_filename, number) for frame, number in
             traceback.walk_tb(error.__traceback__) if frame.f_code.co_filename == engine.__file__]
    return "import" if any(f"{name}(" in line for line in lines for name in IMPORT_STAGE) else "checks"


def failure(stage: str, error: BaseException) -> Said:
    """The problem line of a submission a stage of the grader failed on, naming the stage."""
    return BATCH.grader_failed(stage=STAGES.get(stage, stage), type=type(error).__name__,
                               message=" ".join(str(error).split())[:300])


def plan(submissions: list[Submission], grading: Grading, resume: bool) -> tuple[dict[str, dict], list[Submission]]:
    """The rows read back by --resume, and the submissions still to grade."""
    rows: dict[str, dict] = {}
    todo = []
    for submission in submissions:
        json_path = grading.json_path(submission)
        if resume and json_path and os.path.exists(json_path):
            rows[submission.name] = {**_row_from_json(submission.name, json_path, grading.checks, submission.path),
                                     "root": submission.folder}
        else:
            todo.append(submission)
    return rows, todo


def run_all(todo: list[Submission], grading: Grading, progress: Progress, rows: dict[str, dict]) -> bool:
    """Grade ``todo``, ``jobs`` at a time, into ``rows``; True when Ctrl-C cut it short (finished rows are kept)."""
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=grading.jobs)
    futures = {pool.submit(grading.grade_one, submission, progress): submission for submission in todo}
    try:
        for future in concurrent.futures.as_completed(futures):
            try:
                row = future.result()
            except Exception as error:  # noqa: BLE001 - what no stage caught costs its row, never the others'
                row = grading.failed_row(futures[future], error)
            rows[row["name"]] = row
    except KeyboardInterrupt:
        sandbox.STOP.set()  # every running child is ended; finished results are on disk
        for future in futures:
            future.cancel()
        return True
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        sandbox.STOP.clear()
    return False


def grade_batch(paths: list[str], checks, seed: GraderSeed | int, budget: float, jobs: int, csv_path: str | None,
                json_dir: str | None, resume: bool, out, report_path: str | None = None,
                contained: dict | None = None, extras: class_report.Extras | None = None) -> int:
    """Grade every submission found; returns the exit code (0: all full marks, 130: interrupted).

    With ``json_dir``, each submission's results.json, its report and the
    picture of its training (PNG, when solved trained it) go there. After the
    table, what the class got wrong (``grader.hosting.class_report``), also written
    as Markdown to ``report_path``. ``contained``: what the children are contained by (the report's header line
    and each results.json's ``extra_data.containment``; default: ``sandbox.containment_summary()``). ``extras``:
    what the report adds (what the class built, the leaderboard) and the LMS's CSV (class_report.Extras).
    """
    submissions = find_submissions(paths)
    if json_dir:
        os.makedirs(json_dir, exist_ok=True)
    contained = sandbox.containment_summary() if contained is None else contained
    grading = Grading(list(checks), as_grader_seed(seed), budget, jobs, json_dir, contained,
                      extras=extras or class_report.Extras())
    rows, todo = plan(submissions, grading, resume)
    skipped = len(submissions) - len(todo)
    print(f"Grading {len(todo)} submissions, {jobs} at a time"
          + (f" ({skipped} already graded, skipped by --resume)" if skipped else ""), file=out, flush=True)
    interrupted = run_all(todo, grading, Progress(len(todo), out, jobs), rows)
    ordered = [rows[s.name] for s in submissions if s.name in rows and not rows[s.name].get("interrupted")]
    if csv_path:
        grading.write(write_csv, csv_path, ordered, checks)
    print("\n" + summary(ordered, checks), file=out)
    if ordered:
        class_outputs(ordered, checks, report_path, grading, out)
    if interrupted:
        print(f"Interrupted: {len(ordered)} of {len(submissions)} submissions graded, "
              f"{len(submissions) - len(ordered)} missing (run again with --resume to grade only those).",
              file=out, flush=True)
        return 130
    if grading.unwritten:
        print(f"{len(grading.unwritten)} file(s) could not be written (said above): exit code 2.", file=out)
        return 2
    return 0 if all(row["total"] >= row["max"] for row in ordered) else 1


def class_outputs(ordered: list[dict], checks, report_path: str | None, grading: Grading, out) -> None:
    """The class report under the table, and at ``report_path`` as Markdown; a failure of its own is said in one
    line and noted (exit code 2), the CSV and every results.json being written already."""
    def report() -> None:
        class_summary = class_report.summarise(ordered, checks)
        print("\n" + class_report.terminal(class_summary), file=out)
        found = class_report.review_list(ordered, with_code=bool(report_path))
        print("\n" + class_report.review_terminal(found), file=out)
        if report_path:
            beside = class_report.write(report_path, class_summary, found, ordered, grading.extras)
            print(f"\nWrote {report_path} (and beside it {', '.join(beside)})", file=out)

    report.__name__ = f"the class report{f' ({report_path})' if report_path else ''}"
    grading.write(report)
    extras = grading.extras
    if extras.lms and extras.roster is not None:
        def grades() -> None:
            print("\n" + "\n".join(lms.export(ordered, extras.roster, extras.lms, extras.lms_out, extras.assignment)),
                  file=out)

        grades.__name__ = f"the grades for {extras.lms} ({extras.lms_out})"
        grading.write(grades)


def review_reasons(flagged: dict) -> dict[str, str]:
    """The CSV's word for a review that failed on the file (``engine.review_of``): {"review": why}, else none."""
    failed = [flag for flag in (flagged or {}).get("flags", []) if isinstance(flag, dict)
              and flag.get("kind") == engine.REVIEW_FAILED]
    return {"review": BATCH.review_failed(why=failed[0].get("why")).line} if failed else {}


def _row(name: str, results, seconds: float, flagged: dict | None = None) -> dict:
    return {"name": name, "total": sum(r.score for r in results), "max": sum(r.max_score for r in results),
            "points": {r.id: r.score for r in results}, "seconds": seconds,
            "reasons": {**{r.id: short_reason(r) for r in results if not r.passed}, **review_reasons(flagged)},
            "mistakes": {r.id: class_report.mistake(r) for r in results if not r.passed}}


def _row_from_json(name: str, path: str, checks, submission_path: str | None = None) -> dict:
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    tests = {t["name"]: t for t in data["tests"]}
    return {"name": name, "total": data["score"], "max": data["max_score"], "path": submission_path,
            "points": {c.id: tests[c.id]["score"] for c in checks if c.id in tests},
            "seconds": data["execution_time"],
            "reasons": {**{k: " ".join(t["output"].split())[:140] for k, t in tests.items() if t["status"] != "passed"},
                        **review_reasons(data.get("extra_data", {}).get("review", {}))},
            "mistakes": {k: class_report.mistake_from_data(t.get("extra_data", {}).get("said", []))
                         for k, t in tests.items() if t["status"] != "passed"},
            "review": data.get("extra_data", {}).get("review", {}),
            "design": data.get("extra_data", {}).get("design", {})}


def write_csv(path: str, rows: list[dict], checks) -> None:
    """One row per submission at ``path``, written as every file of the grader's (``report.write_text``: no
    symbolic link followed); CannotWrite when it cannot be."""
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(["name", "total", *[c.id for c in checks], "seconds", "lost"])
    for row in rows:
        lost = "; ".join(f"{check_id}: {reason}" for check_id, reason in row["reasons"].items())
        writer.writerow([row["name"], f"{row['total']:g}", *[f"{row['points'].get(c.id, 0):g}" for c in checks],
                         f"{row['seconds']:.1f}", lost])
    write_text(path, handle.getvalue())


def summary(rows: list[dict], checks) -> str:
    """The class's table: one row per submission, one column per check, each column as wide as its whole id."""
    width = max([len("name")] + [len(r["name"]) for r in rows]) + 2
    columns = [max(len(c.id), 4) + 2 for c in checks]
    header = f"{'name':<{width}}{'total':>7}" + "".join(f"{c.id:>{w}}" for c, w in zip(checks, columns)) + \
        f"{'seconds':>9}"
    lines = [header, "-" * len(header)]
    for row in rows:
        lines.append(f"{row['name']:<{width}}{row['total']:>7g}"
                     + "".join(f"{row['points'].get(c.id, 0):>{w}g}" for c, w in zip(checks, columns))
                     + f"{row['seconds']:>9.0f}")
    return "\n".join(lines)
