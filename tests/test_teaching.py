"""The lecturer's tools: the learning curve, save and load, a GIF, and the sweep."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT, SOLUTION


def run_solution(*arguments: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SOLUTION), *arguments], cwd=ROOT, text=True, capture_output=True,
                          timeout=timeout)


def assert_real_png(path, size):
    from PIL import Image

    with Image.open(path) as image:
        assert image.format == "PNG" and image.size == size
        pixels = np.asarray(image.convert("L"), dtype=float)
    assert pixels.std() > 10  # lines and text, not a blank canvas
    assert (pixels < 128).mean() > 0.005


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One short training that saves a curve, a model and a GIF."""
    folder = tmp_path_factory.mktemp("trained")
    completed = run_solution("--iterations", "4", "--episodes", "16", "--eval-episodes", "10", "--no-render",
                             "--plot", str(folder / "curve.png"), "--save", str(folder / "model.keras"),
                             "--gif", str(folder / "play.gif"))
    assert completed.returncode == 0, completed.stderr
    return folder, completed.stdout


def test_the_learning_curve_is_a_real_png_and_its_path_is_said(trained):
    folder, output = trained
    assert_real_png(folder / "curve.png", (800, 450))
    assert f"Learning curve saved to {folder / 'curve.png'}" in output


def test_the_gif_records_the_trained_agent(trained):
    from PIL import Image

    folder, output = trained
    with Image.open(folder / "play.gif") as image:
        assert image.size == (600, 400) and image.n_frames > 5
    assert "frames of the agent playing" in output


def test_save_and_load_give_the_same_action_probabilities(solution, tmp_path):
    from grader.envs import make_env

    agent = solution.Agent(make_env())
    agent.train(percentile=70, num_iterations=2, num_episodes=8)
    path = str(tmp_path / "agent.keras")
    agent.model.save(path)
    fresh = solution.Agent(make_env())
    fresh.model = solution.load_model_for(path, fresh)
    observations = np.random.default_rng(0).normal(size=(32, 4)).astype(np.float32)
    np.testing.assert_allclose(fresh.model.predict_on_batch(observations), agent.model.predict_on_batch(observations),
                               rtol=1e-6)


def test_load_skips_training(trained):
    folder, _output = trained
    completed = run_solution("--load", str(folder / "model.keras"), "--eval-episodes", "10", "--no-render")
    assert completed.returncode == 0, completed.stderr
    assert "Loaded" in completed.stdout and "iteration   1" not in completed.stdout


def test_a_mismatched_or_broken_model_file_gets_one_line(trained, tmp_path):
    acrobot = tmp_path / "acrobot.keras"
    assert run_solution("--env", "Acrobot-v1", "--iterations", "1", "--episodes", "2", "--eval-episodes", "2",
                        "--no-render", "--no-plot", "--save", str(acrobot)).returncode == 0
    broken = tmp_path / "broken.keras"
    broken.write_bytes(b"not a model at all")
    for path, message in [(acrobot, "model for 6 observations and 3 actions; this env has 4 and 2"),
                          (broken, "could not read"), (tmp_path / "missing.keras", "no such file")]:
        completed = run_solution("--load", str(path), "--no-render")
        assert completed.returncode == 2
        errors = [line for line in completed.stderr.splitlines() if "error" in line]
        assert len(errors) == 1 and message in errors[0], completed.stderr
        assert "Traceback" not in completed.stderr


def test_the_sweep_writes_one_csv_row_per_run_and_a_plot(tmp_path):
    sweep_csv, sweep_png = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    completed = run_solution("sweep", "--hidden", "8,16", "--episodes", "8", "--percentile", "70", "--seeds", "2",
                             "--iterations", "2", "--eval-episodes", "5", "--csv", str(sweep_csv),
                             "--plot", str(sweep_png))
    assert completed.returncode == 0, completed.stderr
    rows = list(csv.DictReader(sweep_csv.open(encoding="utf-8")))
    assert [(r["hidden"], r["seed"]) for r in rows] == [("8", "1"), ("8", "2"), ("16", "1"), ("16", "2")]
    assert {"solved", "iterations", "episodes_played", "seconds", "eval_mean"} <= set(rows[0])
    assert all(r["iterations"] == "2" for r in rows)  # capped: reported as such
    assert "[4/4]" in completed.stdout and "left" in completed.stdout and "2 capped" in completed.stdout
    assert_real_png(sweep_png, (1100, 250))
