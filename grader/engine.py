"""Grading one submission: its child process, the loop over the checks, the slow check alongside.

``grade(path, checks, ...)`` imports the file in a child process
(``grader.sandbox.runner``), asks it what the file defines, and runs each check of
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
from grader.evidence import review
from grader.sandbox import network
from grader.check import ERRORS, Check, Context, Result, failing_before, suggest, time_limit
from grader.messages import Messages, Said, hint
from grader.sandbox.child import describe_submission
from grader.report import check_block, next_step, summary_table, wrapped
from grader.seed import GraderSeed, as_grader_seed
from grader.sandbox.runner import Sandbox

REVIEW_FAILED = "review-failed"
"""The kind of the flag that says the review itself failed on a file (``review_of``): for staff to read it."""
CLOSING_TIME = 15.0
"""Seconds of the grade's time limit kept for ending its child processes and writing the report."""

FILE = Messages(
    "file",
    syntax_error="The file has a syntax error on line {line}: {msg}\n  {text}",
    import_failed="Importing the file failed: {message}{where}",
    import_raised="Importing the file failed: {type}: {message}{where}",
    exit_at_import="The file called {message} while being imported{where}",
    input_at_import="The file called input() while being imported{where}",
    trains_at_import="{message}: the file trains or plays at import time.",
    not_inspected="The file could not be inspected: {message}",
    no_agent="The file defines no class Agent (classes found: {found}); the contract names it Agent.",
    notebook="{message}",
    not_graded="not graded: {short} (see the top of the report)",
    fix_gym=hint("gym is the slides' old package; write import gymnasium as gym (its maintained successor). The "
                 "student README's table \"Old gym (the slides) versus gymnasium (this kit)\" lists what else changed: "
                 "reset() returns (observation, info), step() returns five values."),
    fix_unknown_module=hint("{name} is neither installed for the grader nor beside your file. A module of your "
                            "own ({name}.py, or a folder {name}/ for a package of yours) must sit in the same folder "
                            "as the file graded (the grader puts that folder on the path), or its code must go into "
                            "the file. A package from the package index (pip install {name}) is not there when "
                            "grading: the grader has the kit's packages only (gymnasium, keras with TensorFlow, "
                            "numpy, matplotlib)."),
    fix_index_package=hint("{name} is a package from the package index, and the grader has the kit's packages only "
                           "(gymnasium, keras with TensorFlow, numpy, matplotlib): write the agent with those (the "
                           "contract asks for nothing else), and keep {name} for your own experiments."),
    fix_main_guard=hint("put the code that runs the agent under if __name__ == \"__main__\":"),
    fix_no_keyboard=hint("there is no keyboard when grading; remove it."),
    fix_import_time=hint("put that under if __name__ == \"__main__\": so that importing the file runs nothing."),
)
"""Why the file as a whole cannot be graded (told once, at the top of the report)."""


class FileProblem:
    """Why the file as a whole cannot be graded: told once at the top, one line in each check.

    ``said``: what went wrong (the file's messages); ``fix``: how to fix it, when known.
    """

    def __init__(self, said: Said, short: str, fix: Said | None = None):
        self.said = said
        self.short = short
        self.fix = fix

    @property
    def block(self) -> str:
        return self.said.text + (f"\nFix: {self.fix.text}" if self.fix else "")

    @property
    def next_step(self) -> str:
        return "Next step: " + (self.fix.text if self.fix else f"see the top of the report: {self.short}.")

    def result(self, check: Check, first: bool) -> Result:
        """The check's result: not graded; the first check also carries the whole story (its JSON and -v)."""
        result = Result(check.id, check.points).fail(FILE.not_graded(short=self.short))
        if first:
            result.details.append(self.block)
        return result


INDEX_PACKAGES = frozenset({
    "scipy", "pandas", "sklearn", "torch", "torchvision", "jax", "flax", "tqdm", "seaborn", "plotly", "cv2", "PIL",
    "pygame", "stable_baselines3", "sb3_contrib", "ray", "wandb", "tensorboardX", "keras_rl", "rl", "tf_agents",
    "ale_py", "mujoco", "box2d", "Box2D", "pettingzoo", "minigrid", "IPython", "ipywidgets", "yaml", "numba"})
"""Packages of the package index that students' agents import (module names): told so, never "a module of your
own". Any ``gym_*`` module (gym_anytrading, gym_minigrid...) is one too."""


