"""Grading a class, without grading: who the submissions are, what their files are called, the jobs, the CSV."""

from __future__ import annotations

import csv
import io
import json

from grader import registry
from grader.hosting import batch, class_report
from grader.check import ERRORS, Result


def make_files(folder, names):
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_text("class Agent:\n    pass\n", encoding="utf-8")
    return folder


def test_two_students_whose_names_differ_only_in_punctuation_get_two_results(tmp_path):
    folder = make_files(tmp_path / "class", ["Anne Marie.py", "Anne_Marie.py", "anne marie.ipynb"])
    submissions = batch.find_submissions([str(folder)])
    assert sorted(s.name for s in submissions) == ["Anne Marie", "Anne_Marie", "anne marie"]
    stems = [s.file_stem for s in submissions]
    assert len({stem.lower() for stem in stems}) == 3, stems  # distinct also where case does not count
    assert all(stem.startswith(("Anne_Marie", "anne_marie")) for stem in stems)


def test_the_same_file_name_in_two_folders_gets_two_rows(tmp_path):
    first = make_files(tmp_path / "a", ["agent.py"])
    second = make_files(tmp_path / "b", ["agent.py"])
    names = [s.name for s in batch.find_submissions([str(first), str(second)])]
    assert names == ["agent", "agent-2"]


def test_a_student_folder_is_graded_by_its_one_file_or_said_why_not(tmp_path):
    make_files(tmp_path / "class" / "carol", ["mine.py", "also_mine.py"])
    make_files(tmp_path / "class" / "dave", ["agent_template.py", "notes.py"])
    make_files(tmp_path / "class" / "erin", ["solution.ipynb"])
    (tmp_path / "class" / "frank").mkdir()
    found = {s.name: s for s in batch.find_submissions([str(tmp_path / "class")])}
    assert found["carol"].problem.id == "batch.several-files" and found["carol"].path is None
    assert "2 candidate files" in found["carol"].problem.text
    assert found["dave"].path.endswith("agent_template.py")
    assert found["erin"].path.endswith("solution.ipynb")
    assert found["frank"].problem.id == "batch.no-file" and "no .py or .ipynb file" in found["frank"].problem.text


def test_jobs_follow_the_memory_as_well_as_the_cores(monkeypatch):
    monkeypatch.setattr(batch.os, "cpu_count", lambda: 8)
    monkeypatch.setenv("GRADER_MEMORY_LIMIT_MB", "4096")
    monkeypatch.setattr(batch, "available_memory", lambda: 9 * 2**30)
    assert batch.default_jobs() == 2  # 9 GB hold two children at their 4 GB limit, not eight
    monkeypatch.setattr(batch, "available_memory", lambda: 2**30)
    assert batch.default_jobs() == 1
    monkeypatch.setattr(batch, "available_memory", lambda: None)  # the OS does not tell: the cores decide
    assert batch.default_jobs() == 8


def test_a_grade_that_raises_costs_only_its_row(tmp_path, monkeypatch):
    folder = make_files(tmp_path / "class", ["alice.py", "bob.py"])

    def grade(path, checks, *arguments, **keywords):
        if path.endswith("bob.py"):
            raise RuntimeError("a bug of the grader's")
        results = [Result(check.id, check.points, score=check.points) for check in checks]
        return results, 0.5

    monkeypatch.setattr(batch.engine, "grade", grade)
    summary = tmp_path / "summary.csv"
    code = batch.grade_batch([str(folder)], registry.CHECKS, 1, 10.0, 2, str(summary), str(tmp_path / "json"),
                             False, io.StringIO())
    rows = {row["name"]: row for row in csv.DictReader(summary.open(encoding="utf-8"))}
    assert code == 1 and set(rows) == {"alice", "bob"}
    assert rows["alice"]["total"] == "100" and rows["bob"]["total"] == "0"
    assert "the grader failed on this submission in its checks (RuntimeError: a bug of the grader's)" in rows["bob"]["lost"]
    assert (tmp_path / "json" / "bob.json").exists()


def test_a_result_read_back_by_resume_names_the_same_mistake_as_when_it_was_graded(tmp_path):
    lost = Result("get_samples", 15).fail(ERRORS.raised(call="get_samples(5)", type="ValueError",
                                                        message="too many values to unpack (expected 4)"))
    lost.fail(ERRORS.old_gym_step(), ERRORS.traceback(traceback='  File "a.py", line 40'))
    results = [Result("init", 10, score=10), lost]
    graded = batch._row("alice", results, 3.0)
    path = tmp_path / "alice.json"
    batch.write_json(str(path), batch.gradescope(results, 3.0))
    resumed = batch._row_from_json("alice", str(path), [c for c in registry.CHECKS if c.id in ("init", "get_samples")])
    assert graded["mistakes"] == resumed["mistakes"] == {"get_samples": {"id": "error.old-gym-step", "values": {}}}
    # and the words the class report shows for it are the hint's
    summary = class_report.summarise([graded], registry.CHECKS)
    assert summary["mistakes"][0]["mistake"].startswith("old gym API: gymnasium's env.step() returns 5 values")


