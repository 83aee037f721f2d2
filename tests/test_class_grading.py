"""Grading a class: batch runs, the Gradescope autograder end to end, the students' handout."""

from __future__ import annotations

import csv
import html
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from tests.catalogue import ENTRIES
from tests.conftest import ROOT, SOLUTION, TEMPLATE

FAST = ["--check", "filter_episodes", "--check", "play"]


def make_class(folder):
    """Four students: a file, a folder with agent_template.py, an ambiguous folder, an empty one."""
    folder.mkdir()
    shutil.copy(SOLUTION, folder / "alice.py")
    (folder / "bob").mkdir()
    shutil.copy(TEMPLATE, folder / "bob" / "agent_template.py")
    (folder / "carol").mkdir()
    shutil.copy(SOLUTION, folder / "carol" / "mine.py")
    shutil.copy(SOLUTION, folder / "carol" / "also_mine.py")
    (folder / "dave").mkdir()
    (folder / "dave" / "notes.txt").write_text("I ran out of time")


def test_a_folder_of_submissions_is_graded_into_a_csv_and_one_json_each(run_grader, tmp_path):
    make_class(tmp_path / "class")
    summary, results = tmp_path / "summary.csv", tmp_path / "results"
    run = run_grader(str(tmp_path / "class"), *FAST, "--jobs", "2", "--csv", str(summary), "--json-dir", str(results),
                     json_report=False)
    assert run.code == 1
    rows = {row["name"]: row for row in csv.DictReader(summary.open(encoding="utf-8"))}
    assert set(rows) == {"alice", "bob", "carol", "dave"}
    assert rows["alice"]["total"] == "20" and rows["alice"]["lost"] == ""
    assert rows["bob"]["filter_episodes"] == "0" and "not implemented yet" in rows["bob"]["lost"]
    assert "2 candidate files" in rows["carol"]["lost"] and "not guessed" in rows["carol"]["lost"]
    assert "no .py or .ipynb file" in rows["dave"]["lost"]
    for name in rows:
        data = json.loads((results / f"{name}.json").read_text(encoding="utf-8"))
        assert {"score", "max_score", "execution_time", "tests"} <= set(data)
    assert "[4/4]" in run.output and "left" in run.output


def test_resume_skips_what_is_already_graded(run_grader, tmp_path):
    make_class(tmp_path / "class")
    results = tmp_path / "results"
    run_grader(str(tmp_path / "class"), *FAST, "--json-dir", str(results), json_report=False)
    start = time.monotonic()
    again = run_grader(str(tmp_path / "class"), *FAST, "--json-dir", str(results), "--resume", json_report=False)
    assert "Grading 0 submissions" in again.output and "4 already graded" in again.output
    assert time.monotonic() - start < 5  # nothing was graded again