def missing_module_fix(message: str) -> Said:
    """The fix for 'No module named X': gym is the slides' package; a known package of the index is told so;
    anything else may be either (a module of the student's own not beside the file, or a package not installed)."""
    name = message.split("No module named", 1)[-1].strip(" '\"").split(".")[0]
    if name == "gym":
        return FILE.fix_gym()
    if name in INDEX_PACKAGES or name.startswith("gym_"):
        return FILE.fix_index_package(name=name)
    return FILE.fix_unknown_module(name=name)


def load_problem(load: dict) -> FileProblem | None:
    """Why the file could not be imported: the error, the student's line and the fix."""
    error = load.get("error")
    if not error:
        return None
    kind = error.get("kind")
    where = ("\n" + error["traceback"].rstrip()) if error.get("traceback") else ""
    fix = None
    if "syntax" in error:
        syntax = error["syntax"]
        said = FILE.syntax_error(line=syntax["line"], msg=syntax["msg"], text=syntax["text"])
    elif error.get("type") == "ModuleNotFoundError":
        said, fix = FILE.import_failed(message=error["message"], where=where), missing_module_fix(error["message"])
    elif kind == "exit":
        said, fix = FILE.exit_at_import(message=error["message"], where=where), FILE.fix_main_guard()
    elif kind == "input":
        said, fix = FILE.input_at_import(where=where), FILE.fix_no_keyboard()
    elif kind == "import_timeout":
        said, fix = FILE.trains_at_import(message=error["message"]), FILE.fix_import_time()
    else:
        said = FILE.import_raised(type=error.get("type"), message=error.get("message"), where=where)
    return FileProblem(said, "the file could not be imported", fix)


def run_check(check: Check, context: Context, result: Result) -> None:
    """Run one check; a bug of the grader's own becomes a message, never a lost report."""
    try:
        check.function(context, result)
    except Exception as error:  # a grader bug must not cost the student the report
        result.score = 0
        result.fail(ERRORS.crashed(type=type(error).__name__, message=error))
        if context.verbose:
            result.fail(ERRORS.grader_traceback(traceback=traceback.format_exc()))


class Alongside:
    """A slow check in a second child process, started with the first one.

    Training for solved is most of a full run, and it needs only the
    submission's train() and get_action. Its child imports TensorFlow and the
    file on the second core while the first child does the same (about 3 s
    each), waits until the file is known to define the method, then runs the
    check while the other checks run; its progress lines are held back until
    its turn in the report.
    """

    def __init__(self, check: Check, path: str, seed: GraderSeed, budget: float, verbose: bool, deadline: float,
                 sandbox_factory=Sandbox):
        self.check = check
        self.sandbox = sandbox_factory(path, seed.for_child(), registry.operations())
        self.progress_lines: queue.Queue[str] = queue.Queue()
        self.context = Context(self.sandbox, seed, budget, verbose, self.progress_lines.put, registry.CHECKS)
        self.sandbox.deadline = deadline
        self.result = Result(check.id, check.points)
        self.started = time.monotonic()
        self.decided = threading.Event()
        """Set by begin() or cancel(); cancel() sets the sandbox's stop first."""
        self.thread = threading.Thread(target=self._run, daemon=True, name=f"grader-alongside-{check.id}")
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
        """The file defines the method: run the check (on its own context: what the checks beside it find
        reaches it only through its precondition, read before its result is taken)."""
        self.context.description = description
        self.decided.set()

    def finish(self, progress) -> Result:
        """Pass its progress lines on as they come, until the check is done."""
        while self.thread.is_alive() or not self.progress_lines.empty():
            try:
                progress(self.progress_lines.get(timeout=0.2))
            except queue.Empty:
                pass
        return self.result

    def cancel(self) -> None:
        self.sandbox.stop.set()
        self.decided.set()
        self.thread.join(timeout=10.0)


def budget_shares(checks: list[Check], budget: float) -> dict[str, float]:
    """Each selected check that trains for the budget (``training_time`` None) gets its share of it
    (``Check.budget_share``, relative to the others selected)."""
    trainers = [check for check in checks if check.training_time is None]
    total = sum(check.budget_share for check in trainers) or 1.0
    return {check.id: budget * check.budget_share / total for check in trainers}


