"""The lecturer's tools: the settings, the learning curve, save and load, a GIF, and the sweep."""

from __future__ import annotations

import contextlib
import csv
import io
import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from kitcore.envs import make_env
from grader.evidence.stats import hoeffding_tolerance
from kitcore.policy import policy_of, sample_actions
from teaching.lockstep import live_agent_class
from teaching.run import load_model_for, train_agent
from teaching.settings import Settings, agent_settings, parse_settings
from tests.conftest import ROOT, SOLUTION, lecturer_error
from tests.test_solution import RecordingWrapper, assert_matches_record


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
                             "--hidden-units", "32", "--plot", str(folder / "curve.png"), "--save", str(folder / "model.keras"),
                             "--gif", str(folder / "play.gif"))
    assert completed.returncode == 0, completed.stderr
    return folder, completed.stdout


def test_the_learning_curve_is_a_real_png_and_its_path_is_said(trained):
    folder, output = trained
    assert_real_png(folder / "curve.png", (800, 450))
    assert f"Learning curve saved to {folder / 'curve.png'}" in output


def test_hidden_units_from_the_command_line_reach_the_trained_network(trained):
    """docs/teaching.md's "increase the number of nodes": --hidden-units 32 trains, saves and says a 32-unit network."""
    import keras

    folder, output = trained
    assert "hidden units 32" in output.splitlines()[0]
    assert keras.models.load_model(folder / "model.keras").layers[0].units == 32


def test_the_gif_records_the_trained_agent(trained):
    from PIL import Image

    folder, output = trained
    with Image.open(folder / "play.gif") as image:
        assert image.size == (600, 400) and image.n_frames > 5
    assert "frames of the agent playing" in output


def test_save_and_load_give_the_same_action_probabilities(solution, tmp_path):
    agent = solution.Agent(make_env())
    agent.train(percentile=70, num_iterations=2, num_episodes=8)
    path = str(tmp_path / "agent.keras")
    agent.model.save(path)
    fresh = solution.Agent(make_env())
    fresh.model = load_model_for(path, fresh)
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
        code, errors, stderr = lecturer_error("--load", str(path))  # in this process: the same command line
        assert code == 2 and len(errors) == 1 and message in errors[0], stderr
        assert "Traceback" not in stderr


def test_the_sweep_writes_one_csv_row_per_run_and_a_plot(tmp_path):
    sweep_csv, sweep_png = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    completed = run_solution("sweep", "--hidden-units", "8,16", "--episodes", "8", "--percentile", "70", "--seeds", "2",
                             "--iterations", "2", "--eval-episodes", "5", "--csv", str(sweep_csv),
                             "--plot", str(sweep_png))
    assert completed.returncode == 0, completed.stderr
    rows = list(csv.DictReader(sweep_csv.open(encoding="utf-8")))
    assert [(r["hidden_units"], r["seed"]) for r in rows] == [("8", "1"), ("8", "2"), ("16", "1"), ("16", "2")]
    assert {"solved", "iterations", "episodes_played", "seconds", "eval_mean"} <= set(rows[0])
    assert all(r["iterations"] == "2" for r in rows)  # capped: reported as such
    assert "[4/4]" in completed.stdout and "left" in completed.stdout and "2 capped" in completed.stdout
    assert re.search(r"^4 runs in \d+ s; one predict_on_batch call of the agent's network: [\d.]+ ms",
                     completed.stdout, re.M), completed.stdout
    assert_real_png(sweep_png, (1100, 250))


def test_lockstep_sampling_draws_each_row_with_its_probabilities():
    """Frequencies within Hoeffding's bound for every row and action: a correct sampler fails with p < 1e-6."""
    np.random.seed(0)
    probabilities = np.array([[0.3, 0.7, 0.0], [0.9, 0.05, 0.05]], dtype=np.float32)
    draws = 5000
    actions = np.stack([sample_actions(probabilities) for _ in range(draws)])
    assert actions.shape == (draws, 2) and set(np.unique(actions)) <= {0, 1, 2}
    tolerance = hoeffding_tolerance(draws, 1e-6 / probabilities.size)
    for row, expected in enumerate(probabilities):
        frequencies = np.bincount(actions[:, row], minlength=3) / draws
        assert np.abs(frequencies - expected).max() <= tolerance, (row, frequencies)


class RoundMarkingVectorEnv(gym.vector.SyncVectorEnv):
    """Marks the episodes that a reset() of the whole batch starts (not the automatic resets)."""

    def reset(self, **kwargs):
        for recorder in self.recorders:
            recorder.round_reset = True
        return super().reset(**kwargs)


