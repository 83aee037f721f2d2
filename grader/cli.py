"""``python -m grader``: the command line. ``main(argv) -> int`` runs in-process for the tests."""

from __future__ import annotations

import argparse
import os
import queue
import sys
import tempfile
import threading
import time
import traceback

from grader import notebook
from grader.checks import CHECK_IDS, CHECKS, NOT_ATTEMPTED, Check, Context, Result, _suggest, train_does_not_run
from grader.report import check_block, gradescope, summary_table, write_json
from grader.sandbox import Sandbox

DEFAULT_SEED = 2026
SEED_VARIABLE = "GRADER_SEED"
"""An instructor's seed for hosted graders, so that students never see it on a command line."""


class UsageError(Exception):
    pass


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m grader",
        description="Grade a cross-entropy agent (a .py file defining class Agent) method by method.",
    )
    parser.add_argument("paths", nargs="*", metavar="PATH", default=None,
                        help="the .py files (or .ipynb notebooks) to grade (default: agent_template.py)")
    parser.add_argument("--check", action="append", metavar="ID", choices=CHECK_IDS,
                        help="run only this check; repeat for more (ids: " + ", ".join(CHECK_IDS) + ")")
    parser.add_argument("--list", action="store_true", help="list the checks, their points and what each proves")
    parser.add_argument("--quick", action="store_true", help="every check except solved")
    parser.add_argument("--seed", type=int, default=None,
                        help=f"the grader's seed (default: ${SEED_VARIABLE}, else {DEFAULT_SEED}); "
                             "same file and seed, same report")
    parser.add_argument("--budget", type=float, default=600.0, metavar="SECONDS",
                        help="training time allowed for the solved check (default: 600)")
    parser.add_argument("-v", "--verbose", action="store_true", help="also show what passed and what the code printed")
    parser.add_argument("--json", metavar="PATH", help="write Gradescope's results.json schema to PATH")
    batch = parser.add_argument_group("grading a class (a folder of submissions, or several PATHs)")
    batch.add_argument("--jobs", type=int, default=None,
                       help=f"submissions graded at once (default: the number of cores, {os.cpu_count() or 1})")
    batch.add_argument("--csv", metavar="PATH", help="write one row per submission: total, points per check, reasons")
    batch.add_argument("--json-dir", metavar="DIR", help="write each submission's results.json (and report) here")
    batch.add_argument("--resume", action="store_true", help="skip submissions whose result is in --json-dir already")
    return parser


def list_checks() -> str:
    lines = [f"{'id':<17}{'points':>6}  what it proves"]
    for check in CHECKS:
        lines.append(f"{check.id:<17}{check.points:>6g}  {check.summary}")
    lines.append(f"{'total':<17}{sum(c.points for c in CHECKS):>6g}")
    return "\n".join(lines)


def resolve_seed(seed: int | None) -> int:
    if seed is not None:
        return seed
    text = os.environ.get(SEED_VARIABLE, "").strip()
    if not text:
        return DEFAULT_SEED
    try:
        return int(text)
    except ValueError as error:
        raise UsageError(f"${SEED_VARIABLE} must be an integer, got {text!r}") from error


def validate_path(path: str) -> None:
    if not os.path.exists(path):
        raise UsageError(f"no such file: {path}")
    if os.path.isdir(path):
        return  # a folder of submissions
    if not path.endswith((".py", ".ipynb")):
        raise UsageError(f"{path} is neither a .py file nor a notebook (.ipynb)")


def selected_checks(arguments) -> list:
    if arguments.check:
        return [check for check in CHECKS if check.id in arguments.check]
    if arguments.quick:
        return [check for check in CHECKS if check.id != "solved"]
    return list(CHECKS)