def _ctrl_c_as_in_a_terminal():
    # A test run started in the background (cmd &, nohup) ignores SIGINT, and
    # its children inherit that: give the grader the default, as a terminal does.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_keeps_the_finished_results(tmp_path):
    folder = tmp_path / "class"
    folder.mkdir()
    for name in ["s1", "s2", "s3"]:
        shutil.copy(SOLUTION, folder / f"{name}.py")
    results = tmp_path / "results"
    process = subprocess.Popen([sys.executable, "-m", "grader", str(folder), "--check", "get_action", "--jobs", "1",
                                "--json-dir", str(results)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=_ctrl_c_as_in_a_terminal)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (results.exists() and list(results.glob("*.json"))):
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    output, errors = process.communicate(timeout=60)
    assert process.returncode == 130, output + errors
    assert "Interrupted:" in output and "missing" in output
    assert len(list(results.glob("*.json"))) >= 1
    assert "Traceback" not in errors


def unzip(archive, folder):
    with zipfile.ZipFile(archive) as zipped:
        zipped.extractall(folder)
        for info in zipped.infolist():  # zipfile drops the executable bits
            mode = (info.external_attr >> 16) & 0o777
            if mode:
                os.chmod(folder / info.filename, mode)


def test_the_gradescope_autograder_end_to_end(run_grader, tmp_path):
    bundle = tmp_path / "autograder.zip"
    assert run_grader("bundle", "--out", str(bundle), "--seed", "99", json_report=False).code == 0
    root = tmp_path / "autograder"
    (root / "source").mkdir(parents=True)
    unzip(bundle, root / "source")
    assert {"setup.sh", "run_autograder", "requirements.txt", "config.json", "grader/cli.py"} <= {
        str(p.relative_to(root / "source")) for p in (root / "source").rglob("*") if p.is_file()}
    assert json.loads((root / "source" / "config.json").read_text())["seed"] == 99
    environment = {**os.environ, "GRADESCOPE_ROOT": str(root),
                   "PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ["PATH"]}
    environment.pop("GRADER_SEED", None)

    # A misnamed upload still gets a results.json: score 0 and what to do.
    (root / "submission").mkdir()
    (root / "submission" / "agent.txt").write_text("print('hello')")
    subprocess.run(["bash", str(root / "source" / "run_autograder")], env=environment, check=True, timeout=300,
                   capture_output=True)
    data = json.loads((root / "results" / "results.json").read_text())
    assert data["score"] == 0 and "no .py or .ipynb file was submitted" in data["output"]

    # The untouched template: graded in full, play's 5 points, visibility set.
    (root / "submission" / "agent.txt").unlink()
    shutil.copy(TEMPLATE, root / "submission" / "agent_template.py")
    subprocess.run(["bash", str(root / "source" / "run_autograder")], env=environment, check=True, timeout=300,
                   capture_output=True)
    data = json.loads((root / "results" / "results.json").read_text())
    assert data["score"] == 5 and data["max_score"] == 100
    assert data["visibility"] == "visible" and data["stdout_visibility"] == "hidden"
    assert [t["name"] for t in data["tests"]][-1] == "solved"


def test_the_handout_has_no_solution_and_grades_the_template(run_grader, tmp_path):
    archive = tmp_path / "student-kit.zip"
    assert run_grader("handout", "--out", str(archive), json_report=False).code == 0
    kit = tmp_path / "kit"
    kit.mkdir()
    unzip(archive, kit)
    names = {str(p.relative_to(kit)) for p in kit.rglob("*") if p.is_file()}
    assert {"agent_template.py", "gym_basics.py", "requirements.txt", "README.md", "grader/__main__.py"} <= names
    assert not any(n.startswith(("tests", "benchmarks")) or "solution" in n for n in names)
    solution_lines = ["elite_observations.extend", "agent_solution", "teaching.lockstep", "def play_in_lockstep(agent"]
    for path in kit.rglob("*"):
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            assert not any(line in text for line in solution_lines), path
    readme = (kit / "README.md").read_text(encoding="utf-8")
    assert "## The contract" in readme and "python -m grader" in readme and "notebook" in readme
    # The same files as the folder handout.
    assert names == {str(p.relative_to(kit)) for p in kit.rglob("*") if p.is_file()}
    folder = tmp_path / "folder"
    assert run_grader("handout", "--out", str(folder), json_report=False).code == 0
    assert names == {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


@pytest.mark.slow  # kept out of CI's 20 minutes: the pictures' drawing is unit-tested; run with -m slow
def test_a_batch_draws_each_trained_agents_training_beside_its_results(run_grader, tmp_path):
    folder = tmp_path / "class"
    folder.mkdir()
    shutil.copy(SOLUTION, folder / "alice.py")
    shutil.copy(TEMPLATE, folder / "bob.py")
    results = tmp_path / "results"
    run = run_grader(str(folder), "--check", "solved", "--jobs", "2", "--json-dir", str(results), json_report=False)
    assert run.code == 1
    assert (results / "alice.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (results / "bob.png").exists()  # the template's train() never ran: nothing to draw
    solved = json.loads((results / "alice.json").read_text(encoding="utf-8"))["tests"][0]
    assert "the mean reward of each iteration by round" in solved["output"]


@pytest.mark.slow  # kept out of CI's 20 minutes: the grouping is unit-tested (tests/unit/test_batch.py); run with -m slow
def test_the_class_report_counts_the_catalogues_mistakes(run_grader, tmp_path):
    """Seven students made of the catalogue: three with the old gym step(), two keeping only the episodes
    strictly above the bound, one syntax error, one correct; two checks each."""
    by_id = {entry.id: entry for entry in ENTRIES}
    made_of = {"alice": "old-gym-step", "bob": "old-gym-step", "carol": "old-gym-step",
               "dave": "strictly-above-the-bound", "erin": "strictly-above-the-bound", "frank": "syntax-error",
               "grace": "the-solution-as-it-is"}
    folder = tmp_path / "class"
    folder.mkdir()
    for name, entry_id in made_of.items():
        (folder / f"{name}.py").write_text(by_id[entry_id].text(), encoding="utf-8")
    report = tmp_path / "report.md"
    run = run_grader(str(folder), "--check", "get_samples", "--check", "filter_episodes", "--jobs", "2",
                     "--report", str(report), json_report=False)
    assert run.code == 1
    text = report.read_text(encoding="utf-8")
    # the report escapes what it quotes (grader/markup.py: reward >= reward_bound is written reward &gt;= ...)
    rows = {html.unescape(line.split(" | ")[1]): line for line in text.splitlines() if re.match(r"\| \d+ \| ", line)}
    old_step = next(key for key in rows if key.startswith("old gym API: gymnasium's env.step() returns 5 values"))
    assert rows[old_step].startswith("| 3 |") and rows[old_step].endswith("| get_samples | alice, bob, carol |")
    strict = "Those are the episodes strictly above the bound: keep ties, reward >= reward_bound."
    assert rows[strict].startswith("| 2 |") and rows[strict].endswith("| filter_episodes | dave, erin |")
    not_imported = "not graded: the file could not be imported (see the top of the report)"
    # one submission, though it cost both checks
    assert rows[not_imported].startswith("| 1 |") and rows[not_imported].endswith("| frank |")
    assert len(rows) == 3
    assert "| `get_samples` | 15 | 3 of 7 | 43% |" in text and "| `filter_episodes` | 15 | 4 of 7 | 57% |" in text
    assert (tmp_path / "report-totals.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "![The distribution of totals](report-totals.png)" in text
    assert "   3: old gym API" in run.output and "What the class got wrong" in run.output


def test_a_memory_hungry_submission_costs_only_its_own_check(run_grader, tmp_path, monkeypatch):
    if not os.path.exists("/proc/self/statm"):
        import pytest

        pytest.skip("the memory limit is enforced where /proc tells a process's memory")
    monkeypatch.setenv("GRADER_MEMORY_LIMIT_MB", "1500")
    hungry = tmp_path / "hungry.py"
    hungry.write_text(SOLUTION.read_text(encoding="utf-8").replace(
        "        rewards, episodes = [], []\n        for _ in range(num_episodes):",
        "        hoard = []\n        while True:  # keeps every episode ever played, forever\n"
        "            hoard.append(np.ones(10_000_000))\n"
        "        rewards, episodes = [], []\n        for _ in range(num_episodes):"), encoding="utf-8")
    run = run_grader(str(hungry), "--check", "get_samples", "--check", "filter_episodes")
    assert "used more than 1,500 MB of memory" in run.test("get_samples")["output"]
    assert run.test("filter_episodes")["status"] == "passed"  # the next check got a fresh process
