"""The worked solution keeps the contract, and learns CartPole-v0."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from kitcore.envs import make_env
from grader.evidence.stats import hoeffding_tolerance
from tests.conftest import ROOT, SOLUTION, lecturer_error


class RecordingWrapper(gym.Wrapper):
    """Records every reset and step, to compare get_samples' episodes with what happened."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[dict] = []

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.episodes.append({"observations": [observation], "actions": [], "rewards": [], "ended": None,
                              "round": getattr(self, "round_reset", False)})
        self.round_reset = False
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        episode = self.episodes[-1]
        assert episode["ended"] is None, "stepped after the episode ended"
        episode["actions"].append(int(action))
        episode["rewards"].append(float(reward))
        episode["observations"].append(observation)
        if terminated or truncated:
            episode["ended"] = "terminated" if terminated else "truncated"
        return observation, reward, terminated, truncated, info


def assert_matches_record(rewards, episodes, record):
    assert len(rewards) == len(episodes) == len(record)
    for reward, steps, recorded in zip(rewards, episodes, record):
        assert recorded["ended"] is not None
        assert len(steps) == len(recorded["actions"])
        for (observation, action), expected_observation, expected_action in zip(
                steps, recorded["observations"], recorded["actions"]):
            np.testing.assert_array_equal(observation, expected_observation)
            assert action == expected_action
        assert reward == pytest.approx(sum(recorded["rewards"]))


@pytest.fixture
def agent(solution):
    import keras

    keras.utils.set_random_seed(0)
    env = make_env()
    env.reset(seed=0)
    return solution.Agent(env)


@pytest.mark.parametrize("env_id, observations, actions", [
    ("CartPole-v0", 4, 2), ("Acrobot-v1", 6, 3), ("MountainCar-v0", 2, 3)], ids=["cartpole", "acrobot", "mountaincar"])
def test_sizes_come_from_the_env(solution, env_id, observations, actions):
    agent = solution.Agent(make_env(env_id))
    assert (agent.observations, agent.actions) == (observations, actions)
    assert type(agent.observations) is int and type(agent.actions) is int
    assert agent.model.input_shape == (None, observations)
    assert agent.model.output_shape == (None, actions)


@pytest.mark.parametrize("sizes", [(4, 2), (6, 3), (8, 5)], ids=lambda s: f"{s[0]}in-{s[1]}out")
def test_model_outputs_probability_rows(agent, sizes):
    model = agent.generate_model(num_input_dim=sizes[0], num_output_dim=sizes[1])
    rows = np.asarray(model.predict_on_batch(np.random.default_rng(0).normal(size=(16, sizes[0])) * 5))
    assert rows.shape == (16, sizes[1])
    assert (rows >= 0).all()
    np.testing.assert_allclose(rows.sum(axis=1), 1.0, atol=1e-5)
    assert model.optimizer is not None and "crossentropy" in model.loss


def test_filter_episodes_the_lectorials_example(agent):
    episodes = [[(np.full(4, i, dtype=np.float32), i % 2)] * (i + 1) for i in range(3)]
    x_train, y_train, reward_bound = agent.filter_episodes([50.0, 80.0, 0.0], episodes, 50)
    assert reward_bound == 50.0
    # Episodes 1 and 2 (rewards 50 and 80) are kept: 1 + 2 steps.
    np.testing.assert_array_equal(x_train, np.array([[0] * 4, [1] * 4, [1] * 4], dtype=np.float32))
    np.testing.assert_array_equal(y_train, [0, 1, 1])


@pytest.mark.parametrize("rewards, percentile, kept", [
    ([10.0, 20.0, 20.0, 20.0, 30.0], 50, [1, 2, 3, 4]),
    ([15.0, 15.0, 15.0], 70, [0, 1, 2]),
    ([1.0, 2.0, 3.0, 4.0], 100, [3]),
], ids=["ties-at-the-bound", "all-equal", "only-the-best"])
def test_filter_episodes_keeps_ties(agent, rewards, percentile, kept):
    episodes = [[(np.full(4, i, dtype=np.float32), i % 2)] for i in range(len(rewards))]
    before = copy.deepcopy((rewards, episodes))
    x_train, y_train, reward_bound = agent.filter_episodes(rewards, episodes, percentile)
    assert reward_bound == np.percentile(rewards, percentile)
    np.testing.assert_array_equal(x_train[:, 0], kept)
    np.testing.assert_array_equal(y_train, [i % 2 for i in kept])
    assert repr(before) == repr((rewards, episodes))  # inputs untouched


def test_get_action_follows_the_model(agent):
    """Frequencies within Hoeffding's bound: a correct agent fails with probability < 1e-6."""
    import keras

    model = keras.Sequential([keras.Input((4,)), keras.layers.Dense(2, activation="softmax")])
    model.layers[-1].set_weights([np.zeros((4, 2), np.float32), np.log([0.2, 0.8]).astype(np.float32)])
    agent.model = model  # a swapped-in model takes effect at once
    draws = 2000
    actions = [agent.get_action(np.zeros(4, dtype=np.float32)) for _ in range(draws)]
    assert all(isinstance(a, int) and a in (0, 1) for a in actions)
    assert abs(np.mean(actions) - 0.8) <= hoeffding_tolerance(draws, 1e-6)