def test_lockstep_samples_are_the_episodes_that_happened(solution):
    recorders = [RecordingWrapper(make_env(max_episode_steps=15)) for _ in range(4)]
    vector_env = RoundMarkingVectorEnv([lambda r=r: r for r in recorders])
    vector_env.recorders = recorders
    live_class = live_agent_class(solution.Agent, hidden_units=16, learning_rate=0.01)
    agent = live_class(make_env(max_episode_steps=15), vector_env)
    vector_env.reset(seed=5)
    for recorder in recorders:
        recorder.episodes.clear()
    rewards, episodes = agent.get_samples(6)  # two rounds: 4 copies, then the first 2 of 4
    record = []
    for round_number, copies in enumerate([4, 2]):
        for recorder in recorders[:copies]:
            started_by_rounds = [e for e in recorder.episodes if e.get("round")]
            record.append(started_by_rounds[round_number])
    assert_matches_record(rewards, episodes, record)


def test_settings_reach_the_agent_through_a_subclass_and_never_leak(solution):
    """A run with 8 hidden units leaves solution.Agent as it was: the next agent has the class's own units."""
    defaults = agent_settings(solution.Agent)
    chosen = {"hidden_units": 8, "learning_rate": 0.05, "gradient_steps": 1}
    agent, means, _bounds, _seconds = train_agent(solution.Agent, Settings(seed=3, iterations=1, episodes=4,
                                                                          agent=chosen), quiet=True)
    assert len(means) == 1 and agent.model.layers[0].units == 8 and agent.model.optimizer.learning_rate == 0.05
    assert agent.gradient_steps == 1 and int(agent.model.optimizer.iterations) == 1  # one step, one iteration
    assert isinstance(agent, solution.Agent) and type(agent) is not solution.Agent
    assert agent_settings(solution.Agent) == defaults
    assert solution.Agent(make_env()).model.layers[0].units == defaults["hidden_units"]
    with pytest.raises(TypeError, match="no setting hidden"):
        live_agent_class(solution.Agent, hidden=8)  # a misspelt setting is not silently ignored


def test_every_agent_setting_is_a_flag_whose_default_is_the_class_value(solution):
    """The Agent is the one source of its settings: the command line reads them from whatever class it is given."""
    assert agent_settings(solution.Agent) == {"hidden_units": solution.Agent.hidden_units,
                                              "learning_rate": solution.Agent.learning_rate,
                                              "gradient_steps": solution.Agent.gradient_steps}
    assert parse_settings(solution.Agent, []).agent == agent_settings(solution.Agent)

    class Wider(solution.Agent):
        hidden_units = 256
        gradient_steps = 2

    settings = parse_settings(Wider, ["--gradient-steps", "8", "--hidden", "32"])  # --hidden: argparse's short form
    assert settings.agent == {"hidden_units": 32, "learning_rate": solution.Agent.learning_rate, "gradient_steps": 8}
    assert parse_settings(Wider, []).agent["hidden_units"] == 256


def lecturer_help(*arguments: str) -> tuple[int, str]:
    """(exit code, stdout) of the lecturer's command line asked for help, in this process."""
    import agent_solution

    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), pytest.raises(SystemExit) as exited:
        agent_solution.main([*arguments, "--help"])
    return exited.value.code, stdout.getvalue()


def test_the_help_shows_every_setting_with_its_docstring():
    code, text = lecturer_help()
    assert code == 0
    for flag, words in [("--hidden-units", "units in the hidden layer"), ("--learning-rate", "Adam's learning rate"),
                        ("--gradient-steps", "gradient steps on each iteration's elite"),
                        ("--episodes", "episodes played per iteration")]:
        assert flag in text and words in " ".join(text.split()), flag


def test_the_sweeps_help_gives_every_option_its_help_and_default(solution):
    """One name per setting, the lecture's (--hidden-units), and --hidden for short in both, as argparse allows."""
    from teaching.sweep import sweep_arguments

    code, text = lecturer_help("sweep")
    assert code == 0
    entries = re.split(r"\n  (?=-)", text.split("options:", 1)[1])[1:]  # one per option, its help included
    flags = [entry.split(None, 1)[0].rstrip(",") for entry in entries]
    assert set(flags) == {"-h", "--env", "--hidden-units", "--episodes", "--percentile", "--seeds", "--iterations",
                          "--max-seconds", "--eval-episodes", "--csv", "--plot", "--no-plot"}
    for flag, entry in zip(flags, entries):
        words = " ".join(entry.split())
        assert len(words.split()) > 3, entry  # a help text, not the flag alone
        if flag != "-h":
            assert "(default:" in words, entry
    assert "--hidden " not in text and "--hidden," not in text  # the one name
    assert sweep_arguments(["--hidden", "8,16"]).hidden_units == [8, 16]
    assert parse_settings(solution.Agent, ["--hidden", "8"]).agent["hidden_units"] == 8