def load_problem(load: dict) -> str | None:
    """Why the file could not be imported, in one or two lines."""
    error = load.get("error")
    if not error:
        return None
    kind = error.get("kind")
    if "syntax" in error:
        syntax = error["syntax"]
        return (f"the file has a syntax error on line {syntax['line']}: {syntax['msg']}\n"
                f"  {syntax['text']}")
    if error.get("type") == "ModuleNotFoundError":
        return (f"importing the file failed: {error['message']}. The kit's environment has gymnasium, keras "
                "(TensorFlow), numpy and matplotlib; import only those.")
    if kind == "exit":
        return (f"the file called {error['message']} while being imported: put the code that runs the agent under "
                "if __name__ == \"__main__\":")
    if kind == "input":
        return "the file called input() while being imported: there is no keyboard when grading; remove it."
    if kind == "import_timeout":
        return (f"{error['message']}: the file trains or plays at import time. Put that under "
                "if __name__ == \"__main__\": so that importing the file runs nothing.")
    text = f"importing the file failed: {error.get('type')}: {error.get('message')}"
    if error.get("traceback"):
        text += "\n" + error["traceback"].rstrip()
    return text


def run_check(check: Check, context: Context, result: Result) -> None:
    """Run one check; a bug of the grader's own becomes a message, never a lost report."""
    try:
        check.function(context, result)
    except Exception as error:  # a grader bug must not cost the student the report
        result.score = 0
        result.fail(f"the grader could not finish this check ({type(error).__name__}: {error}); "
                    "please tell your lecturer.")
        if context.verbose:
            result.fail(traceback.format_exc())


class Alongside:
    """The solved check in a second child process, started with the first one.

    Training for solved is most of a full run, and it needs only the
    submission's train() and get_action. Its child imports TensorFlow and the
    file on the second core while the first child does the same (about 3 s
    each), waits until the file is known to define the method, then trains
    while the other checks run; its progress lines are held back until its
    turn in the report.
    """

    def __init__(self, check: Check, path: str, seed: int, budget: float, verbose: bool):
        self.check = check
        self.sandbox = Sandbox(path, seed)
        self.lines: queue.Queue[str] = queue.Queue()
        self.context = Context(self.sandbox, seed, budget, verbose, self.lines.put)
        self.result = Result(check.id, check.points)
        self.started = time.monotonic()
        self.decided = threading.Event()
        """Set by begin() or cancel(); cancel() sets the sandbox's stop first."""
        self.thread = threading.Thread(target=self._run, daemon=True, name="grader-alongside")
        self.thread.start()

    def _run(self) -> None:
        try:
            self.sandbox.start()  # an import that fails is reported by the check's first call
            self.decided.wait()
            if not self.sandbox.stop.is_set():
                run_check(self.check, self.context, self.result)
        finally:
            self.result.seconds = time.monotonic() - self.started
            self.sandbox.close()

    def begin(self) -> None:
        """The file defines the method: run the check."""
        self.decided.set()

    def finish(self, progress) -> Result:
        """Pass its progress lines on as they come, until the check is done."""
        while self.thread.is_alive() or not self.lines.empty():
            try:
                progress(self.lines.get(timeout=0.2))
            except queue.Empty:
                pass
        return self.result

    def cancel(self) -> None:
        self.sandbox.stop.set()
        self.decided.set()
        self.thread.join(timeout=10.0)


