"""Grades into the LMS: the roster matched to the class, the CSV read back as Canvas' and Moodle's imports read it."""

from __future__ import annotations

import csv
import io

import pytest

from grader import cli
from grader.hosting import lms

CANVAS_EXPORT = (
    "Student,ID,SIS User ID,SIS Login ID,Section,CartPole (4021),Quiz 1 (3999)\n"
    "    Points Possible,,,,,100,10\n"
    '"Lovelace, Ada",101,S001,alovelace,RL 1,,7\n'
    '"Turing, Alan",102,S002,aturing,RL 1,,9\n'
    '"Hopper, Grace",103,S003,ghopper,RL 2,,8\n'
    '"Student, Test",104,,teststudent,RL 1,,\n')
MOODLE_EXPORT = (
    "First name,Last name,ID number,Institution,Department,Email address\n"
    "Ada,Lovelace,S001,,,Ada.Lovelace@uni.example\n"
    "Alan,Turing,S002,,,aturing@uni.example\n")


def roster(tmp_path, text: str) -> lms.Roster:
    path = tmp_path / "roster.csv"
    path.write_text(text, encoding="utf-8")
    return lms.read_roster(str(path))


def rows(*named: tuple[str, float]) -> list[dict]:
    return [{"name": name, "total": total, "max": 100.0} for name, total in named]


def read(path) -> list[dict]:
    with open(path, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))


def test_canvas_gets_its_columns_the_points_possible_row_and_every_student_of_the_roster(tmp_path):
    class_rows = rows(("ALovelace", 92.5), ("S002", 100.0), ("mallory", 40.0))
    lines = lms.export(class_rows, roster(tmp_path, CANVAS_EXPORT), "canvas", str(tmp_path / "canvas.csv"),
                       "CartPole")
    written = read(tmp_path / "canvas.csv")
    with open(tmp_path / "canvas.csv", encoding="utf-8", newline="") as handle:
        header = next(csv.reader(handle))
    assert header == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", "CartPole (4021)"]
    assert written[0]["Student"].strip() == "Points Possible" and written[0]["CartPole (4021)"] == "100"
    grades = {row["SIS Login ID"]: row["CartPole (4021)"] for row in written[1:]}
    assert grades == {"alovelace": "92.5", "aturing": "100", "ghopper": "", "teststudent": ""}
    assert written[1]["Student"] == "Lovelace, Ada" and written[1]["ID"] == "101" and written[1]["Section"] == "RL 1"
    unmatched = read(tmp_path / "canvas-unmatched.csv")
    assert [(row["what"], row["who"]) for row in unmatched] == [
        ("submission without a student", "mallory"),
        ("student without a submission", "Hopper, Grace (ghopper, S003)"),
        ("student without a submission", "Student, Test (teststudent)")]
    assert "  submission mallory: matches no student of the roster" in lines
    assert lines[0].startswith("Wrote ") and "2 of 4 students graded, out of 100" in lines[0]


def test_moodle_gets_an_identifier_column_its_import_maps_and_the_grade_in_points(tmp_path):
    lms.export(rows(("ada.lovelace", 81.0), ("aturing@uni.example", 64.5)), roster(tmp_path, MOODLE_EXPORT),
               "moodle", str(tmp_path / "moodle.csv"), "CartPole")
    written = read(tmp_path / "moodle.csv")
    assert list(written[0]) == ["First name", "Last name", "ID number", "Email address", "CartPole"]
    assert {row["Email address"]: row["CartPole"] for row in written} == {"Ada.Lovelace@uni.example": "81",
                                                                           "aturing@uni.example": "64.5"}
    assert {row["ID number"] for row in written} == {"S001", "S002"}
    assert read(tmp_path / "moodle-unmatched.csv") == []


def test_a_name_two_students_share_or_a_second_submission_is_listed_never_guessed(tmp_path):
    shared = roster(tmp_path, "Username,Email address\nkim,kim@a.example\nlee,kim@b.example\n")
    matched = lms.match(rows(("kim", 50.0), ("lee", 60.0), ("LEE", 70.0)), shared)
    assert [row["name"] for _student, row in matched["pairs"]] == ["lee"]
    assert [why.split(":")[0] for _row, why in matched["unmatched"]] == ["matches several students",
                                                                          "no name (lee, kim@b.example) has another "
                                                                          "submission already (lee)"]


def test_a_roster_without_an_identifier_is_a_usage_error_before_anything_is_graded(tmp_path):
    path = tmp_path / "roster.csv"
    path.write_text("Full name,Grade\nAda,1\n", encoding="utf-8")
    with pytest.raises(lms.RosterError, match="no column to match submissions by"):
        lms.read_roster(str(path))
    err = io.StringIO()
    assert cli.main([str(tmp_path), "--roster", str(path), "--lms", "canvas"], io.StringIO(), err) == 2
    assert "no column to match submissions by" in err.getvalue()
    err = io.StringIO()
    assert cli.main([str(tmp_path), "--lms", "moodle"], io.StringIO(), err) == 2
    assert "--lms and --roster go together" in err.getvalue()
