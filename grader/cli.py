"""``python -m grader``: the command line. It parses the arguments and prints; ``grader.engine`` grades and
``grader.hosting.packaging`` writes what the kit hands out (``bundle``, ``handout``).

``main(argv) -> int`` runs in-process for the tests: 0 on full marks, 1 when
any check falls short, 2 on a usage error (one line, ``python -m grader: error:
...``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
from typing import Callable

from grader import engine, messages, plots, registry, seed
from grader.hosting import actions, batch, class_report, classroom50, designs, gradescope_defaults, leaderboard
from grader.hosting import lms, packaging
from grader.sandbox import containment, runner as sandbox, users
from grader.report import CannotWrite, gradescope, printable_everywhere, write_json
from kitcore.arguments import positive

DEFAULT_SUBMISSION = "agent_template.py"


class Parser(argparse.ArgumentParser):
    """argparse, with a usage error told in one line, ``python -m grader: error: ...``, and exit code 2; the
    usage itself is --help's."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


# argparse types: each turns one argument's text into its value, or says in one line why it cannot
# (argparse prints "python -m grader: error: argument --budget: must be ...").

positive_seconds = positive(float, "a positive number of seconds", name="positive_seconds", refuse_unreadable=True)
"""A training budget: a positive, finite number of seconds."""
positive_int = positive(int, "a positive integer", name="positive_int", refuse_unreadable=True)
"""A count such as --jobs: a whole number of at least 1."""


def submission_path(text: str) -> str:
    """What can be graded: a .py file, a notebook, or a folder of submissions; it must exist."""
    if not os.path.exists(text):
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    if not os.path.isdir(text) and not text.endswith(batch.CANDIDATE_SUFFIXES):
        raise argparse.ArgumentTypeError(f"{text} is neither a .py file nor a notebook (.ipynb)")
    return text


def file_ending_in(suffix: str) -> Callable[[str], str]:
    """The type of a file to write whose name must end in suffix (any case): --plot's .png, --report's .md."""
    def named(text: str) -> str:
        if not text.lower().endswith(suffix):
            raise argparse.ArgumentTypeError(f"must name a {suffix} file, got {text}")
        return text

    named.__name__ = f"{suffix[1:]}_file"
    return named


def zip_file(text: str) -> str:
    """bundle's --out: Gradescope takes the autograder as a .zip."""
    if not text.endswith(".zip"):
        raise argparse.ArgumentTypeError(f"must name a .zip file, got {text}")
    return text


def handout_destination(text: str) -> str:
    """handout's --out: a .zip, or a folder that is new or empty, so that nothing is overwritten."""
    if text.endswith(".zip"):
        return text
    if os.path.isfile(text):
        raise argparse.ArgumentTypeError(f"{text} is a file: name a folder (or a .zip)")
    if os.path.isdir(text) and any(os.scandir(text)):
        raise argparse.ArgumentTypeError(f"{text} is a folder that is not empty: name a new one, so that nothing "
                                         "is overwritten")
    return text


