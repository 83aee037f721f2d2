"""Grades into the LMS: a roster (the CSV the LMS itself exports) maps the class's submissions to students, and a CSV
the LMS's grade import accepts is written (``--roster PATH --lms canvas|moodle``).

Matching: a submission's name (its file's name without the suffix, or its
folder's name, as the batch names it) is compared, case-insensitively and
with spaces at either end ignored, with each roster student's login (Canvas'
``SIS Login ID``, Moodle's ``Username``), SIS id (``SIS User ID``,
``ID number``), Canvas' numeric ``ID``, email address and the email's local
part (before the ``@``). A submission that matches one student is theirs; one
that matches several, or none, is listed and never guessed; a student with no
submission is listed too, and their grade cell left empty (the LMS then leaves
their grade as it is). The lists are printed and written beside the CSV
(PATH-unmatched.csv): nothing is dropped.

Canvas (its Gradebook import): the columns ``Student``, ``ID``, ``SIS User
ID``, ``SIS Login ID``, ``Section``, then the assignment's column, named
"Name (id)" as Canvas' own export names it (a column without the id makes a
new assignment), and a ``Points Possible`` row before the students. Moodle
(its CSV grade import): one row per student with ``First name``, ``Last
name``, ``ID number``, ``Email address`` and the grade column, which the import
maps ("Map from" Email address to "useremail", or ID number to
"useridnumber"); the grade is in points.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import re

from grader.report import write_text

KINDS = ("canvas", "moodle")
CANVAS_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")
MOODLE_COLUMNS = ("First name", "Last name", "ID number", "Email address")
POINTS_POSSIBLE = "Points Possible"
IDENTIFIERS = {"login": ("sis login id", "login id", "username", "login", "user name", "github username"),
               "sis": ("sis user id", "id number", "idnumber", "student id", "student number", "matriculation number"),
               "id": ("id",),
               "email": ("email address", "email", "e-mail", "e-mail address")}
"""The roster's columns a submission's name is matched against, by what they hold (headers read case-insensitively)."""
NAMES = {"student": ("student", "name", "full name"), "first": ("first name", "firstname"),
         "last": ("last name", "surname", "lastname"), "section": ("section", "group", "groups")}


class RosterError(ValueError):
    """The roster cannot be read as one: the message says why, in one line."""


@dataclasses.dataclass
class Student:
    fields: dict
    """What the roster says of them, by what it is (student, first, last, section, login, sis, id, email)."""
    row: dict
    """Their row as the roster has it (its own headers)."""

    def keys(self) -> set[str]:
        """What a submission's name may be to be theirs (lowercased)."""
        found = {self.fields.get(kind, "") for kind in ("login", "sis", "id", "email")}
        email = self.fields.get("email", "")
        if "@" in email:
            found.add(email.split("@", 1)[0])
        return {key.strip().lower() for key in found if key and key.strip()}

    def shown(self) -> str:
        name = self.fields.get("student") or " ".join(part for part in (self.fields.get("first"),
                                                                         self.fields.get("last")) if part)
        ids = ", ".join(self.fields[kind] for kind in ("login", "sis", "email") if self.fields.get(kind))
        return f"{name or 'no name'} ({ids or 'no identifier'})"


@dataclasses.dataclass
class Roster:
    students: list[Student]
    headers: list[str]


def _column(headers: list[str], wanted: tuple[str, ...]) -> str | None:
    lowered = {header.strip().lower(): header for header in headers}
    return next((lowered[name] for name in wanted if name in lowered), None)


def read_roster(path: str) -> Roster:
    """The students of a roster CSV (Canvas' Gradebook export, Moodle's grade export or participants, or any CSV
    with one of the identifier columns); Canvas' Points Possible row is skipped. RosterError when it has none."""
    try:
        with open(path, encoding="utf-8-sig", newline="") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as error:
        raise RosterError(f"cannot read the roster {path}: {getattr(error, 'strerror', None) or error}") from None
    reader = csv.DictReader(io.StringIO(text))
    headers = [header for header in reader.fieldnames or [] if header is not None]
    columns = {kind: _column(headers, names) for kind, names in {**IDENTIFIERS, **NAMES}.items()}
    if not any(columns[kind] for kind in IDENTIFIERS):
        raise RosterError(f"the roster {path} has no column to match submissions by: it needs one of "
                          + ", ".join(sorted({name for names in IDENTIFIERS.values() for name in names})))
    students = []
    for row in reader:
        fields = {kind: (row.get(column) or "").strip() for kind, column in columns.items() if column}
        if POINTS_POSSIBLE.lower() in " ".join(fields.values()).lower() or not any(fields.values()):
            continue  # Canvas' second row, or an empty line
        students.append(Student(fields, row))
    return Roster(students, headers)


