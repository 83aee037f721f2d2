"""The grader's report: the text a student reads, and Gradescope's results.json."""

from __future__ import annotations

import json
import os
import secrets
import sys
import textwrap

from grader.check import Result
from kitcore.sparkline import SPARKS


def printable_everywhere(stream) -> None:
    """Let a console that cannot show the sparklines' blocks (a legacy Windows code page) show '?' instead
    of the grader stopping at a UnicodeEncodeError."""
    encoding = getattr(stream, "encoding", None)
    if not encoding or not hasattr(stream, "reconfigure"):
        return
    try:
        (SPARKS + "…").encode(encoding)
    except (UnicodeEncodeError, LookupError):
        stream.reconfigure(errors="replace")


def _points(value: float) -> str:
    return f"{value:g}"


def check_block(result: Result, verbose: bool) -> str:
    """One check: PASS/FAIL, points, time, then what went wrong (and, with -v, what went right)."""
    status = "PASS" if result.passed else "FAIL"
    head = f"{status}  {result.id:<16} {_points(result.score):>4}/{_points(result.max_score):<3} ({result.seconds:.1f} s)"
    lines = [head]
    for line in result.lines:
        lines.append(_indent(line))
    if verbose:
        for line in result.details:
            lines.append(_indent(line))
        if result.output.strip():
            lines.append(_indent("Your code printed:\n" + result.output.rstrip()[:2000]))
    return "\n".join(lines)


def _indent(text: str) -> str:
    wrapped = []
    for paragraph in text.split("\n"):
        if paragraph.startswith("  "):  # traceback lines keep their layout
            wrapped.append("      " + paragraph)
        else:
            wrapped.extend(textwrap.wrap(paragraph, width=100, initial_indent="      ",
                                         subsequent_indent="        ") or [""])
    return "\n".join(wrapped)


def wrapped(text: str) -> str:
    """A message at the report's width; lines that start with spaces (the student's code) keep their layout."""
    lines = []
    for paragraph in text.split("\n"):
        if paragraph.startswith(" "):
            lines.append(paragraph)
        else:
            lines.extend(textwrap.wrap(paragraph, width=100, subsequent_indent="  ") or [""])
    return "\n".join(lines)


def summary_table(results: list[Result]) -> str:
    rows = [f"{'check':<18}{'result':<8}{'points':>9}{'time':>9}", "-" * 44]
    for result in results:
        rows.append(f"{result.id:<18}{'PASS' if result.passed else 'FAIL':<8}"
                    f"{_points(result.score) + '/' + _points(result.max_score):>9}{result.seconds:>8.1f}s")
    rows.append("-" * 44)
    total = sum(r.score for r in results)
    maximum = sum(r.max_score for r in results)
    rows.append(f"{'total':<26}{_points(total) + '/' + _points(maximum):>9}")
    return "\n".join(rows)


THROUGH = ("error.fix-first", "error.depends-on-failing")
"""Messages that say a check fell short through another check's method (its ``check`` value): the next step is
that one."""
BLOCKERS = ("error.no-method",)
"""A method that does not exist: what calls it cannot work either, so it comes first."""
MINOR = ("init.size-not-int", "init.numpy-int-arguments")
"""Right but not as the contract words it (numpy.int64 sizes): told in its check, never the next step while a
problem of its check or another one is there."""


def _minor_only(result: Result) -> bool:
    problems = [said for said in result.said if said.kind == "problem"]
    return bool(problems) and all(said.id in MINOR for said in problems)


def failing_through(result: Result, results: list[Result]) -> Result | None:
    """The earlier check ``result`` falls short through (it said "fix X first" of a check that fails here), or
    None."""
    failing = {other.id: other for other in results if not other.passed and other is not result}
    named = [said.values.get("check") for said in result.said if said.id in THROUGH]
    return next((failing[check_id] for check_id in named if check_id in failing), None)


def next_step(results: list[Result]) -> str:
    """One line: the first check in the template's TODO order (``results``' order, the report's) that falls short,
    a missing method first and a minor point only when nothing else is left; where that check falls short only
    through another one, that one, and the line says which checks fall short through it. Its hint, else its
    problem (read by the id and kind of each message said, never by its words)."""
    short = [result for result in results if not result.passed]
    if not short:
        return "Next step: none, every check passed."
    chosen = min(short, key=lambda result: (_minor_only(result), not result.has(*BLOCKERS), results.index(result)))
    seen = {chosen.id}
    while (earlier := failing_through(chosen, results)) is not None and earlier.id not in seen:
        chosen = earlier
        seen.add(chosen.id)
    major = [said for said in chosen.said if said.id not in MINOR] or chosen.said
    said = next((item for item in major if item.kind == "hint"), None) or next(
        (item for item in major if item.kind == "problem"), None)
    text = said.text if said is not None else "see its report above"
    text = " ".join(text.split("\n")[0].split())
    if len(text) > 200:  # whole sentences where they fit
        cut = text.rfind(". ", 0, 200)
        text = text[:cut + 1] if cut > 60 else text[:197] + "..."
    behind = [result.id for result in short if result is not chosen and failing_through(result, results) is chosen]
    also = f" ({_listed(behind)} {'fails' if len(behind) == 1 else 'fail'} through it too)" if behind else ""
    return f"Next step: fix {chosen.id}: {text}{also}"