def build_parser() -> argparse.ArgumentParser:
    """``python -m grader [PATH ...]``: grade files, or a class."""
    ids = registry.check_ids()
    quick = [check.id for check in registry.CHECKS if check.slow]
    parser = Parser(
        prog="python -m grader",
        description="Grade a cross-entropy agent (a .py file defining class Agent) method by method.",
        epilog="For hosting it: python -m grader bundle (Gradescope), handout (the students' kit, a .zip or a "
               "repository; --classroom: a Classroom 50 template), classroom50 (Classroom 50's autograder), and actions "
               "(a plain GitHub Actions workflow); each takes --help.",
    )
    parser.add_argument("paths", nargs="*", metavar="PATH", type=submission_path,
                        help=f"the .py files (or .ipynb notebooks) to grade, or a folder of them "
                             f"(default: {DEFAULT_SUBMISSION})")
    parser.add_argument("--check", action="append", metavar="ID", choices=ids,
                        help="run only this check; repeat for more (ids: " + ", ".join(ids) + ")")
    parser.add_argument("--list", action="store_true", help="list the checks, their points and what each proves")
    parser.add_argument("--markdown", action="store_true", help="with --list: the table in Markdown (the README's)")
    parser.add_argument("--list-messages", action="store_true",
                        help="list every message the grader can say: its id, kind and text")
    parser.add_argument("--quick", action="store_true", help="every check except " + " and ".join(quick))
    parser.add_argument("--seed", type=int, default=None,
                        help=f"the grader's seed (default: ${seed.SEED_VARIABLE}, else {seed.DEFAULT_SEED}); "
                             "same file and seed, same report")
    parser.add_argument("--budget", type=positive_seconds, default=600.0, metavar="SECONDS",
                        help="training time allowed for the solved check (default: 600)")
    parser.add_argument("-v", "--verbose", action="store_true", help="also show what passed and what the code printed")
    parser.add_argument("--seed-file", metavar="PATH",
                        help="read the grader's seed from this file (empty: the default seed): a secret kept out of the "
                             "command line and the environment; the report does not print it")
    parser.add_argument("--json", metavar="PATH", help="write Gradescope's results.json schema to PATH")
    parser.add_argument("--containment", choices=containment.MODES, default=None,
                        help="confine the submissions' code (Linux: Landlock, namespaces, no sockets, limits): auto "
                             "(the default, or $GRADER_CONTAINMENT) uses what the kernel allows and says what it "
                             "does not; required refuses to grade where anything is not contained; off is for "
                             "debugging the grader")
    parser.add_argument("--plot", metavar="PATH.png", type=file_ending_in(".png"),
                        help="draw what the solved check saw of the training (mean and bound per iteration, the "
                             "check-ups, the evaluation) to PATH.png")
    add_class_options(parser.add_argument_group("grading a class (a folder of submissions, or several PATHs)"))
    return parser


def add_class_options(group) -> None:
    """The options of grading a class: the jobs, the CSV, the results, the report and what goes beside it."""
    group.add_argument("--jobs", type=positive_int, default=None,
                       help=f"submissions graded at once (default: what the cores and the memory allow, "
                            f"{batch.default_jobs()} here)")
    group.add_argument("--csv", metavar="PATH", help="write one row per submission: total, points per check, reasons")
    group.add_argument("--json-dir", metavar="DIR", help="write each submission's results.json (and report) here")
    group.add_argument("--resume", action="store_true", help="skip submissions whose result is in --json-dir already")
    group.add_argument("--report", metavar="PATH.md", type=file_ending_in(".md"),
                       help="write what the class got wrong (totals and their histogram, pass rates, the commonest "
                            "mistakes with who made them) and what it built (each design beside how it learned, a "
                            "picture, sentences to read out) as Markdown to PATH.md")
    group.add_argument("--names", action="store_true",
                       help="with --report: name the submissions in what the class built and the leaderboard "
                            "(default: submission 1, 2... for the projector)")
    group.add_argument("--leaderboard", action="store_true",
                       help="the opt-in leaderboard: iterations to solve and the evaluation's mean in each "
                            "results.json's leaderboard field (Gradescope's), each submission's anonymous standing in "
                            "the --report, the class's values (no names) in PATH-leaderboard.json")
    group.add_argument("--roster", metavar="PATH.csv",
                       help="the LMS's own export of the class (Canvas' gradebook, Moodle's grades or participants): "
                            "a submission is a student's when its name is their login, SIS id or email (or its part "
                            "before @), in any case")
    group.add_argument("--lms", choices=lms.KINDS, default=None,
                       help="with --roster: write the grades as this LMS's grade import reads them (default: none)")
    group.add_argument("--lms-out", metavar="PATH.csv", default=None,
                       help="where --lms writes (default: grades-LMS.csv); who is unmatched goes beside it, to "
                            "PATH-unmatched.csv")
    group.add_argument("--lms-assignment", metavar="NAME", default="CartPole",
                       help="the assignment's name in the LMS, its grade column (Canvas: a roster column 'NAME (id)' "
                            "is used as it is) (default: CartPole)")