def _notebook_as_file(path: str, progress) -> tuple[str, FileProblem | None, tempfile.TemporaryDirectory | None]:
    """A notebook's agent code written to a .py file: (path to grade, why it cannot be graded, its folder)."""
    if not path.endswith(".ipynb"):
        return path, None, None
    scratch = tempfile.TemporaryDirectory(prefix="grader-notebook-")
    try:
        source, note = notebook.convert(path)
    except notebook.NotebookError as error:
        return path, FileProblem(FILE.notebook(message=str(error)), "the notebook could not be read"), scratch
    converted = os.path.join(scratch.name, os.path.splitext(os.path.basename(path))[0] + ".py")
    with open(converted, "w", encoding="utf-8") as handle:
        handle.write(source)
    if note:
        progress(f"  From the notebook: {note}.")
    return converted, None, scratch


def _describe(sandbox, context: Context, checks: list[Check]) -> FileProblem | None:
    """Ask the child what the file defines (into context.description); why it cannot be graded, or None."""
    outcome = sandbox.call(describe_submission, {"methods": registry.methods(checks)}, timeout=30)
    if not outcome.ok:
        return FileProblem(FILE.not_inspected(message=outcome.error.get("message")), "the file could not be inspected")
    context.description = outcome.value
    if not outcome.value["has_agent"]:
        found = ", ".join(outcome.value["classes"]) or "none"
        return FileProblem(FILE.no_agent(found=found), "the file defines no class Agent")
    return None


def open_submission(sandbox, context: Context, checks: list[Check], progress) -> FileProblem | None:
    """Import the file in its child and ask what it defines; why it cannot be graded, or None."""
    load = sandbox.start()
    problem = load_problem(load) or _describe(sandbox, context, checks)
    if load.get("output_chars", 0) > 0 and context.verbose:
        progress(f"  (importing the file printed {load['output_chars']} characters)")
    return problem


def attempt(check: Check, context: Context, header: str, alongside: Alongside | None, progress) -> Result:
    """One check of a file that could be imported: not attempted, run here, or collected from its child alongside.

    Checks the file defines nothing for, and checks whose precondition says
    they can no longer be earned (``Check.precondition``), are not run; a
    check that falls short through a method whose own check failed says to
    fix that one first.
    """
    start = time.monotonic()
    methods = context.description.get("methods", {})
    not_attempted = None
    if check.method is not None and check.method not in methods:
        result = Result(check.id, check.points).fail(
            ERRORS.no_method(method=check.method, suggestion=suggest(context, check.method)))
        if alongside is not None:
            alongside.cancel()
    else:
        not_attempted = check.precondition(context) if check.precondition else None
        result = _attempted(check, context, header, alongside, progress, not_attempted)
    if alongside is None:
        result.seconds = time.monotonic() - start
    if not (result.passed or not_attempted or result.has(ERRORS.fix_first.id)):
        first = failing_before(context, check, result.facts.get("error"))
        if first:
            result.fail(first)
    if check.afterwards is not None:
        check.afterwards(result, context.results)
    return result


def _attempted(check: Check, context: Context, header: str, alongside: Alongside | None, progress,
               not_attempted: Said | None) -> Result:
    if alongside is not None:
        progress(f"{header} {check.id}: started alongside the checks above")
        result = alongside.finish(progress)
        if not_attempted:  # the same failure again: say where it was found
            result = Result(check.id, check.points, seconds=result.seconds).fail(not_attempted)
        return result
    result = Result(check.id, check.points)
    if not_attempted:
        return result.fail(not_attempted)
    if check.slow:
        progress(f"{header} {check.id}: running")
    run_check(check, context, result)
    return result


class SlowChecks:
    """The slow checks run alongside, each in a child of its own started with the first one."""

    def __init__(self, checks: list[Check], path: str, seed: GraderSeed, budget: float, verbose: bool,
                 deadline: float, sandbox_factory):
        shares = budget_shares(checks, budget)
        self.running: dict[str, Alongside] = {
            check.id: Alongside(check, path, seed, shares.get(check.id, budget), verbose, deadline, sandbox_factory)
            for check in checks if check.slow}

    def begin(self, context: Context, problem: FileProblem | None) -> None:
        """Run those the file defines the method for; cancel the others (and every one when the file has a problem)."""
        methods = context.description.get("methods", {})
        for check_id, alongside in list(self.running.items()):
            if problem is None and (alongside.check.method is None or alongside.check.method in methods):
                alongside.begin(context.description)
            else:
                self.cancel(check_id)

    def get(self, check: Check) -> Alongside | None:
        return self.running.get(check.id)

    def done(self, check: Check) -> None:
        self.running.pop(check.id, None)

    def cancel_hopeless(self, context: Context) -> None:
        """Cancel those that can no longer be earned, for what the checks so far found: do not wait for them."""
        for check_id, alongside in list(self.running.items()):
            if alongside.check.precondition and alongside.check.precondition(context):
                self.cancel(check_id)

    def cancel(self, check_id: str) -> None:
        alongside = self.running.pop(check_id, None)
        if alongside is not None:
            alongside.cancel()

    def cancel_all(self) -> None:
        for check_id in list(self.running):
            self.cancel(check_id)