def test_get_samples_are_the_episodes_that_happened(agent):
    recorder = RecordingWrapper(make_env(max_episode_steps=15))  # a short limit: some episodes are truncated
    recorder.reset(seed=3)
    recorder.episodes.clear()
    agent.env = recorder
    rewards, episodes = agent.get_samples(8)
    assert_matches_record(rewards, episodes, recorder.episodes)
    assert {e["ended"] for e in recorder.episodes} == {"terminated", "truncated"}


def test_train_returns_one_entry_per_iteration(agent):
    reward_means, reward_bounds = agent.train(percentile=70, num_iterations=3, num_episodes=8)
    assert len(reward_means) == len(reward_bounds) == 3
    assert all(isinstance(value, float) for value in reward_means + reward_bounds)


def test_play_returns_totals_and_keeps_the_model(agent):
    weights = [w.copy() for w in agent.model.get_weights()]
    recorder = RecordingWrapper(make_env())
    agent.env = recorder
    rewards = agent.play(3)
    assert rewards == [sum(e["rewards"]) for e in recorder.episodes]
    assert all(np.array_equal(a, b) for a, b in zip(weights, agent.model.get_weights()))


def run_solution(*arguments: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SOLUTION), "--no-render", *arguments], cwd=ROOT, text=True,
                          capture_output=True, timeout=timeout)


def test_a_short_seeded_training_solves_cartpole(tmp_path):
    """The default run, seed 1: solved within 40 iterations, evaluated over 100 episodes."""
    results_path = tmp_path / "run.json"
    completed = run_solution("--seed", "1", "--iterations", "40", "--json", str(results_path))
    assert completed.returncode == 0, completed.stderr
    results = json.loads(results_path.read_text())
    assert set(results) == {"solved", "iterations", "episodes", "train_seconds", "eval_mean", "eval_episodes"}
    assert results["solved"] and results["eval_mean"] >= 195 and results["eval_episodes"] == 100
    assert "Evaluation over 100 episodes" in completed.stdout
    assert "iteration   1  mean reward" in completed.stdout


def test_the_same_seed_repeats_the_run(tmp_path):
    outputs = []
    for attempt in range(2):
        path = tmp_path / f"run{attempt}.json"
        completed = run_solution("--seed", "7", "--iterations", "4", "--eval-episodes", "20", "--json", str(path))
        assert completed.returncode == 0, completed.stderr
        lines = [line.rsplit("loss", 1)[0] for line in completed.stdout.splitlines() if line.startswith("iteration")]
        outputs.append((lines, json.loads(path.read_text())["eval_mean"]))
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Acrobot-v1"])
def test_other_envs_run(env_id, tmp_path, monkeypatch, capsys):
    import agent_solution

    monkeypatch.chdir(tmp_path)  # in this process (no TensorFlow import of its own); its picture lands here
    code = agent_solution.main(["--no-render", "--env", env_id, "--iterations", "2", "--episodes", "8",
                                "--eval-episodes", "5"])
    output = capsys.readouterr()
    assert code == 0, output.err
    assert "iteration   2" in output.out


@pytest.mark.parametrize("arguments, message", [
    (["--episodes", "0"], "--episodes: must be a positive integer"),
    (["--percentile", "120"], "--percentile: must be a number between 0 and 100"),
    (["--env", "NoSuchEnv-v9"], "--env: unknown gymnasium env id"),
    (["--env", "Pendulum-v1"], "the agent needs Discrete"),
    (["--hidden-units", "many"], "--hidden-units: must be a positive integer, got many"),
    (["--percentile", "abc"], "--percentile: must be a number between 0 and 100, got abc"),
    (["--gradient-steps", "0"], "--gradient-steps: must be a positive integer"),
], ids=["episodes", "percentile", "unknown-env", "continuous-env", "not-a-number", "percentile-not-a-number",
        "agent-setting"])
def test_bad_flags_get_a_one_line_error(arguments, message):
    # In this process (the command line is the same code); one flag also in a process of its own, below.
    code, error_lines, stderr = lecturer_error(*arguments)
    assert code == 2 and len(error_lines) == 1 and message in error_lines[0], stderr
    assert "Traceback" not in stderr


def test_a_bad_flag_in_a_process_of_its_own_gets_a_one_line_error():
    completed = run_solution("--env", "NoSuchEnv-v9", timeout=120)
    assert completed.returncode == 2
    error_lines = [line for line in completed.stderr.splitlines() if "error" in line]
    assert len(error_lines) == 1 and "--env: unknown gymnasium env id" in error_lines[0], completed.stderr
    assert "Traceback" not in completed.stderr
