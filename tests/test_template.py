"""The student's template runs out of the box and matches the solution's contract."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys

from tests.conftest import ROOT, SOLUTION, TEMPLATE

METHODS = ["__init__", "generate_model", "get_action", "get_samples", "filter_episodes", "train", "play"]


def agent_methods(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    agent = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "Agent")
    return agent, {node.name: node for node in agent.body if isinstance(node, ast.FunctionDef)}


def test_the_template_plays_at_random_out_of_the_box():
    completed = subprocess.run([sys.executable, str(TEMPLATE)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    scores = [line for line in completed.stdout.splitlines() if line.startswith("Scored ")]
    assert len(scores) == 3
    assert "Average score over 3 episodes" in completed.stdout
    assert "Traceback" not in completed.stderr


def test_template_and_solution_share_signatures_and_docstrings():
    template_class, template = agent_methods(TEMPLATE)
    solution_class, solution = agent_methods(SOLUTION)
    assert list(template) == list(solution) == METHODS  # the same methods, in the same order
    assert ast.get_docstring(template_class).split("Functions you should use")[0] == \
        ast.get_docstring(solution_class).split("Functions you should use")[0]
    for name in METHODS:
        assert ast.dump(template[name].args) == ast.dump(solution[name].args), name
        assert ast.get_docstring(template[name]) == ast.get_docstring(solution[name]), name


def test_every_blank_is_marked_for_the_student():
    _agent, template = agent_methods(TEMPLATE)
    source = TEMPLATE.read_text(encoding="utf-8")
    for name in ["__init__", "generate_model", "get_action", "get_samples", "filter_episodes", "train"]:
        segment = ast.get_source_segment(source, template[name])
        assert "# TODO(student):" in segment, name
    assert "TODO(student)" not in ast.get_source_segment(source, template["play"])
    assert "TODO(student)" not in SOLUTION.read_text(encoding="utf-8")


def run_alone(tmp_path, file, *arguments):
    """Run a copy of the kit's file from a folder that holds nothing else, with nothing of the kit on the path."""
    shutil.copy(file, tmp_path / file.name)
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    environment["SDL_VIDEODRIVER"] = environment["SDL_AUDIODRIVER"] = "dummy"
    return subprocess.run([sys.executable, *arguments], cwd=tmp_path, env=environment, capture_output=True,
                          text=True, timeout=180)


def test_the_template_runs_alone_in_an_empty_folder(tmp_path):
    """As in Colab or a notebook without the kit's folder."""
    completed = run_alone(tmp_path, TEMPLATE, TEMPLATE.name)
    assert completed.returncode == 0, completed.stderr
    assert "Average score over 3 episodes" in completed.stdout
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "__pycache__") == [TEMPLATE.name]


def test_gym_basics_runs_alone_in_an_empty_folder(tmp_path):
    completed = run_alone(tmp_path, ROOT / "gym_basics.py", "gym_basics.py", "spaces")
    assert completed.returncode == 0, completed.stderr
    assert "pole angle" in completed.stdout.lower()


def test_the_lectures_agent_learns_alone_in_an_empty_folder(tmp_path):
    """The solution's Agent needs nothing of the kit; only its main() hands over to teaching/."""
    script = ("import gymnasium, agent_solution\n"
              "agent = agent_solution.Agent(gymnasium.make(agent_solution.ENV_ID))\n"
              "means, bounds = agent.train(percentile=70, num_iterations=2, num_episodes=4)\n"
              "print('iterations', len(means))\n")
    completed = run_alone(tmp_path, SOLUTION, "-c", script)
    assert completed.returncode == 0, completed.stderr
    assert "iterations 2" in completed.stdout