def test_a_link_planted_where_the_batch_writes_is_replaced_never_followed(tmp_path, monkeypatch, capsys):
    """The CSV, each .txt report, .json and the class report: a symbolic link there (planted by a submission's
    process, where containment could not stop it) is replaced by the grader's file, its target untouched, and
    said; a file that cannot be written is said in one line and the exit code is 2, never a traceback."""
    folder = make_files(tmp_path / "class", ["alice.py", "bob.py"])
    monkeypatch.setattr(batch.engine, "grade", lambda path, checks, *a, **k: (
        [Result(check.id, check.points, score=check.points) for check in checks], 0.5))
    out, precious = tmp_path / "out", tmp_path / "precious.txt"
    out.mkdir()
    precious.write_text("the user's file")
    links = [tmp_path / "summary.csv", out / "alice.txt", out / "alice.json", tmp_path / "class-report.md"]
    for link in links:
        link.symlink_to(precious)
    checks = [check for check in registry.CHECKS if check.id == "init"]
    code = batch.grade_batch([str(folder)], checks, 1, 10.0, 1, str(links[0]), str(out), False, io.StringIO(),
                             str(links[3]), contained={"summary": "Containment: on (a test)."})
    assert code == 0
    assert precious.read_text() == "the user's file"
    for link in links:
        assert not link.is_symlink() and link.is_file(), link
    assert "alice" in links[0].read_text() and "Pass rate" in links[3].read_text()
    err = capsys.readouterr().err
    for link in links:
        assert f"{link} was a symbolic link (to {precious}): replaced" in err
    assert "Traceback" not in err
    # A file that cannot be written (its folder is missing): one line, exit code 2, the rest written.
    missing = tmp_path / "no-such-folder" / "summary.csv"
    code = batch.grade_batch([str(folder)], checks, 1, 10.0, 1, str(missing), str(out), False, io.StringIO())
    err = capsys.readouterr().err
    assert code == 2 and f"python -m grader: error: could not write {missing}: its folder" in err
    assert "Traceback" not in err and (out / "bob.json").is_file()


def test_the_review_list_gets_each_submissions_flags_also_when_resumed(tmp_path, monkeypatch):
    import json

    folder = tmp_path / "class"
    folder.mkdir()
    (folder / "alice.py").write_text("class Agent:\n    pass\n", encoding="utf-8")
    (folder / "bob.py").write_text("class Agent:\n    def train(self):\n        self.model.load_weights('w.h5')\n",
                                   encoding="utf-8")

    def grade(path, checks, *arguments, **keywords):
        results = [Result(check.id, check.points, score=check.points) for check in checks]
        if path.endswith("bob.py"):
            train = next(result for result in results if result.id == "train")
            train.facts["flags"] = [{"kind": "replaced", "check": "train", "round": 1, "share": 0.0, "z": -15.0,
                                     "where": "the network handed over after the round", "why": "..."}]
        return results, 0.5

    monkeypatch.setattr(batch.engine, "grade", grade)
    out = io.StringIO()
    report = tmp_path / "report.md"
    batch.grade_batch([str(folder)], registry.CHECKS, 1, 10.0, 1, None, str(tmp_path / "json"), False, out,
                      str(report))
    flags = json.loads((tmp_path / "json" / "bob.json").read_text(encoding="utf-8"))["extra_data"]["review"]["flags"]
    assert [flag["kind"] for flag in flags] == ["replaced", "source"]
    assert "Review list (for staff, no points): 1 submission flagged, 0 pairs of similar code" in out.getvalue()
    text = report.read_text(encoding="utf-8")
    assert "| bob | train: round 1, the network handed over after the round: keeps 0% of the network before it" in text
    assert "points withheld" not in text  # a suspicion for a person, never points
    assert "line 3 sets weights: `self.model.load_weights('w.h5')`" in text
    # read back by --resume, the same flags
    resumed = io.StringIO()
    batch.grade_batch([str(folder)], registry.CHECKS, 1, 10.0, 1, None, str(tmp_path / "json"), True, resumed,
                      str(report))
    assert "1 submission flagged" in resumed.getvalue()
    assert "| bob | train: round 1, the network handed over after the round: keeps 0%" in report.read_text(
        encoding="utf-8")


def test_a_student_folder_whose_agent_links_to_anothers_is_a_finding_and_never_a_similar_pair(tmp_path, monkeypatch):
    """The review judges a link against the student's folder: bob's agent.py, a link to alice's, is not read and is
    said, and the two are not named as a 100 % similar pair."""
    folder = tmp_path / "class"
    (folder / "alice").mkdir(parents=True)
    (folder / "bob").mkdir()
    (folder / "alice" / "agent.py").write_text(
        "class Agent:\n    def train(self):\n        self.model.fit(1, 2)\n        self.extra = [i * i for i in "
        "range(10)]\n", encoding="utf-8")
    (folder / "bob" / "agent.py").symlink_to(folder / "alice" / "agent.py")
    monkeypatch.setattr(batch.engine, "grade", lambda path, checks, *a, **k: (
        [Result(check.id, check.points, score=check.points) for check in checks], 0.5))
    checks = [check for check in registry.CHECKS if check.id == "init"]
    report = tmp_path / "report.md"
    batch.grade_batch([str(folder)], checks, 1, 10.0, 1, None, str(tmp_path / "json"), False, io.StringIO(),
                      str(report))
    flags = json.loads((tmp_path / "json" / "bob.json").read_text(encoding="utf-8"))["extra_data"]["review"]["flags"]
    assert any(flag["kind"] == "reading" and "outside this submission" in flag["why"] for flag in flags), flags
    text = report.read_text(encoding="utf-8")
    assert "alice | bob" not in text and "bob | alice" not in text


def test_the_class_table_shows_every_check_id_whole_above_its_points():
    rows = [{"name": "alice", "total": 95, "points": {check.id: check.points for check in registry.CHECKS},
             "seconds": 61.0}]
    header, rule, row = batch.summary(rows, registry.CHECKS).splitlines()
    for check in registry.CHECKS:
        assert f" {check.id}" in header  # never cut to "get_acti" or "filter_e"
    starts = [header.index(check.id) + len(check.id) for check in registry.CHECKS]
    for check, end in zip(registry.CHECKS, starts):  # each check's points end where its id ends
        assert row[:end].rstrip().endswith(f"{check.points:g}"), (check.id, row)
    assert len(rule) == len(header)
