"""``python -m grader``: the command line. It parses the arguments and prints; ``grader.engine`` grades.

``main(argv) -> int`` runs in-process for the tests: 0 on full marks, 1 when
any check falls short, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import os
import sys

from grader import batch, containment, engine, packaging, plots, registry, sandbox
from grader.check import short_secret
from grader.report import gradescope, printable_everywhere, write_json


class UsageError(Exception):
    pass


def build_parser() -> argparse.ArgumentParser:
    ids = registry.check_ids()
    quick = [check.id for check in registry.CHECKS if check.slow]
    parser = argparse.ArgumentParser(
        prog="python -m grader",
        description="Grade a cross-entropy agent (a .py file defining class Agent) method by method.",
        epilog="For hosting it: python -m grader bundle (Gradescope), handout (the students' kit, a .zip or a "
               "repository) and classroom (GitHub Classroom's workflow); each takes --help.",
    )
    parser.add_argument("paths", nargs="*", metavar="PATH", default=None,
                        help="the .py files (or .ipynb notebooks) to grade (default: agent_template.py)")
    parser.add_argument("--check", action="append", metavar="ID", choices=ids,
                        help="run only this check; repeat for more (ids: " + ", ".join(ids) + ")")
    parser.add_argument("--list", action="store_true", help="list the checks, their points and what each proves")
    parser.add_argument("--quick", action="store_true", help="every check except " + " and ".join(quick))
    parser.add_argument("--seed", type=int, default=None,
                        help=f"the grader's seed (default: ${sandbox.SEED_VARIABLE}, else {engine.DEFAULT_SEED}); "
                             "same file and seed, same report")
    parser.add_argument("--budget", type=float, default=600.0, metavar="SECONDS",
                        help="training time allowed for the solved check (default: 600)")
    parser.add_argument("-v", "--verbose", action="store_true", help="also show what passed and what the code printed")
    parser.add_argument("--seed-file", metavar="PATH",
                        help="read the grader's seed from this file (empty: the default seed); GitHub Classroom's "
                             "workflow writes its secret there, where a step's environment cannot carry it")
    parser.add_argument("--json", metavar="PATH", help="write Gradescope's results.json schema to PATH")
    parser.add_argument("--containment", choices=containment.MODES, default=None,
                        help="confine the submissions' code (Linux: Landlock, namespaces, no sockets, limits): auto "
                             "(the default, or $GRADER_CONTAINMENT) uses what the kernel allows and says what it "
                             "does not; required refuses to grade where anything is not contained; off is for "
                             "debugging the grader")
    parser.add_argument("--plot", metavar="PATH.png",
                        help="draw what the solved check saw of the training (mean and bound per iteration, the "
                             "check-ups, the evaluation) to PATH.png")
    group = parser.add_argument_group("grading a class (a folder of submissions, or several PATHs)")
    group.add_argument("--jobs", type=int, default=None,
                       help=f"submissions graded at once (default: what the cores and the memory allow, "
                            f"{batch.default_jobs()} here)")
    group.add_argument("--csv", metavar="PATH", help="write one row per submission: total, points per check, reasons")
    group.add_argument("--json-dir", metavar="DIR", help="write each submission's results.json (and report) here")
    group.add_argument("--resume", action="store_true", help="skip submissions whose result is in --json-dir already")
    group.add_argument("--report", metavar="PATH.md",
                       help="write what the class got wrong (totals and their histogram, pass rates, the commonest "
                            "mistakes with who made them) as Markdown to PATH.md")
    return parser


def list_checks() -> str:
    lines = [f"{'id':<17}{'points':>6}  what it proves"]
    for check in registry.CHECKS:
        lines.append(f"{check.id:<17}{check.points:>6g}  {check.summary}")
    lines.append(f"{'total':<17}{sum(c.points for c in registry.CHECKS):>6g}")
    return "\n".join(lines)


def resolve_seed(seed: int | None, seed_file: str | None = None) -> int:
    """--seed, else --seed-file's contents, else $GRADER_SEED; where that is empty, the default seed."""
    if seed is not None:
        return seed
    if seed_file is not None:
        try:
            with open(seed_file, encoding="utf-8") as handle:
                text, source = handle.read().strip(), f"the seed file {seed_file}"
        except OSError as error:
            raise UsageError(f"cannot read the seed file {seed_file}: {error.strerror}") from error
    else:
        text, source = os.environ.get(sandbox.SEED_VARIABLE, "").strip(), f"${sandbox.SEED_VARIABLE}"
    if not text:
        return engine.DEFAULT_SEED
    try:
        return int(text)
    except ValueError as error:
        raise UsageError(f"{source} must hold an integer, got {text[:20]!r}") from error


