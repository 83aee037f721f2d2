"""``python -m grader``'s command line, in-process and without grading: the argument types, the usage errors
(exit code 2, one line), --list and --list-messages, what main hands the engine, and the bundle and handout
commands."""

from __future__ import annotations

import argparse
import io
import json
import os
import zipfile
from pathlib import Path

import pytest

from grader import cli, engine, registry
from grader.hosting import packaging
from grader import seed as grader_seed
from grader.check import Result
from grader.seed import GraderSeed

ROOT = Path(__file__).resolve().parents[2]
TEMPLATE = ROOT / "agent_template.py"


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = cli.main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


# The argparse types, one by one.

@pytest.mark.parametrize("text, value", [("600", 600.0), ("0.5", 0.5), ("1e3", 1000.0)])
def test_positive_seconds_reads_a_budget(text, value):
    assert cli.positive_seconds(text) == value


@pytest.mark.parametrize("text", ["0", "-5", "nan", "inf", "ten", ""])
def test_positive_seconds_refuses_what_is_no_budget(text):
    with pytest.raises(argparse.ArgumentTypeError, match=r"^must be a positive number of seconds, got "):
        cli.positive_seconds(text)


def test_positive_int_reads_a_count_and_refuses_the_rest():
    assert cli.positive_int("2") == 2
    for text in ["0", "-1", "1.5", "two"]:
        with pytest.raises(argparse.ArgumentTypeError, match=rf"^must be a positive integer, got {text}$"):
            cli.positive_int(text)


def test_submission_path_takes_a_py_file_a_notebook_or_a_folder(tmp_path):
    for name in ["agent.py", "agent.ipynb"]:
        (tmp_path / name).write_text("")
        assert cli.submission_path(str(tmp_path / name)) == str(tmp_path / name)
    assert cli.submission_path(str(tmp_path)) == str(tmp_path)  # a folder of submissions


def test_submission_path_refuses_a_missing_file_and_other_kinds(tmp_path):
    with pytest.raises(argparse.ArgumentTypeError, match=r"^no such file: .*nowhere\.py$"):
        cli.submission_path(str(tmp_path / "nowhere.py"))
    (tmp_path / "notes.txt").write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match=r"notes\.txt is neither a \.py file nor a notebook"):
        cli.submission_path(str(tmp_path / "notes.txt"))


@pytest.mark.parametrize("suffix, good, bad", [(".png", "curve.PNG", "curve.jpg"), (".md", "class.md", "class.txt")])
def test_file_ending_in_checks_the_suffix_in_any_case(suffix, good, bad):
    named = cli.file_ending_in(suffix)
    assert named(good) == good
    with pytest.raises(argparse.ArgumentTypeError, match=rf"^must name a \{suffix} file, got {bad}$"):
        named(bad)


def test_zip_file_is_bundles_out():
    assert cli.zip_file("autograder.zip") == "autograder.zip"
    with pytest.raises(argparse.ArgumentTypeError, match="must name a .zip file"):
        cli.zip_file("autograder.tar")


def test_handout_destination_is_a_zip_or_a_new_or_empty_folder(tmp_path):
    assert cli.handout_destination(str(tmp_path / "kit.zip")) == str(tmp_path / "kit.zip")
    assert cli.handout_destination(str(tmp_path / "new")) == str(tmp_path / "new")
    assert cli.handout_destination(str(tmp_path)) == str(tmp_path)  # empty
    (tmp_path / "file").write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="is a folder that is not empty"):
        cli.handout_destination(str(tmp_path))
    with pytest.raises(argparse.ArgumentTypeError, match="is a file: name a folder"):
        cli.handout_destination(str(tmp_path / "file"))


# Usage errors: exit code 2 and one line, before anything is graded.