def add_budget(parser: argparse.ArgumentParser, default: float = 600.0, shown: bool = True) -> None:
    """--budget, as every hosting command takes it: the solved check's training seconds."""
    parser.add_argument("--budget", type=positive_seconds, default=default, metavar="SECONDS",
                        help=f"training seconds for the solved check (default: {default:g})" if shown else
                        argparse.SUPPRESS)


def bundle_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="python -m grader bundle",
        description="Gradescope's autograder zip: the grader, its requirements and a secret seed, fitted to a new "
                    "assignment's limits.")
    parser.add_argument("--out", required=True, metavar="PATH.zip", type=zip_file)
    parser.add_argument("--seed", type=int, default=None,
                        help=f"the instructor's grading seed (default: ${seed.SEED_VARIABLE}, else a new secret one)")
    add_budget(parser, gradescope_defaults.BUDGET)
    parser.add_argument("--alongside", action="store_true",
                        help="grade solved in a second process, alongside the other checks: faster with "
                             f"{gradescope_defaults.ALONGSIDE_CPUS:g} CPU or more, and needs "
                             f"{gradescope_defaults.ALONGSIDE_MEMORY_MB} MB (Gradescope's default is "
                             f"{gradescope_defaults.MEMORY_MB} MB and {gradescope_defaults.CPUS:g} CPU)")
    parser.add_argument("--leaderboard", action="store_true",
                        help="fill results.json's leaderboard (iterations to solve, the evaluation's mean) for "
                             "Gradescope's leaderboard, where students choose pseudonyms (default: off)")
    return parser


def handout_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="python -m grader handout",
        description="The students' kit (no solution): a .zip, or a folder laid out as a repository.")
    parser.add_argument("--out", required=True, metavar="PATH.zip or DIR", type=handout_destination)
    parser.add_argument("--classroom", action="store_true",
                        help="lay it out as a Classroom 50 template repository (its student README section; never "
                             f"{classroom50.RESERVED_WORKFLOW}, which Classroom 50 writes)")
    add_budget(parser, shown=False)  # accepted for old scripts: the handout holds no workflow now
    return parser


COMMANDS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "bundle": bundle_parser, "handout": handout_parser,
    "classroom50": classroom50.build_parser, "actions": actions.build_parser}
OWN_MAIN = {"classroom50": classroom50.main, "actions": actions.main}
"""Commands that check and write what they were asked themselves (given the grader's sources to ship)."""
"""``python -m grader COMMAND ...``: what the kit hands out. A first argument that is none of these is a PATH."""


def list_checks(markdown: bool = False) -> str:
    """``--list``: each check's id, points and what it proves, and the total; with ``markdown``, the README's
    table."""
    total = sum(check.points for check in registry.CHECKS)
    if markdown:
        lines = ["| id | points | what it proves |", "|---|---|---|"]
        lines += [f"| `{check.id}` | {check.points:g} | {markdown_cell(check.summary)} |" for check in registry.CHECKS]
        lines.append(f"| total | {total:g} | |")
        return "\n".join(lines)
    lines = [f"{'id':<17}{'points':>6}  what it proves"]
    lines += [f"{check.id:<17}{check.points:>6g}  {check.summary}" for check in registry.CHECKS]
    lines.append(f"{'total':<17}{total:>6g}")
    return "\n".join(lines)


def markdown_cell(text: str) -> str:
    """Text that stays in its table cell: a '|' would end it."""
    return text.replace("|", "\\|")