def plays_network_later(check: Check, later: list[Check]) -> bool:
    """Whether a later check plays the network and runs through the method ``check`` grades."""
    return check.method is not None and any(
        other.plays_network and check.method in other.depends_on for other in later)


def grade(path: str, checks: list[Check], seed: GraderSeed | int, budget: float, verbose: bool, out=None,
          alongside: bool = True, sandbox_factory=Sandbox,
          warm_up=network.warm_up) -> tuple[list[Result], float]:
    """Grade one file; prints the report as it goes. Never raises for anything the file does.

    ``alongside``: run the slow checks in children of their own, next to the
    others (off in batch mode with several jobs, where the cores are already
    busy). ``seed``: a ``grader.seed.GraderSeed`` (a plain integer is one
    that may be printed); a secret one the report does not print. ``sandbox_factory``: what runs the file (the unit
    tests give a scripted one). ``warm_up``: starts what the checks that play
    the network need (``Check.plays_network``), once a method they depend on
    passes its check (None: nothing).
    """
    out = out or sys.stdout
    start = time.monotonic()
    # Every operation of the submission ends by then, so the whole report exists at most time_limit (the budget
    # plus GRADE_MARGIN for a grade with solved) after the start, whatever the file does; the last seconds are
    # for closing its processes.
    deadline = start + time_limit(checks, budget) - CLOSING_TIME

    def progress(line: str) -> None:
        print(line, file=out, flush=True)

    seed = as_grader_seed(seed)
    print(f"Grading {path} ({seed.shown()})", file=out, flush=True)
    path, problem, scratch = _notebook_as_file(path, progress)
    sandbox = sandbox_factory(path, seed.for_child(), registry.operations())
    sandbox.deadline = deadline
    shares = budget_shares(checks, budget)
    context = Context(sandbox, seed, budget, verbose, progress, registry.CHECKS)
    results: list[Result] = []
    slow = SlowChecks(checks if alongside and problem is None and len(checks) > 1 else [], path, seed, budget,
                      verbose, deadline, sandbox_factory)
    try:
        if problem is None:
            problem = open_submission(sandbox, context, checks, progress)
        if problem is not None:
            progress(wrapped(problem.block))
        slow.begin(context, problem)
        for number, check in enumerate(checks, 1):
            header = f"[{number}/{len(checks)}]"
            if problem is not None:
                result = problem.result(check, first=not results)
            else:
                context.budget = shares.get(check.id, budget)
                result = attempt(check, context, header, slow.get(check), progress)
                slow.done(check)
            context.results[check.id] = result
            results.append(result)
            if warm_up is not None and result.passed and plays_network_later(check, checks[number:]):
                warm_up()
                warm_up = None
            slow.cancel_hopeless(context)
            print(f"{header} " + check_block(result, verbose), file=out, flush=True)
    finally:
        slow.cancel_all()
        sandbox.close()
        if scratch is not None:
            scratch.cleanup()
    elapsed = time.monotonic() - start
    print("\n" + summary_table(results), file=out)
    print(f"({elapsed:.1f} s)", file=out)
    print(wrapped(problem.next_step if problem is not None else next_step(results)), file=out, flush=True)
    return results, elapsed


def review_of(results: list[Result], path: str | None, root: str | None = None) -> dict:
    """The review's data for results.json's extra_data (``grader.evidence.review.review_data``), never an
    exception: a file the review cannot read (it raised) gets one flag that says so, for staff, and costs
    no point (the review never does). ``root``: the submission's folder, where it is one (a student's folder), so
    that a link out of it is judged against the folder, not the file."""
    try:
        return review.review_data(results, path, root)
    except Exception as error:  # noqa: BLE001 - the review is extra: whatever the file makes it do, the grade stands
        why = " ".join(f"{type(error).__name__}: {error}".split())[:300]
        return {"flags": [{"kind": REVIEW_FAILED, "why": why}], "seconds": 0.0}