@pytest.mark.parametrize("argv, message", [
    ([str(TEMPLATE), "--budget", "-5"], "argument --budget: must be a positive number of seconds, got -5"),
    ([str(TEMPLATE), "--jobs", "0"], "argument --jobs: must be a positive integer, got 0"),
    (["no_such_file.py"], "argument PATH: no such file: no_such_file.py"),
    ([str(ROOT / "pytest.ini")], "is neither a .py file nor a notebook (.ipynb)"),
    ([str(TEMPLATE), "--plot", "curve.jpg"], "argument --plot: must name a .png file, got curve.jpg"),
    ([str(ROOT), "--report", "class.txt"], "argument --report: must name a .md file, got class.txt"),
    ([str(TEMPLATE), "--check", "nonsense"], "argument --check: invalid choice: 'nonsense'"),
    ([str(ROOT / "tests"), "--json", "r.json"], "--json writes one submission's results; for several, use --json-dir"),
    ([str(TEMPLATE), "--resume"], "--resume needs --json-dir"),
    ([str(ROOT / "tests"), "--plot", "c.png"], "--plot draws one submission's training"),
    ([str(TEMPLATE), "--report", "class.md"], "--report is the report of a class"),
    (["--markdown"], "--markdown formats --list's table"),
], ids=["budget", "jobs", "missing-file", "not-python", "plot-suffix", "report-suffix", "unknown-check",
        "json-in-batch", "resume-alone", "plot-in-batch", "report-alone", "markdown-alone"])