def _listed(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def plain(value):
    """A message's value as JSON can hold it (a NumPy number as a number, anything else as text)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [plain(item) for item in value]
    try:
        return value.item()  # a NumPy scalar
    except (AttributeError, ValueError):
        return str(value)


def said_data(result: Result) -> list[dict]:
    """What a check said, by id and values (the student's own code left out): for --resume and the class report."""
    return [{"id": said.id, "values": {name: plain(value) for name, value in said.values.items()}}
            for said in result.said if said.kind != "code"]


OUTPUT_FORMATS = {"output_format": "text", "test_output_format": "text", "test_name_format": "text"}
"""How Gradescope shows results.json's words: as plain text, never as HTML or Markdown (its default,
``simple_format``, lets some HTML through), since they quote the student's code, exceptions and file names."""


def gradescope(results: list[Result], execution_time: float, header: str = "") -> dict:
    """Gradescope's autograder results.json schema: one test per check, named by its id, every output plain text
    (``OUTPUT_FORMATS``: Gradescope escapes it, so a student's words are shown, never rendered)."""
    tests = []
    for result in results:
        output = "\n".join([*result.lines, *result.details])
        tests.append({
            "name": result.id,
            "score": result.score,
            "max_score": result.max_score,
            "status": "passed" if result.passed else "failed",
            "output": output,
            "output_format": "text",
            "execution_time": round(result.seconds, 3),
            "extra_data": {"said": said_data(result)},
        })
    return {
        "score": sum(r.score for r in results),
        "max_score": sum(r.max_score for r in results),
        "execution_time": round(execution_time, 3),
        "output": header,
        **OUTPUT_FORMATS,
        "tests": tests,
    }


class CannotWrite(OSError):
    """A file the grader writes could not be written; the message names it and says why, for the user."""


def write_text(path: str, text: str) -> None:
    """``text`` (UTF-8) at ``path``, through ``write_bytes``: no symbolic link followed, never half a file."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str, data: dict) -> None:
    """``data`` as JSON at ``path``, through ``write_bytes``: no symbolic link followed, never half a file."""
    write_text(path, json.dumps(data, indent=2))


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` without following a symbolic link: into a new file beside it (created, never
    opened if it exists), renamed over ``path`` at once. A link planted at ``path`` (by a submission's process,
    say) is replaced, its target untouched, and a warning says so; a reader never sees half a file. Every file
    the grader writes for the user goes through here. CannotWrite (a one-line reason) when it cannot be written."""
    folder, name = os.path.split(os.path.abspath(path))
    temporary = f".{name}.{secrets.token_hex(8)}.tmp"
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
    posix = os.name == "posix"  # POSIX: the folder opened once, the file made and renamed relative to it
    try:
        directory = os.open(folder, os.O_RDONLY | os.O_DIRECTORY) if posix else None
    except OSError as error:
        raise CannotWrite(f"could not write {path}: its folder {folder}: {error.strerror or error}") from None
    link = None
    try:
        where = temporary if posix else os.path.join(folder, temporary)
        try:
            link = os.readlink(name, dir_fd=directory) if posix else (
                os.readlink(path) if os.path.islink(path) else None)
        except OSError:
            link = None  # not a link (or nothing there)
        try:
            descriptor = os.open(where, flags, 0o666, dir_fd=directory)
        except OSError as error:
            raise CannotWrite(f"could not write {path}: {error.strerror or error}") from None
        try:
            with os.fdopen(descriptor, "wb") as handle:
                handle.write(data)
            if posix:
                os.rename(temporary, name, src_dir_fd=directory, dst_dir_fd=directory)
            else:
                os.replace(where, os.path.join(folder, name))
        except BaseException as error:
            try:
                os.unlink(where, dir_fd=directory)
            except OSError:
                pass
            if isinstance(error, OSError):
                raise CannotWrite(f"could not write {path}: {error.strerror or error}") from None
            raise
    finally:
        if directory is not None:
            os.close(directory)
    if link is not None:
        print(f"grader: warning: {path} was a symbolic link (to {link}): replaced by the grader's file, the link "
              "not followed and its target left as it was", file=sys.stderr, flush=True)

