"""What the child reports, as the grader reads it: its messages cleaned into known shapes (nothing it sends
makes the grader raise), and ``Outcome``, what one operation came to, with the errors the parent itself names
(a timeout, a death, the grade's deadline, garbage on the pipe)."""

from __future__ import annotations

import dataclasses
from typing import Any


def as_text(value, most: int = 20_000) -> str:
    return value[:most] if isinstance(value, str) else ("" if value is None else repr(value)[:most])


def as_number(value, default: float = 0.0) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else default


def clean_error(error) -> dict | None:
    """An error as the checks read it (str fields, a list of function names...), whatever the child sent."""
    if error is None:
        return None
    if not isinstance(error, dict):
        return {"kind": "protocol", "type": "ProtocolError", "traceback": "",
                "message": "the submission's process sent an error that is not one"}
    cleaned = {key: as_text(error.get(key, ""), 4000) for key in ("type", "kind", "message", "traceback")}
    cleaned["kind"] = cleaned["kind"] or "error"
    cleaned["in_student_code"] = bool(error.get("in_student_code", False))
    functions = error.get("functions", [])
    cleaned["functions"] = [as_text(name, 200) for name in functions[:50]] if isinstance(functions, list) else []
    cleaned["line"] = as_text(error.get("line", ""), 2000)  # the student's line where it happened, as text
    attribute = error.get("attribute")
    if isinstance(attribute, dict):
        of = attribute.get("of", [])
        cleaned["attribute"] = {"name": as_text(attribute.get("name", ""), 200),
                                "of": [as_text(name, 200) for name in of[:50]] if isinstance(of, list) else []}
    syntax = error.get("syntax")
    if isinstance(syntax, dict):
        line = syntax.get("line")
        cleaned["syntax"] = {"line": line if isinstance(line, int) and not isinstance(line, bool) else None,
                             "text": as_text(syntax.get("text", ""), 2000),
                             "msg": as_text(syntax.get("msg", ""), 2000)}
    return cleaned


def clean_report(report) -> dict | None:
    """The fields of a child's "ready" or "result" message, each of the type the grader reads; None if it is not
    a dict at all."""
    if not isinstance(report, dict):
        return None
    cleaned = {"seconds": as_number(report.get("seconds")), "output": as_text(report.get("output", "")),
               "output_chars": int(as_number(report.get("output_chars")))}
    if "value" in report:
        cleaned["value"] = report["value"]
    if report.get("error") is not None:
        cleaned["error"] = clean_error(report["error"])
    if report.get("init_failure") is not None:
        cleaned["init_failure"] = clean_error(report["init_failure"])
    counts = report.get("counts")
    if isinstance(counts, dict):
        cleaned["counts"] = {key: as_number(counts.get(key)) for key in ("steps", "fits", "seconds")}
        cleaned["counts"]["steps"], cleaned["counts"]["fits"] = (int(cleaned["counts"]["steps"]),
                                                                 int(cleaned["counts"]["fits"]))
    return cleaned


def shape(message) -> tuple | None:
    """The message as (kind, ...) with each part of the type its kind needs, or None: a malformed message."""
    if not isinstance(message, (tuple, list)) or not message or not isinstance(message[0], str):
        return None
    kind = message[0]
    if kind in ("ready", "result") and len(message) == 2:
        report = clean_report(message[1])
        return None if report is None else (kind, report)
    if kind == "contained" and len(message) == 2 and isinstance(message[1], dict):
        return message[0], message[1]
    if (kind == "env" and len(message) == 4 and isinstance(message[1], int) and isinstance(message[2], str)
            and isinstance(message[3], list)):
        return tuple(message)
    return None


PROTOCOL = {"kind": "protocol", "type": "ProtocolError", "traceback": ""}


@dataclasses.dataclass
class Outcome:
    """What one operation came to: a value, or the reason there is none."""

    value: Any = None
    error: dict | None = None
    seconds: float = 0.0
    output: str = ""
    output_chars: int = 0
    init_failure: dict | None = None
    """Why the student's __init__ failed, when the operation's agent had to be built without it."""

    @property
    def ok(self) -> bool:
        return self.error is None


def result_of(result: dict) -> Outcome:
    """The Outcome of a child's "result" message (cleaned by ``shape``)."""
    return Outcome(value=result.get("value"), error=result.get("error"), seconds=result["seconds"],
                   output=result["output"], output_chars=result["output_chars"],
                   init_failure=result.get("init_failure"))


def failed_import(message: Outcome, seconds: float, timeout: float) -> dict:
    """The import report of a child that died or hung while importing (``message``: what the parent saw)."""
    kind = message.error["kind"]
    what = {"timeout": f"importing the file did not finish within {timeout:.0f} s",
            "died": message.error["message"].replace("the process", "importing the file")}.get(
        kind, "importing the file: " + message.error["message"])
    return {"error": {"type": kind, "kind": "import_" + kind, "message": what, "traceback": ""},
            "seconds": seconds, "output": "", "output_chars": 0}


def unexpected_import(kind: str, seconds: float) -> dict:
    """The import report of a child that sent another message (``kind``) where its import report belongs."""
    return {"error": {"type": "ProtocolError", "kind": "import_protocol", "traceback": "",
                      "message": f"importing the file: its process sent an unexpected message "
                                 f"({kind!r}) instead of its import report"},
            "seconds": seconds, "output": "", "output_chars": 0}


DEADLINE = {"kind": "deadline", "type": "Deadline", "traceback": "",
            "message": "stopped at the grade's time limit (120 s, plus the training budget when solved is graded, "
                       "or train's 150 s without it), so that the report is complete in time"}
"""Why an operation did not run, or was stopped: the grade's deadline came first."""


def exit_hint(code: int | None) -> str:
    if code is None:
        return ""
    if code < 0:
        return f" (killed by signal {-code}: a crash in native code, or out of memory)"
    return " (os._exit() or a crash)"