def match(rows: list[dict], roster: Roster) -> dict:
    """{"pairs": [(student, row)], "unmatched": [(row, why)], "missing": [student]}, in the roster's and the
    class's order."""
    owners: dict[str, list[Student]] = {}
    for student in roster.students:
        for key in student.keys():
            owners.setdefault(key, []).append(student)
    pairs, unmatched, taken = [], [], {}
    for row in rows:
        found = owners.get(row["name"].strip().lower(), [])
        if len(found) > 1:
            unmatched.append((row, "matches several students: " + "; ".join(s.shown() for s in found)))
        elif not found:
            unmatched.append((row, "matches no student of the roster"))
        elif id(found[0]) in taken:
            unmatched.append((row, f"{found[0].shown()} has another submission already ({taken[id(found[0])]})"))
        else:
            taken[id(found[0])] = row["name"]
            pairs.append((found[0], row))
    missing = [student for student in roster.students if id(student) not in taken]
    return {"pairs": pairs, "unmatched": unmatched, "missing": missing}


def canvas_column(roster: Roster, assignment: str) -> str:
    """The assignment's column: the roster's own "Name (id)" when it is a Canvas export that has one, else the
    name as given (Canvas then makes it a new assignment)."""
    pattern = re.compile(re.escape(assignment.strip()) + r"\s*\(\d+\)$", re.IGNORECASE)
    return next((header for header in roster.headers if pattern.match(header.strip())), assignment)


def _points(value: float) -> str:
    return f"{value:g}"


def canvas_csv(matched: dict, roster: Roster, assignment: str, possible: float) -> str:
    column = canvas_column(roster, assignment)
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow([*CANVAS_COLUMNS, column])
    writer.writerow([POINTS_POSSIBLE, "", "", "", "", _points(possible)])
    scores = {id(student): row["total"] for student, row in matched["pairs"]}
    for student in roster.students:
        fields = student.fields
        writer.writerow([fields.get("student") or " ".join(p for p in (fields.get("last"), fields.get("first")) if p),
                         fields.get("id", ""), fields.get("sis", ""), fields.get("login", ""),
                         fields.get("section", ""),
                         _points(scores[id(student)]) if id(student) in scores else ""])
    return handle.getvalue()


def moodle_csv(matched: dict, roster: Roster, assignment: str, possible: float) -> str:
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow([*MOODLE_COLUMNS, assignment])
    scores = {id(student): row["total"] for student, row in matched["pairs"]}
    for student in roster.students:
        fields = student.fields
        first, last = fields.get("first", ""), fields.get("last", "")
        if not first and not last and fields.get("student"):  # Canvas' "Last, First"
            last, _comma, first = (part.strip() for part in fields["student"].partition(","))
        writer.writerow([first, last, fields.get("sis", ""), fields.get("email", ""),
                         _points(scores[id(student)]) if id(student) in scores else ""])
    return handle.getvalue()


def unmatched_csv(matched: dict) -> str:
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(["what", "who", "why"])
    for row, why in matched["unmatched"]:
        writer.writerow(["submission without a student", row["name"], why])
    for student in matched["missing"]:
        writer.writerow(["student without a submission", student.shown(), "no submission's name is theirs"])
    return handle.getvalue()


def export(rows: list[dict], roster: Roster, kind: str, path: str, assignment: str) -> list[str]:
    """Write the LMS's CSV at path and the unmatched list beside it; what was written and who is unmatched, one
    line each (for the terminal)."""
    matched = match(rows, roster)
    possible = max((row["max"] for row in rows), default=0.0)
    write_text(path, (canvas_csv if kind == "canvas" else moodle_csv)(matched, roster, assignment, possible))
    unmatched_path = os.path.splitext(path)[0] + "-unmatched.csv"
    write_text(unmatched_path, unmatched_csv(matched))
    lines = [f"Wrote {path} ({kind.capitalize()}'s grade import: {len(matched['pairs'])} of "
             f"{len(roster.students)} students graded, out of {possible:g}) and {unmatched_path} "
             f"({len(matched['unmatched'])} submissions without a student, {len(matched['missing'])} students "
             "without a submission)"]
    lines += [f"  submission {row['name']}: {why}" for row, why in matched["unmatched"]]
    lines += [f"  no submission: {student.shown()}" for student in matched["missing"]]
    return lines
