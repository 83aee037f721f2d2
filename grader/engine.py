"""Grading one submission: its child process, the loop over the checks, the slow check alongside.

``grade(path, checks, ...)`` imports the file in a child process
(``grader.sandbox``), asks it what the file defines, and runs each check of
``checks`` (drawn from ``grader.registry``) in order, printing each check's
block as it is done. A slow check (``Check.slow``: solved) runs in a second
child from the start, on the second core, while the others run; its
progress lines wait for its turn in the report. Nothing the file does makes
``grade`` raise.
"""

from __future__ import annotations

import os
import queue
import sys
import tempfile
import threading
import time
import traceback

from grader import notebook, registry
from grader.check import Check, Context, Result, failing_before, suggest, time_limit
from grader.child import describe_submission
from grader.report import check_block, next_step, summary_table, wrapped
from grader.sandbox import Sandbox

DEFAULT_SEED = 2026
CLOSING_TIME = 15.0
"""Seconds of the grade's time limit kept for ending its child processes and writing the report."""


class FileProblem:
    """Why the file as a whole cannot be graded: told once at the top, one line in each check."""

    def __init__(self, block: str, short: str):
        self.block = block
        self.line = f"not graded: {short} (see the top of the report)"
        fix = next((line for line in block.splitlines() if line.startswith("Fix: ")), None)
        self.next_step = "Next step: " + (fix[len("Fix: "):] if fix else f"see the top of the report: {short}.")


def missing_module_fix(message: str) -> str:
    """The fix for 'No module named X': gym is the slides' package; anything else is not part of the kit."""
    name = message.split("No module named", 1)[-1].strip(" '\"").split(".")[0]
    if name == "gym":
        return ("Fix: gym is the slides' old package; write import gymnasium as gym (its maintained successor). "
                "The README's table \"Old gym (the slides) versus gymnasium (this kit)\" lists what else changed: "
                "reset() returns (observation, info), step() returns five values.")
    return (f"Fix: {name} is not part of the kit, which has gymnasium, keras (TensorFlow), numpy and matplotlib: "
            "remove the import, or write what you need with those.")


def load_problem(load: dict) -> FileProblem | None:
    """Why the file could not be imported: the error, the student's line and the fix."""
    error = load.get("error")
    if not error:
        return None
    kind = error.get("kind")
    where = ("\n" + error["traceback"].rstrip()) if error.get("traceback") else ""
    if "syntax" in error:
        syntax = error["syntax"]
        block = (f"The file has a syntax error on line {syntax['line']}: {syntax['msg']}\n"
                 f"  {syntax['text']}")
    elif error.get("type") == "ModuleNotFoundError":
        block = f"Importing the file failed: {error['message']}{where}\n{missing_module_fix(error['message'])}"
    elif kind == "exit":
        block = (f"The file called {error['message']} while being imported{where}\nFix: put the code that runs the "
                 "agent under if __name__ == \"__main__\":")
    elif kind == "input":
        block = (f"The file called input() while being imported{where}\nFix: there is no keyboard when grading; "
                 "remove it.")
    elif kind == "import_timeout":
        block = (f"{error['message']}: the file trains or plays at import time.\nFix: put that under "
                 "if __name__ == \"__main__\": so that importing the file runs nothing.")
    else:
        block = f"Importing the file failed: {error.get('type')}: {error.get('message')}{where}"
    return FileProblem(block, "the file could not be imported")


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
    """A slow check in a second child process, started with the first one.

    Training for solved is most of a full run, and it needs only the
    submission's train() and get_action. Its child imports TensorFlow and the
    file on the second core while the first child does the same (about 3 s
    each), waits until the file is known to define the method, then runs the
    check while the other checks run; its progress lines are held back until
    its turn in the report.
    """

    def __init__(self, check: Check, path: str, seed: int, budget: float, verbose: bool, deadline: float):
        self.check = check
        self.sandbox = Sandbox(path, seed, registry.operations())
        self.lines: queue.Queue[str] = queue.Queue()
        self.context = Context(self.sandbox, seed, budget, verbose, self.lines.put, registry.CHECKS)
        self.sandbox.deadline = deadline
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

    def begin(self, description: dict) -> None:
        """The file defines the method: run the check."""
        self.context.description = description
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


def _notebook_as_file(path: str, progress) -> tuple[str, FileProblem | None, tempfile.TemporaryDirectory | None]:
    """A notebook's agent code written to a .py file: (path to grade, why it cannot be graded, its folder)."""
    if not path.endswith(".ipynb"):
        return path, None, None
    scratch = tempfile.TemporaryDirectory(prefix="grader-notebook-")
    try:
        source, note = notebook.convert(path)
    except notebook.NotebookError as error:
        return path, FileProblem(str(error), "the notebook could not be read"), scratch
    converted = os.path.join(scratch.name, os.path.splitext(os.path.basename(path))[0] + ".py")
    with open(converted, "w", encoding="utf-8") as handle:
        handle.write(source)
    if note:
        progress(f"  From the notebook: {note}.")
    return converted, None, scratch