def validate_path(path: str) -> None:
    if not os.path.exists(path):
        raise UsageError(f"no such file: {path}")
    if os.path.isdir(path):
        return  # a folder of submissions
    if not path.endswith((".py", ".ipynb")):
        raise UsageError(f"{path} is neither a .py file nor a notebook (.ipynb)")


def selected_checks(arguments) -> list:
    if arguments.check:
        return [check for check in registry.CHECKS if check.id in arguments.check]
    if arguments.quick:
        return [check for check in registry.CHECKS if not check.slow]
    return list(registry.CHECKS)


def main(argv: list[str] | None = None, out=None, err=None) -> int:
    """The command line; ``out`` and ``err`` default to sys.stdout and sys.stderr."""
    out = out or sys.stdout
    err = err or sys.stderr
    printable_everywhere(out)
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in packaging.COMMANDS:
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
        if arguments.plot and batch_mode:
            raise UsageError("--plot draws one submission's training; in a batch, each picture goes beside its "
                             "results.json in --json-dir DIR")
        if arguments.report and not batch_mode:
            raise UsageError("--report is the report of a class: give a folder of submissions (or several files)")
        for option, suffix in (("plot", ".png"), ("report", ".md")):
            value = getattr(arguments, option)
            if value and not value.lower().endswith(suffix):
                raise UsageError(f"--{option} must name a {suffix} file, got {value}")
        seed = resolve_seed(arguments.seed, arguments.seed_file)
    except UsageError as error:
        print(f"python -m grader: error: {error}", file=err)
        return 2
    containment.set_mode(arguments.containment)
    contained = sandbox.containment_summary()
    if contained["mode"] == "required" and contained["not_contained"]:
        print(f"python -m grader: error: --containment required, and here {contained['summary'][len('Containment: '):]}",
              file=err)
        return 2
    print(contained["summary"], file=out, flush=True)
    secret = arguments.seed is None and seed != engine.DEFAULT_SEED
    short = short_secret(seed) if secret else None
    if short:
        print(f"grader: warning: {short}", file=err, flush=True)
    checks = selected_checks(arguments)
    if batch_mode:
        return batch.grade_batch(paths, checks, seed, arguments.budget, arguments.jobs or batch.default_jobs(),
                                 arguments.csv, arguments.json_dir, arguments.resume, out, arguments.report)
    all_full = True
    for path in paths:
        results, elapsed = engine.grade(path, checks, seed, arguments.budget, arguments.verbose, out=out,
                                        secret_seed=secret)
        all_full = all_full and all(result.passed for result in results)
        if arguments.json:
            data = gradescope(results, elapsed, header=f"Graded {os.path.basename(path)}")
            data["extra_data"] = {"containment": contained}  # for the instructor (Gradescope's field for it)
            write_json(arguments.json, data)
        if arguments.plot:
            drawn = plots.plot_training_of(results, arguments.plot, os.path.basename(path))
            print(f"Wrote {arguments.plot}: the training the solved check saw." if drawn else
                  f"No plot: the solved check did not train this agent (nothing written to {arguments.plot}).",
                  file=out)
    return 0 if all_full else 1
