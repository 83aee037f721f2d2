"""The opt-in leaderboard: Gradescope's field, a standing in words, the class's values for Classroom 50."""

from __future__ import annotations

import json

from grader import cli
from grader.hosting import classroom50, classroom50_runner, leaderboard


def design(iterations: int | None, mean: float | None = 199.0) -> dict:
    return {"iterations_to_solve": iterations, **({"evaluation": {"mean": mean}} if mean is not None else {})}


def test_gradescopes_field_is_its_documented_list_of_name_value_and_order():
    entries = leaderboard.entries(design(12, 198.44))
    assert entries == [{"name": "Iterations to solve", "value": 12, "order": "asc"},
                       {"name": "Evaluation mean", "value": 198.4, "order": "desc"}]
    assert all(set(entry) == {"name", "value", "order"} and entry["order"] in ("asc", "desc") for entry in entries)
    assert leaderboard.entries({})[0]["value"] == "not solved"


def test_a_standing_counts_ties_as_one_place_and_says_nothing_of_anyone_else():
    values = leaderboard.class_values([design(n) for n in (8, 12, 12, 20)] + [design(None, 150.0), {}])
    assert values["iterations_to_solve"] == [8, 12, 12, 20] and values["submissions"] == 6
    assert leaderboard.standing(design(12), values)[0] == ("your 12 iterations to solve: 2nd fastest of 6 "
                                                           "submissions (tied with 1 more)")
    assert leaderboard.standing(design(8, 150.0), values)[1] == "your evaluation mean 150: 5th highest of 6 submissions"  # one not evaluated
    # a run graded after the class (Classroom 50) is placed among it, one more
    assert leaderboard.standing(design(10), values, own_included=False)[0] == ("your 10 iterations to solve: 2nd "
                                                                               "fastest of 7 submissions")
    assert leaderboard.standing(design(None, None), values) == [
        "no check-up passed, so no iterations to solve: 4 of 6 submissions passed one"]
    assert [leaderboard.ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 101)] == [
        "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "101st"]


def test_the_bundle_turns_it_on_only_when_asked(tmp_path):
    import zipfile

    for flags, expected in (([], None), (["--leaderboard"], True)):
        out = tmp_path / f"bundle{len(flags)}.zip"
        assert cli.main(["bundle", "--out", str(out), "--seed", "123456789012345678901234567890", *flags]) == 0
        with zipfile.ZipFile(out) as archive:
            assert json.loads(archive.read("config.json")).get("leaderboard") is expected


def test_classroom50_ships_the_class_values_and_the_release_says_where_the_run_stands(tmp_path):
    values = leaderboard.class_values([design(n) for n in (8, 12, 20)])
    (tmp_path / "class-leaderboard.json").write_text(json.dumps(values), encoding="utf-8")
    files = classroom50.config_files("c", "a", 300.0, "agent_template.py", {}, standings=values)
    folder = "c/autograders/a"
    assert json.loads(files[f"{folder}/settings.json"])["leaderboard"] == "leaderboard.json"
    assert json.loads(files[f"{folder}/leaderboard.json"]) == values
    assert "leaderboard" not in json.loads(classroom50.config_files("c", "a", 300.0, "x.py", {})[
        f"{folder}/settings.json"])
    here = tmp_path / "here"
    here.mkdir()
    (here / "leaderboard.json").write_text(json.dumps(values), encoding="utf-8")
    assert classroom50_runner.class_values(here, {"leaderboard": "leaderboard.json"}) == values
    (here / "leaderboard.json").write_text("{broken", encoding="utf-8")
    assert classroom50_runner.class_values(here, {"leaderboard": "leaderboard.json"}) is None  # no standing, a grade
    bad = tmp_path / "bad.json"
    bad.write_text("[]", encoding="utf-8")
    import io

    err = io.StringIO()
    assert classroom50.main(["classroom50", "--classroom", "cls", "--assignment", "cartpole", "--out", str(tmp_path / "o"),
                             "--leaderboard", str(bad)], io.StringIO(), err, dict) == 2
    assert "is not a class's leaderboard values" in err.getvalue()


def test_the_release_body_shows_the_standing_only_when_the_teacher_shipped_the_values():
    from grader.check import Result

    results = [Result("solved", 25, score=25)]
    document = {"score": 25, "max-score": 25, "tests": [{"score": 25, "max-score": 25, "exact-score": 25.0}]}
    body = classroom50_runner.release_body(document, results, "report", 1, "abc1234", "agent_template.py", False,
                                           None, "Next step: none", standing=["your 10 iterations to solve: 2nd "
                                                                              "fastest of 7 submissions"])
    assert "**Where you stand** among the class's graded runs" in body and "2nd fastest of 7" in body
    plain = classroom50_runner.release_body(document, results, "report", 1, "abc1234", "agent_template.py", False,
                                            None, "Next step: none")
    assert "Where you stand" not in plain
    assert classroom50_runner.standing_of(results, None) is None