def in_batch_mode(arguments: argparse.Namespace) -> bool:
    """Several submissions (or a folder), or a class's outputs asked for: graded as a class."""
    return (len(arguments.paths) > 1 or any(os.path.isdir(path) for path in arguments.paths)
            or bool(arguments.csv or arguments.json_dir or arguments.jobs or arguments.lms))


def combination_problem(arguments: argparse.Namespace) -> str | None:
    """Why these flags cannot go together (each is fine alone), or None."""
    batch_mode = in_batch_mode(arguments)
    if arguments.json and batch_mode:
        return "--json writes one submission's results; for several, use --json-dir DIR"
    if arguments.resume and not arguments.json_dir:
        return "--resume needs --json-dir, where the finished results are"
    if arguments.plot and batch_mode:
        return ("--plot draws one submission's training; in a batch, each picture goes beside its results.json in "
                "--json-dir DIR")
    if arguments.report and not batch_mode:
        return "--report is the report of a class: give a folder of submissions (or several files)"
    if arguments.names and not arguments.report:
        return "--names names the submissions in the --report: give --report PATH.md"
    if bool(arguments.lms) != bool(arguments.roster):
        return "--lms and --roster go together: the roster says who each submission is, --lms which LMS to write for"
    if arguments.leaderboard and not (batch_mode or arguments.json):
        return "--leaderboard fills a results.json: give --json PATH, or grade a class"
    return None


def class_extras(arguments: argparse.Namespace, parser: argparse.ArgumentParser) -> class_report.Extras:
    """What the class report adds and the batch writes beside it; the roster read now, so that a roster that
    cannot be read is a usage error before anything is graded."""
    roster = None
    if arguments.roster:
        try:
            roster = lms.read_roster(arguments.roster)
        except lms.RosterError as error:
            parser.error(str(error))
    return class_report.Extras(names=arguments.names, leaderboard=arguments.leaderboard, roster=roster,
                               lms=arguments.lms, lms_out=arguments.lms_out or f"grades-{arguments.lms}.csv",
                               assignment=arguments.lms_assignment)