def grade(path: str, checks: list, seed: int, budget: float, verbose: bool, out=None,
          alongside: bool = True) -> tuple[list[Result], float]:
    """Grade one file; prints the report as it goes. Never raises for anything the file does.

    ``alongside``: run the solved check in a second child, next to the others
    (off in batch mode with several jobs, where the cores are already busy).
    """
    out = out or sys.stdout
    start = time.monotonic()

    def progress(line: str) -> None:
        print(line, file=out, flush=True)

    print(f"Grading {path} (seed {seed})", file=out, flush=True)
    notebook_problem = None
    scratch = None
    if path.endswith(".ipynb"):
        scratch = tempfile.TemporaryDirectory(prefix="grader-notebook-")
        try:
            source, note = notebook.convert(path)
            converted = os.path.join(scratch.name, os.path.splitext(os.path.basename(path))[0] + ".py")
            with open(converted, "w", encoding="utf-8") as handle:
                handle.write(source)
            if note:
                progress(f"  From the notebook: {note}.")
            path = converted
        except notebook.NotebookError as error:
            notebook_problem = str(error)
    sandbox = Sandbox(path, seed)
    results: list[Result] = []
    background: Alongside | None = None
    last = checks[-1] if checks else None
    try:
        if alongside and notebook_problem is None and len(checks) > 1 and last.id == "solved":
            background = Alongside(last, path, seed, budget, verbose)
        load = sandbox.start() if notebook_problem is None else {}
        context = Context(sandbox, seed, budget, verbose, progress)
        problem = notebook_problem or load_problem(load)
        if problem is None:
            outcome = sandbox.call("describe", {}, timeout=30)
            if outcome.ok:
                context.description = outcome.value
                if not outcome.value["has_agent"]:
                    found = ", ".join(outcome.value["classes"]) or "none"
                    problem = f"the file defines no class Agent (classes found: {found}); the contract names it Agent."
            else:
                problem = f"the file could not be inspected: {outcome.error.get('message')}"
        if load.get("output_chars", 0) > 0 and verbose:
            progress(f"  (importing the file printed {load['output_chars']} characters)")
        methods = context.description.get("methods", {})
        if background is not None:
            if problem is None and last.method in methods:
                background.begin()
            else:
                background.cancel()
                background = None
        for number, check in enumerate(checks, 1):
            result = Result(check.id, check.points)
            check_start = time.monotonic()
            if problem:
                result.fail(problem)
            elif check.method not in methods:
                result.fail(f"Agent has no method {check.method}; the contract names it {check.method}."
                            + _suggest(context, check.method))
            elif check.id == "solved":
                progress(f"[{number}/{len(checks)}] solved: training in rounds (budget {budget:.0f} s)"
                         + (", started alongside the checks above" if background else ""))
                if background is None:
                    run_check(check, context, result)
                else:
                    result = background.finish(progress)
                    if train_does_not_run(context):  # the same failure again: say where it was found
                        result = Result(check.id, check.points, seconds=result.seconds).fail(NOT_ATTEMPTED)
            else:
                run_check(check, context, result)
            if not (check.id == "solved" and background):
                result.seconds = time.monotonic() - check_start
            context.results[check.id] = result
            results.append(result)
            print(f"[{number}/{len(checks)}] " + check_block(result, verbose), file=out, flush=True)
    finally:
        if background is not None:
            background.cancel()
        sandbox.close()
        if scratch is not None:
            scratch.cleanup()
    elapsed = time.monotonic() - start
    print("\n" + summary_table(results), file=out)
    print(f"({elapsed:.1f} s)", file=out, flush=True)
    return results, elapsed


def main(argv: list[str] | None = None, out=None, err=None) -> int:
    """The command line; ``out`` and ``err`` default to sys.stdout and sys.stderr."""
    out = out or sys.stdout
    err = err or sys.stderr
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("bundle", "handout"):
        from grader import packaging

        return packaging.main(argv, out=out, err=err)
    parser = build_parser()
    try:
        arguments = parser.parse_args(argv)
    except SystemExit as exit_request:  # argparse has printed its one-line error (or --help)
        return int(exit_request.code or 0)
    if arguments.list:
        print(list_checks(), file=out)
        return 0
    try:
        paths = arguments.paths or ["agent_template.py"]
        for path in paths:
            validate_path(path)
        if arguments.budget <= 0:
            raise UsageError("--budget must be a positive number of seconds")
        batch_mode = len(paths) > 1 or any(os.path.isdir(p) for p in paths) or bool(
            arguments.csv or arguments.json_dir or arguments.jobs)
        if arguments.json and batch_mode:
            raise UsageError("--json writes one submission's results; for several, use --json-dir DIR")
        if arguments.resume and not arguments.json_dir:
            raise UsageError("--resume needs --json-dir, where the finished results are")
        if arguments.jobs is not None and arguments.jobs < 1:
            raise UsageError("--jobs must be a positive integer")
        seed = resolve_seed(arguments.seed)
    except UsageError as error:
        print(f"python -m grader: error: {error}", file=err)
        return 2
    checks = selected_checks(arguments)
    if batch_mode:
        from grader.batch import grade_batch

        return grade_batch(paths, checks, seed, arguments.budget, arguments.jobs or os.cpu_count() or 1,
                           arguments.csv, arguments.json_dir, arguments.resume, out)
    all_full = True
    for path in paths:
        results, elapsed = grade(path, checks, seed, arguments.budget, arguments.verbose, out=out)
        all_full = all_full and all(result.passed for result in results)
        if arguments.json:
            write_json(arguments.json, gradescope(results, elapsed, header=f"Graded {os.path.basename(path)}"))
    return 0 if all_full else 1
