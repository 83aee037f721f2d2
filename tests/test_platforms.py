"""Where students work: notebooks, conda, and Windows-style paths and files."""

from __future__ import annotations

import json
import re

from tests.conftest import ROOT, SOLUTION

QUICK_CHECKS = ["--check", "init", "--check", "get_samples", "--check", "filter_episodes", "--check", "play"]


def requirement_names(lines) -> set[str]:
    names = set()
    for line in lines:
        line = line.split("#")[0].strip()
        match = re.match(r"([A-Za-z0-9_.-]+)", line)
        if match:
            names.add(match.group(1).lower().replace("_", "-"))
    return names


def test_environment_yml_and_requirements_name_the_same_packages():
    requirements = requirement_names((ROOT / "requirements.txt").read_text().splitlines())
    conda_lines = []
    for line in (ROOT / "environment.yml").read_text().splitlines():
        item = re.match(r"\s*-\s+(.*)", line)
        if item and not item.group(1).startswith(("pip:", "conda-forge")):
            conda_lines.append(item.group(1))
    conda = requirement_names(conda_lines) - {"python", "pip"}
    assert conda == requirements, (conda ^ requirements)


def notebook_of(cells: list[tuple[str, str]]) -> str:
    return json.dumps({"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": [
        {"cell_type": kind, "metadata": {}, "source": source.splitlines(keepends=True),
         **({"outputs": [], "execution_count": None} if kind == "code" else {})} for kind, source in cells]})


def test_a_notebook_gets_the_same_report_as_its_py_file(run_grader, tmp_path):
    source = SOLUTION.read_text(encoding="utf-8")
    head, agent_and_rest = source.split("class Agent:", 1)
    notebook = tmp_path / "my_agent.ipynb"
    notebook.write_text(notebook_of([
        ("markdown", "# My agent\nThe cross-entropy method."),
        ("code", "%matplotlib inline\n!pip install gymnasium\n" + head),
        ("code", "class Agent:" + agent_and_rest.split('\nif __name__ == "__main__":')[0]),
        ("markdown", "## Training"),
        ("code", "agent = Agent(make_env())\nagent.train(70, 50, 16)\nfor episode in range(3):\n    agent.play(1)"),
        ("code", "%%time\nagent.play(3, render=True)"),
    ]), encoding="utf-8")
    from_notebook = run_grader(str(notebook), *QUICK_CHECKS)
    from_file = run_grader(str(SOLUTION), *QUICK_CHECKS)
    assert from_notebook.code == from_file.code == 0
    assert [(t["name"], t["score"], t["output"]) for t in from_notebook.results["tests"]] == \
        [(t["name"], t["score"], t["output"]) for t in from_file.results["tests"]]
    note = next(line for line in from_notebook.output.splitlines() if "From the notebook" in line)
    # The set-up calls of the solution's head (os.environ.setdefault, warnings.filterwarnings) are kept, as the .py
    # file runs them; the cells are numbered as the notebook shows them, the Markdown ones counted.
    assert "left out 4 top-level statements that run code (training, playing, printing) in cells 5, 6" in note, note


def test_a_broken_notebook_gets_a_clear_report(run_grader, tmp_path):
    not_json = tmp_path / "broken.ipynb"
    not_json.write_text("{ this is not json", encoding="utf-8")
    run = run_grader(str(not_json), "--check", "init")
    assert run.code == 1 and "is not a readable notebook" in run.test("init")["output"]
    bad_cell = tmp_path / "bad_cell.ipynb"
    bad_cell.write_text(notebook_of([("code", "import numpy"), ("code", "def broken(:\n    pass")]), encoding="utf-8")
    run = run_grader(str(bad_cell), "--check", "init")
    assert "cell 2 has a syntax error on line 1" in run.test("init")["output"]
    no_agent = tmp_path / "no_agent.ipynb"
    no_agent.write_text(notebook_of([("code", "class MyAgent:\n    pass")]), encoding="utf-8")
    run = run_grader(str(no_agent), "--check", "init")
    assert "defines no class Agent (classes found: MyAgent)" in run.test("init")["output"]


def test_a_windows_style_file_in_a_folder_with_spaces_and_umlauts(run_grader, tmp_path):
    folder = tmp_path / "Jürgen Müller" / "Desktop"
    folder.mkdir(parents=True)
    path = folder / "agent template.py"
    text = SOLUTION.read_text(encoding="utf-8").replace("\n", "\r\n")
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))  # a UTF-8 BOM, as Notepad writes it
    run = run_grader(str(path), *QUICK_CHECKS)
    assert run.code == 0, run.output
    assert "Jürgen Müller" in run.output


def test_submissions_run_in_spawned_processes():
    """Spawn is the start method on Windows and macOS; the grader uses it everywhere."""
    import inspect

    from grader.sandbox import runner as sandbox

    assert 'get_context("spawn")' in inspect.getsource(sandbox.Sandbox.start)