def _describe(sandbox: Sandbox, context: Context, checks: list[Check]) -> FileProblem | None:
    """Ask the child what the file defines (into context.description); why it cannot be graded, or None."""
    outcome = sandbox.call(describe_submission, {"methods": registry.methods(checks)}, timeout=30)
    if not outcome.ok:
        return FileProblem(f"The file could not be inspected: {outcome.error.get('message')}",
                           "the file could not be inspected")
    context.description = outcome.value
    if not outcome.value["has_agent"]:
        found = ", ".join(outcome.value["classes"]) or "none"
        return FileProblem(f"The file defines no class Agent (classes found: {found}); the contract names it Agent.",
                           "the file defines no class Agent")
    return None


def grade(path: str, checks: list[Check], seed: int, budget: float, verbose: bool, out=None,
          alongside: bool = True, secret_seed: bool = False) -> tuple[list[Result], float]:
    """Grade one file; prints the report as it goes. Never raises for anything the file does.

    ``alongside``: run the slow check in a second child, next to the others
    (off in batch mode with several jobs, where the cores are already busy).
    ``secret_seed``: the seed is a hosted grader's secret; the report does not print it.
    """
    out = out or sys.stdout
    start = time.monotonic()
    # Every operation of the submission ends by then, so the whole report exists at most time_limit (the budget
    # plus GRADE_MARGIN for a grade with solved) after the start, whatever the file does; the last seconds are
    # for closing its processes.
    deadline = start + time_limit(checks, budget) - CLOSING_TIME

    def progress(line: str) -> None:
        print(line, file=out, flush=True)

    print(f"Grading {path} ({'the secret seed' if secret_seed else f'seed {seed}'})", file=out, flush=True)
    path, problem, scratch = _notebook_as_file(path, progress)
    sandbox = Sandbox(path, seed, registry.operations())
    results: list[Result] = []
    slow = next((check for check in checks if check.slow), None)
    background: Alongside | None = None
    try:
        if alongside and problem is None and slow is not None and len(checks) > 1:
            background = Alongside(slow, path, seed, budget, verbose, deadline)
        context = Context(sandbox, seed, budget, verbose, progress, registry.CHECKS)
        sandbox.deadline = deadline
        if problem is None:
            load = sandbox.start()
            problem = load_problem(load) or _describe(sandbox, context, checks)
            if load.get("output_chars", 0) > 0 and verbose:
                progress(f"  (importing the file printed {load['output_chars']} characters)")
        if problem is not None:
            progress(wrapped(problem.block))
        methods = context.description.get("methods", {})
        if background is not None:
            if problem is None and (slow.method is None or slow.method in methods):
                background.begin(context.description)
            else:
                background.cancel()
                background = None
        for number, check in enumerate(checks, 1):
            result = Result(check.id, check.points)
            check_start = time.monotonic()
            not_attempted = check.precondition(context) if check.precondition and not problem else None
            if problem:
                result.fail(problem.line)
                if not results:  # the whole story once, with the first check (its JSON and -v)
                    result.details.append(problem.block)
            elif check.method is not None and check.method not in methods:
                result.fail(f"Agent has no method {check.method}; the contract names it {check.method}."
                            + suggest(context, check.method))
            elif not_attempted and not (check is slow and background):
                result.fail(not_attempted)
            elif check is slow and background:
                progress(f"[{number}/{len(checks)}] {check.id}: started alongside the checks above")
                result = background.finish(progress)
                if not_attempted:  # the same failure again: say where it was found
                    result = Result(check.id, check.points, seconds=result.seconds).fail(not_attempted)
            else:
                if check.slow:
                    progress(f"[{number}/{len(checks)}] {check.id}: running")
                run_check(check, context, result)
            if not (check is slow and background):
                result.seconds = time.monotonic() - check_start
            first = failing_before(context, check) if not (result.passed or problem or not_attempted) else None
            if first and not any(line.startswith("It went wrong inside") for line in result.lines):
                result.lines.append(first)
            context.results[check.id] = result
            results.append(result)
            if background is not None and check is not slow and slow.precondition and slow.precondition(context):
                background.cancel()  # it can no longer be earned: do not wait for it
                background = None
            print(f"[{number}/{len(checks)}] " + check_block(result, verbose), file=out, flush=True)
    finally:
        if background is not None:
            background.cancel()
        sandbox.close()
        if scratch is not None:
            scratch.cleanup()
    elapsed = time.monotonic() - start
    print("\n" + summary_table(results), file=out)
    print(f"({elapsed:.1f} s)", file=out)
    print(wrapped(problem.next_step if problem is not None else next_step(results)), file=out, flush=True)
    return results, elapsed