def test_the_live_runs_gradient_steps_are_the_lectures_traced_once(solution):
    """teaching/fitting.py: train_on_batch on elites of four sizes gives the lecture Agent's own losses and weights,
    with one trace of the train step; fit, which Keras feeds a dataset, still works."""
    import keras

    from teaching.fitting import tracing_count

    rng = np.random.default_rng(0)
    batches = [(rng.normal(size=(rows, 4)).astype(np.float32), rng.integers(0, 2, rows)) for rows in (30, 57, 12, 90)]
    trained = []
    for agent_class in (solution.Agent, live_agent_class(solution.Agent)):
        keras.utils.set_random_seed(4)
        agent = agent_class(make_env())
        losses = [float(agent.model.train_on_batch(x, y)) for x, y in batches for _step in range(2)]
        trained.append((agent, losses))
    (lecture, lecture_losses), (live, live_losses) = trained
    np.testing.assert_allclose(live_losses, lecture_losses, rtol=1e-6)
    for live_weights, lecture_weights in zip(live.model.get_weights(), lecture.model.get_weights()):
        np.testing.assert_allclose(live_weights, lecture_weights, rtol=1e-5, atol=1e-7)
    assert tracing_count(live.model) == 1 and tracing_count(lecture.model) is None
    x, y = batches[0]
    history = live.model.fit(x, y, epochs=2, batch_size=10, verbose=0)
    assert len(history.history["loss"]) == 2 and np.isfinite(history.history["loss"]).all()


def test_learning_curves_drawn_in_threads_are_the_pictures_drawn_alone(tmp_path):
    """kitcore.plots draws Figures of its own under one lock: a batch's threads do not garble each other's."""
    import concurrent.futures

    from kitcore.plots import plot_learning_curve

    def draw(index: int) -> bytes:
        path = tmp_path / f"curve{index}.png"
        means = [10.0 + 20 * step + index for step in range(9)]
        plot_learning_curve(str(path), means, [mean + 15 for mean in means], title=f"curve {index % 4}",
                            percentile=70, bar=195.0, evaluation=190.0 + index % 4, evaluation_episodes=100,
                            checkups=[{"iteration": 5, "mean": 120.0, "passed": False}], top=200.0)
        return path.read_bytes()

    alone = [draw(index) for index in range(8)]
    with concurrent.futures.ThreadPoolExecutor(max_workers=8) as pool:
        together = list(pool.map(draw, range(8)))
    assert together == alone
    assert_real_png(tmp_path / "curve0.png", (800, 450))


def test_the_numpy_forward_pass_computes_what_keras_computes():
    """Dense stacks of any known activation (the solution's, a functional one, no bias); anything else via Keras."""
    import keras

    keras.utils.set_random_seed(0)
    inputs = keras.Input((6,))
    hidden = keras.layers.Dense(16, activation="tanh")(inputs)
    hidden = keras.layers.Dense(8, activation="sigmoid", use_bias=False)(hidden)
    models = [
        keras.Sequential([keras.Input((4,)), keras.layers.Dense(128, activation="relu"),
                          keras.layers.Dense(2, activation="softmax")]),
        keras.Model(inputs, keras.layers.Dense(3, activation="softmax")(hidden)),
        keras.Sequential([keras.Input((4,)), keras.layers.Dense(32, activation="relu"), keras.layers.Dropout(0.5),
                          keras.layers.Dense(2, activation="softmax")]),
    ]
    rng = np.random.default_rng(0)
    for model in models:
        observations = rng.normal(size=(64, model.input_shape[-1])).astype(np.float32) * 3
        np.testing.assert_allclose(policy_of(model)(observations), model.predict_on_batch(observations),
                                   rtol=1e-5, atol=1e-6)
        model.layers[-1].set_weights([w + 1 for w in model.layers[-1].get_weights()])  # retrained: read anew
        np.testing.assert_allclose(policy_of(model)(observations), model.predict_on_batch(observations),
                                   rtol=1e-5, atol=1e-6)