def parse_grading(argv: list[str]) -> argparse.Namespace:
    """The grading command line, checked as a whole: the paths (agent_template.py when none) and ``seed``
    resolved. A problem exits through argparse (SystemExit 2, after its one-line error)."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    if arguments.markdown and not arguments.list:
        parser.error("--markdown formats --list's table: give both")
    if arguments.list or arguments.list_messages:
        return arguments
    try:
        arguments.paths = arguments.paths or [submission_path(DEFAULT_SUBMISSION)]
    except argparse.ArgumentTypeError as error:
        parser.error(str(error))
    problem = combination_problem(arguments)
    if problem:
        parser.error(problem)
    try:
        arguments.seed = seed.from_command_line(arguments.seed, arguments.seed_file)
    except seed.SeedError as error:
        parser.error(str(error))
    arguments.extras = class_extras(arguments, parser)
    return arguments


_PARSING = threading.Lock()


def main(argv: list[str] | None = None, out=None, err=None) -> int:
    """The command line; ``out`` and ``err`` default to sys.stdout and sys.stderr."""
    out = out or sys.stdout
    err = err or sys.stderr
    printable_everywhere(out)
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    if command in OWN_MAIN:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):  # argparse's --help and errors
            return OWN_MAIN[command](argv, out, err, packaging.grader_files)
    try:
        # argparse's --help and errors; one call at a time, since sys.stdout is the process's: grades run side by
        # side in one process (the catalogue's) would otherwise restore each other's and leave one in place
        with _PARSING, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            arguments = parse_command(command, argv[1:]) if command else parse_grading(argv)
    except SystemExit as exit_request:  # argparse has printed --help, or a one-line error
        return int(exit_request.code or 0)
    if command:
        for line in hand_out(command, arguments):
            print(line, file=out)
        return 0
    if arguments.list or arguments.list_messages:
        print(list_checks(arguments.markdown) if arguments.list else messages.listing(registry.message_tables()),
              file=out)
        return 0
    return grade(arguments, selected_checks(arguments), out, err)


def selected_checks(arguments) -> list:
    if arguments.check:
        return [check for check in registry.CHECKS if check.id in arguments.check]
    if arguments.quick:
        return [check for check in registry.CHECKS if not check.slow]
    return list(registry.CHECKS)


def grade(arguments: argparse.Namespace, checks: list, out, err=None) -> int:
    """Grade the paths (as a class in batch mode); the exit code: 0 when every check earned all its points, 2 when
    --containment required cannot be had here or a file asked for could not be written (said in one line)."""
    containment.set_mode(arguments.containment)
    contained = sandbox.containment_summary()
    if contained["mode"] == "required" and contained["not_contained"]:
        print(f"python -m grader: error: --containment required, and here "
              f"{contained['summary'][len('Containment: '):]}", file=err or sys.stderr)
        return 2
    # A student's report opens with one short line (and root's warning in one line); -v, the JSON and a TA's batch
    # have the whole.
    whole = arguments.verbose or in_batch_mode(arguments)
    users.tell_warnings_whole(whole)
    print(contained["summary"] if whole else contained["short"], file=out, flush=True)
    short = arguments.seed.warning()
    if short:
        print(f"grader: warning: {short}", file=err or sys.stderr, flush=True)
    if in_batch_mode(arguments):
        return batch.grade_batch(arguments.paths, checks, arguments.seed, arguments.budget,
                                 arguments.jobs or batch.default_jobs(), arguments.csv, arguments.json_dir,
                                 arguments.resume, out, arguments.report, contained, arguments.extras)
    all_full, unwritten = True, False
    for path in arguments.paths:
        results, elapsed = engine.grade(path, checks, arguments.seed, arguments.budget, arguments.verbose, out=out)
        all_full = all_full and all(result.passed for result in results)
        if arguments.json:
            data = gradescope(results, elapsed, header=f"Graded {os.path.basename(path)}")
            # for the instructor (Gradescope's field for it): what was contained, and what to review
            data["extra_data"] = {"containment": contained, "review": engine.review_of(results, path),
                                  "design": designs.read(results)}
            if arguments.leaderboard:
                data["leaderboard"] = leaderboard.entries(data["extra_data"]["design"])
            try:
                write_json(arguments.json, data)
            except CannotWrite as error:
                print(f"python -m grader: error: {error}", file=err or sys.stderr)
                unwritten = True
        if arguments.plot:
            try:
                drawn = plots.plot_training_of(results, arguments.plot, os.path.basename(path))
            except CannotWrite as error:
                print(f"python -m grader: error: {error}", file=err or sys.stderr)
                unwritten = True
                continue
            print(f"Wrote {arguments.plot}: the training the solved check saw." if drawn else
                  f"No plot: the solved check did not train this agent (nothing written to {arguments.plot}).",
                  file=out)
    return 2 if unwritten else 0 if all_full else 1


def parse_command(command: str, argv: list[str]) -> argparse.Namespace:
    """``bundle`` or ``handout``'s arguments, checked as a whole (SystemExit 2 on a problem)."""
    parser = COMMANDS[command]()
    arguments = parser.parse_args(argv)
    if command == "bundle":
        try:
            arguments.seed = seed.for_bundle(arguments.seed)
        except seed.SeedError as error:
            parser.error(str(error))
    return arguments


def hand_out(command: str, arguments: argparse.Namespace) -> list[str]:
    """Write what ``command`` hands out; what was written, one line each."""
    if command == "bundle":
        short = seed.short_secret(arguments.seed) if arguments.seed is not None else None
        written = packaging.bundle(arguments.out, arguments.seed, arguments.budget, arguments.alongside,
                                   arguments.leaderboard)
        return [written, *([f"warning: {short}"] if short else [])]
    return [packaging.handout(arguments.out, arguments.classroom, arguments.budget)]