def test_a_usage_error_exits_2_with_one_line(argv, message, monkeypatch):
    monkeypatch.setattr(engine, "grade", lambda *a, **k: pytest.fail("graded despite a usage error"))
    code, out, err = run(*argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("python -m grader: error: ") and message in err, err


def test_a_bad_seed_from_the_environment_or_a_file_is_a_usage_error(monkeypatch, tmp_path):
    monkeypatch.setenv("GRADER_SEED", "abc")
    assert run(str(TEMPLATE))[2] == "python -m grader: error: $GRADER_SEED must hold an integer, got 'abc'\n"
    seed_file = tmp_path / "seed"
    seed_file.write_text("not a number")
    assert "the seed file" in run(str(TEMPLATE), "--seed-file", str(seed_file))[2]
    code, _out, err = run(str(TEMPLATE), "--seed-file", str(tmp_path / "none"))
    assert code == 2 and "cannot read the seed file" in err


def test_the_seed_comes_from_the_flag_the_file_the_environment_or_the_default(monkeypatch, tmp_path):
    monkeypatch.delenv("GRADER_SEED", raising=False)
    assert grader_seed.from_command_line(None) == GraderSeed(grader_seed.DEFAULT_SEED)
    monkeypatch.setenv("GRADER_SEED", " 77 ")
    assert grader_seed.from_command_line(None) == GraderSeed(77, secret=True)
    assert grader_seed.from_command_line(5) == GraderSeed(5)
    (tmp_path / "seed").write_text("")
    assert grader_seed.from_command_line(None, str(tmp_path / "seed")) == GraderSeed(grader_seed.DEFAULT_SEED)


def test_help_exits_0_on_stdout():
    code, out, err = run("--help")
    assert code == 0 and "--list-messages" in out and err == ""


# --list, --list --markdown, --list-messages.

def test_list_and_its_markdown_come_from_the_registry():
    code, out, _err = run("--list")
    assert code == 0 and out.splitlines()[-1].split() == ["total", "100"]
    code, out, _err = run("--list", "--markdown")
    rows = out.splitlines()
    assert code == 0 and rows[:2] == ["| id | points | what it proves |", "|---|---|---|"]
    assert rows[2:-1] == [f"| `{check.id}` | {check.points:g} | {check.summary} |" for check in registry.CHECKS]
    assert rows[-1] == "| total | 100 | |"


def test_list_messages_lists_every_message_once_and_ids_are_unique_across_tables():
    code, out, _err = run("--list-messages")
    assert code == 0
    tables = registry.message_tables()
    ids = [message.id for table in tables for message in table]
    assert len(ids) == len(set(ids)), "two messages share an id"
    first_words = [line.split(" ", 1)[0] for line in out.splitlines()]
    assert all(first_words.count(message_id) == 1 for message_id in ids)
    assert len(ids) >= len(tables) > 1


# What main hands the engine.

@pytest.fixture
def graded(monkeypatch):
    """engine.grade replaced by a recorder that gives every check full marks."""
    calls = []

    def grade(path, checks, seed, budget, verbose, out=None):
        calls.append({"path": path, "checks": [check.id for check in checks], "seed": seed.value, "budget": budget,
                      "verbose": verbose, "secret_seed": seed.secret})
        return [Result(check.id, check.points, score=check.points) for check in checks], 1.5

    monkeypatch.setattr(engine, "grade", grade)
    monkeypatch.delenv("GRADER_SEED", raising=False)
    return calls


def test_no_path_grades_agent_template_py_in_the_current_folder(graded, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert run()[0] == 0
    assert graded == [{"path": "agent_template.py", "checks": registry.check_ids(), "seed": grader_seed.DEFAULT_SEED,
                       "budget": 600.0, "verbose": False, "secret_seed": False}]


def test_no_path_and_no_template_here_is_a_usage_error(graded, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert run() == (2, "", "python -m grader: error: no such file: agent_template.py\n")
    assert graded == []


def test_checks_quick_budget_and_verbose_reach_the_engine(graded):
    run(str(TEMPLATE), "--check", "play", "--check", "init", "-v", "--budget", "30")
    assert graded[-1]["checks"] == ["init", "play"] and graded[-1]["verbose"] and graded[-1]["budget"] == 30.0
    run(str(TEMPLATE), "--quick")
    assert graded[-1]["checks"] == [check.id for check in registry.CHECKS if not check.slow]


def test_a_seed_from_the_environment_is_secret_and_one_on_the_command_line_is_not(graded, monkeypatch):
    run(str(TEMPLATE), "--seed", "9")
    assert graded[-1]["seed"] == 9 and not graded[-1]["secret_seed"]
    monkeypatch.setenv("GRADER_SEED", "4242")
    run(str(TEMPLATE))
    assert graded[-1]["seed"] == 4242 and graded[-1]["secret_seed"]


def test_the_exit_code_is_1_when_a_check_falls_short(monkeypatch):
    monkeypatch.setattr(engine, "grade", lambda path, checks, *a, **k: ([Result(checks[0].id, 10, score=5)], 1.0))
    assert run(str(TEMPLATE), "--check", "init")[0] == 1


def test_json_writes_gradescopes_results(graded, tmp_path):
    path = tmp_path / "results.json"
    assert run(str(TEMPLATE), "--check", "init", "--json", str(path))[0] == 0
    results = json.loads(path.read_text(encoding="utf-8"))
    assert [test["name"] for test in results["tests"]] == ["init"]


def test_a_json_that_cannot_be_written_is_one_line_and_exit_code_2(graded, tmp_path):
    path = tmp_path / "no-such-folder" / "results.json"
    code, _out, err = run(str(TEMPLATE), "--check", "init", "--json", str(path))
    assert code == 2 and err.startswith(f"python -m grader: error: could not write {path}: its folder")
    assert "Traceback" not in err


def test_json_dirs_files_carry_the_containment_as_jsons_does(monkeypatch, tmp_path):
    monkeypatch.setattr(engine, "grade", lambda path, checks, *a, **k: (
        [Result(check.id, check.points, score=check.points) for check in checks], 1.0))
    monkeypatch.delenv("GRADER_SEED", raising=False)
    (tmp_path / "class").mkdir()
    for student in ("alice", "bob"):
        (tmp_path / "class" / f"{student}.py").write_text("class Agent:\n    pass\n", encoding="utf-8")
    single = tmp_path / "single.json"
    assert run(str(TEMPLATE), "--check", "init", "--json", str(single))[0] == 0
    expected = json.loads(single.read_text(encoding="utf-8"))["extra_data"]["containment"]
    assert expected["summary"].startswith("Containment: ")
    assert run(str(tmp_path / "class"), "--check", "init", "--jobs", "1", "--json-dir", str(tmp_path / "out"))[0] == 0
    for student in ("alice", "bob"):
        results = json.loads((tmp_path / "out" / f"{student}.json").read_text(encoding="utf-8"))
        assert results["extra_data"]["containment"] == expected, student


def test_a_folder_is_graded_as_a_class(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(cli.batch, "grade_batch", lambda paths, checks, seed, budget, jobs, *rest: calls.append(
        (paths, jobs, rest[:3])) or 0)
    monkeypatch.delenv("GRADER_SEED", raising=False)
    assert run(str(tmp_path), "--jobs", "3", "--csv", "s.csv", "--json-dir", "out", "--resume")[0] == 0
    assert calls == [([str(tmp_path)], 3, ("s.csv", "out", True))]


# bundle, handout.

def test_bundle_writes_gradescopes_zip_with_the_seed_and_budget(tmp_path, monkeypatch):
    monkeypatch.delenv("GRADER_SEED", raising=False)
    archive = tmp_path / "autograder.zip"
    code, out, _err = run("bundle", "--out", str(archive), "--seed", "12345", "--budget", "300")
    assert code == 0 and "seed 12345, budget 300 s" in out
    assert "warning: the secret seed has only 14 bits" in out  # said when the bundle is made, not only at each grade
    with zipfile.ZipFile(archive) as bundle:
        assert json.loads(bundle.read("config.json")) == {"seed": 12345, "budget": 300.0, "alongside": False}
        assert {"setup.sh", "run_autograder", "requirements.txt", "grader/cli.py"} <= set(bundle.namelist())


def test_bundle_takes_its_seed_from_the_environment_and_refuses_one_that_is_no_number(tmp_path, monkeypatch):
    monkeypatch.setenv("GRADER_SEED", "31")
    assert run("bundle", "--out", str(tmp_path / "a.zip"))[0] == 0
    with zipfile.ZipFile(tmp_path / "a.zip") as bundle:
        assert json.loads(bundle.read("config.json"))["seed"] == 31
    monkeypatch.setenv("GRADER_SEED", "x")
    assert run("bundle", "--out", str(tmp_path / "b.zip")) == (
        2, "", "python -m grader bundle: error: $GRADER_SEED must hold an integer, got 'x'\n")


def test_handout_ships_docs_student_md_as_the_readme(tmp_path):
    archive = tmp_path / "kit.zip"
    assert run("handout", "--out", str(archive))[0] == 0
    with zipfile.ZipFile(archive) as kit:
        assert kit.read("README.md").decode("utf-8") == packaging.student_readme()
        assert not any(name.startswith(".github/") for name in kit.namelist())
    folder = tmp_path / "repository"
    code, out, _err = run("handout", "--out", str(folder), "--classroom")
    assert code == 0 and "git init" in out and "python -m grader classroom50" in out
    assert (folder / "README.md").read_text(encoding="utf-8") == packaging.student_readme(on_classroom=True)
    assert not (folder / ".github").exists()  # Classroom 50 writes the template's workflow itself


@pytest.mark.parametrize("argv, message", [
    (["bundle", "--out", "autograder.tar"], "python -m grader bundle: error: argument --out: must name a .zip file"),
    (["bundle"], "python -m grader bundle: error: the following arguments are required: --out"),
    (["handout", "--out", "kit.zip", "--budget", "0"], "argument --budget: must be a positive number of seconds"),
], ids=["bundle-not-zip", "bundle-no-out", "handout-budget"])
def test_a_commands_usage_error_exits_2_with_one_line_and_writes_nothing(argv, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(*argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err
    assert os.listdir(tmp_path) == []


def test_a_handout_never_writes_over_a_folder_that_is_not_empty(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    code, _out, err = run("handout", "--out", str(tmp_path))
    assert code == 2 and "is a folder that is not empty" in err
    assert os.listdir(tmp_path) == ["notes.txt"]


def test_command_lines_parsed_side_by_side_leave_sys_stdout_as_it_was():
    """The catalogue grades in threads of one process: argparse's redirection of sys.stdout must not leave one
    thread's buffer in place of the real stream (its final report was lost that way)."""
    import sys
    import threading

    real_out, real_err = sys.stdout, sys.stderr
    start = threading.Barrier(8)
    said = []

    def parse_badly() -> None:
        start.wait()
        for _ in range(15):
            said.append(run("--no-such-flag")[2])

    threads = [threading.Thread(target=parse_badly) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sys.stdout is real_out and sys.stderr is real_err
    assert len(said) == 120 and all("--no-such-flag" in text for text in said)
