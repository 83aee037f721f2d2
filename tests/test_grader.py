"""The grader's command line, its reports, and its verdicts on the solution and the template."""

from __future__ import annotations

import re

import pytest

from grader.registry import CHECKS, check_ids
from tests.conftest import SOLUTION, TEMPLATE


def test_the_solution_gets_full_marks(run_grader):
    run = run_grader(str(SOLUTION))
    assert run.code == 0, run.output
    assert run.results["score"] == run.results["max_score"] == 100
    assert [t["name"] for t in run.results["tests"]] == check_ids()
    assert re.search(r"solved round 1: 5 iterations", run.output)
    assert "started alongside the checks above" in run.output
    assert re.search(r"check-up: \d+ episodes average (19[789]\.\d|200\.0) ± \d+\.\d: ready", run.output)
    assert re.search(r"the evaluation: mean \d+\.\d ± \d+\.\d over \d+ episodes \(min \d+\): solved",
                     run.test("solved")["output"])
    assert last_step(run) == "none, every check passed."


def test_the_untouched_template_is_reported_as_not_implemented(run_grader):
    run = run_grader(str(TEMPLATE), "--quick")
    assert run.code == 1
    for check_id in ["get_action", "get_samples", "filter_episodes", "train"]:
        assert "not implemented yet" in run.test(check_id)["output"], check_id
    # train stops at the model generate_model does not build yet, before any training, and says both
    assert "fix generate_model first" in run.test("train")["output"]
    assert "Agent.train still has its TODO(student) marker" in run.test("train")["output"]
    assert "returned None: not implemented yet" in run.test("generate_model")["output"]
    assert "hard-coded" in run.test("init")["output"]
    assert run.test("play")["status"] == "passed"  # play is the template's worked example
    assert "Traceback" not in run.output
    # The report ends with the first TODO that fails (the catalogue's template-filled-to-* entries walk them all).
    assert last_step(run).startswith("fix init: ") and "hard-coded" in last_step(run)


@pytest.mark.slow  # the catalogue's mistakes each prove the same in CI, on its own check and no other
def test_one_broken_method_costs_only_its_own_checks(run_grader, tmp_path):
    broken = tmp_path / "broken_model.py"
    broken.write_text(SOLUTION.read_text().replace(
        "        model = keras.Sequential(\n", "        raise ValueError('oops')\n        model = keras.Sequential(\n"))
    run = run_grader(str(broken), "--quick")
    assert run.lost() == {"generate_model", "train"}
    assert "ValueError: oops" in run.test("generate_model")["output"]


def test_the_json_follows_gradescopes_schema(run_grader):
    run = run_grader(str(SOLUTION), "--check", "filter_episodes", "--check", "play")
    assert set(run.results) >= {"score", "max_score", "execution_time", "tests"}
    assert isinstance(run.results["execution_time"], float)
    for test in run.results["tests"]:
        assert set(test) >= {"name", "score", "max_score", "status", "output", "execution_time"}
        assert test["status"] in ("passed", "failed")


def last_step(run) -> str:
    """The report's last line, after the table and the time: what to fix next."""
    match = re.search(r"\(\d+\.\d s\)\nNext step: (.*)\Z", run.output, re.S)
    assert match, run.output[-500:]
    return " ".join(match.group(1).split())


TIMINGS = re.compile(r"\d+(\.\d+)? ?(s|ms)\b")
"""What differs between two runs of one grade: the seconds and milliseconds measured (a check's time, a round's
seconds of training, get_action's cost per call). Nothing else may."""


def comparable(run):
    """The report without its timings: each check's score and words, the total and the next step."""
    tests = [(t["name"], t["score"], TIMINGS.sub("<time>", t["output"])) for t in run.results["tests"]]
    return tests, run.results["score"], TIMINGS.sub("<time>", last_step(run))


def test_the_same_seed_gives_the_same_report(run_grader):
    """The same file, seed and machine give the same score and report, the training included: every decision
    reads the grader's seeded episodes, not the clock (docs/grader.md, "Reproducible")."""
    arguments = ["--check", "get_samples", "--check", "play", "--check", "get_action", "--check", "train", "-v"]
    first = run_grader(str(SOLUTION), "--seed", "11", *arguments)
    second = run_grader(str(SOLUTION), "--seed", "11", *arguments)
    assert comparable(first) == comparable(second)
    assert first.results["score"] == first.results["max_score"]


def test_the_seed_changes_the_episodes(run_grader, monkeypatch):
    first = run_grader(str(SOLUTION), "--seed", "11", "--check", "play", "-v")
    monkeypatch.setenv("GRADER_SEED", "12")  # the hosted graders' way to set it
    second = run_grader(str(SOLUTION), "--check", "play", "-v")
    assert first.test("play")["output"] != second.test("play")["output"]


def test_list_shows_every_check_and_points_summing_to_100(run_grader):
    run = run_grader("--list")
    assert run.code == 0
    for check in CHECKS:
        assert re.search(rf"^{check.id}\s+{check.points:g}\s", run.output, re.M)
    assert sum(check.points for check in CHECKS) == 100
    assert max(CHECKS, key=lambda c: c.points).id == "solved"


@pytest.mark.parametrize("arguments, message", [
    (["no_such_file.py"], "no such file: no_such_file.py"),
    ([str(SOLUTION), "--check", "nonsense"], "invalid choice: 'nonsense'"),
    ([str(SOLUTION), "--budget", "-5"], "argument --budget: must be a positive number"),
    ([str(SOLUTION.parent / "pytest.ini")], "is neither a .py file nor a notebook"),
], ids=["missing-file", "unknown-check", "negative-budget", "not-python"])
def test_usage_errors_exit_2_with_one_line(run_grader, arguments, message):
    run = run_grader(*arguments)
    assert run.code == 2
    lines = [line for line in run.errors.splitlines() if "error" in line]
    assert len(lines) == 1 and message in lines[0], run.errors
    assert run.results is None


class AlwaysLeft:
    """A network that always pushes the cart left, counting how many observations it was asked about."""

    def __init__(self):
        self.rows = 0

    def __call__(self, observations):
        import numpy as np

        self.rows += len(observations)
        return np.tile([1.0, 0.0], (len(observations), 1))


def test_lockstep_play_gives_up_once_the_mean_is_out_of_reach():
    from grader.sandbox import network

    seeds = list(range(10))
    played = network.play(AlwaysLeft(), "CartPole-v0", seeds, timeout=30)
    assert "gave_up" not in played and all(8 <= total <= 11 for total in played["totals"])  # pushed over fast
    reachable = network.play(AlwaysLeft(), "CartPole-v0", seeds, timeout=30, give_up_below=5)
    assert reachable["totals"] == played["totals"]
    policy = AlwaysLeft()
    doomed = network.play(policy, "CartPole-v0", seeds, timeout=30, give_up_below=198)
    # 10 episodes may fall 20 short of 200 in all: the first to end (8-11 steps) settles it.
    assert doomed["gave_up"] and doomed["settled_by"] == min(played["totals"])
    assert policy.rows < sum(played["totals"])


def test_the_network_must_give_probabilities():
    import numpy as np

    from grader.sandbox import network

    scores = network.play(lambda observations: np.ones((len(observations), 2)), "CartPole-v0", [1, 2], timeout=30)
    assert "softmax" in scores["error"]
    narrow = network.play(lambda observations: np.ones((len(observations), 1)), "CartPole-v0", [1, 2], timeout=30)
    assert "shape" in narrow["error"]


def test_solved_run_alongside_is_stopped_as_soon_as_train_shows_it_cannot_be_earned(run_grader, tmp_path):
    import multiprocessing

    broken = tmp_path / "train_raises.py"
    broken.write_text(SOLUTION.read_text().replace(
        "        spec = self.env.spec\n", "        raise RuntimeError('train is broken')\n", 1))
    run = run_grader(str(broken), "--check", "train", "--check", "solved")
    assert "RuntimeError: train is broken" in run.test("train")["output"]
    assert run.test("solved")["output"].startswith("not attempted: train() does not run")
    assert run.test("solved")["score"] == 0
    # Not waited for: its child was stopped when train's verdict came, before a round or its report started.
    assert "started alongside" not in run.output and multiprocessing.active_children() == []


@pytest.mark.slow  # 30 s of waiting, kept out of CI's 20 minutes: the catalogue's endless-loop entry waits for the
# same time limit in a real process, and tests/unit/test_check_train.py and test_check_solved.py hold train and
# solved not attempted after it; run with -m slow
def test_a_get_samples_that_never_ends_costs_its_time_limit_once(run_grader, tmp_path):
    endless = tmp_path / "endless.py"
    endless.write_text(SOLUTION.read_text().replace(
        "                if terminated or truncated:  # the pole fell, or the 200-step limit\n                    break",
        "                if terminated or truncated:  # the pole fell, or the 200-step limit\n                    continue"))
    run = run_grader(str(endless), "--check", "get_samples", "--check", "train", "--check", "solved")
    assert "did not finish within 30 s" in run.test("get_samples")["output"]
    for check_id in ("train", "solved"):
        assert run.test(check_id)["output"].startswith("not attempted"), run.test(check_id)["output"]
    # The endless loop was waited for once, in its own check, not once per check that runs through it.
    assert [test["name"] for test in run.results["tests"] if "did not finish" in test["output"]] == ["get_samples"]
    assert "solved round" not in run.output


def test_the_child_started_for_solved_is_stopped_when_there_is_nothing_to_grade(run_grader, tmp_path):
    import multiprocessing
    import threading

    renamed = tmp_path / "no_agent.py"
    renamed.write_text(SOLUTION.read_text().replace("class Agent:", "class MyAgent:", 1))
    run = run_grader(str(renamed))
    assert run.code == 1 and run.results["score"] == 0
    assert "started alongside" not in run.output
    assert "defines no class Agent" in run.test("solved")["output"]
    # Its child imported the file next to the first one; neither outlives the report.
    assert multiprocessing.active_children() == []
    assert not any(thread.name == "grader-alongside" for thread in threading.enumerate())


def test_a_get_action_too_slow_to_test_is_told_its_speed(run_grader, tmp_path):
    slow = tmp_path / "slow_get_action.py"
    slow.write_text(SOLUTION.read_text().replace(
        "        batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)",
        "        time.sleep(0.1)\n        batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)", 1))
    run = run_grader(str(slow), "--check", "get_action")
    output = run.test("get_action")["output"]
    assert run.test("get_action")["score"] == 0
    assert re.search(r"get_action takes 1\d\d ms per call: too slow to test", output), output
    assert "predict_on_batch" in output


def test_a_check_added_to_the_registry_alone_is_graded_and_reported(run_grader, monkeypatch):
    """One line in grader.registry, and --check, the run, the report and the JSON all have it."""
    from grader import registry
    from grader.check import Check

    def check_docstrings(ctx, result):
        """Every method of the contract has a docstring (read from what the child described)."""
        result.score = result.max_score if ctx.description.get("has_agent") else 0

    monkeypatch.setattr(registry, "CHECKS", [*registry.CHECKS, Check("docstrings", 5, "docstrings", None,
                                                                     check_docstrings)])
    run = run_grader(str(SOLUTION), "--check", "play", "--check", "docstrings")
    assert run.code == 0, run.output
    assert [(t["name"], t["score"]) for t in run.results["tests"]] == [("play", 5), ("docstrings", 5)]
    assert re.search(r"PASS\s+docstrings\s+5/5", run.output)


def test_a_file_that_cannot_be_imported_is_told_once_at_the_top_with_its_fix(run_grader, tmp_path):
    old_gym = tmp_path / "old_gym.py"
    old_gym.write_text(SOLUTION.read_text().replace("import numpy as np  # noqa: E402\n",
                                                    "import numpy as np  # noqa: E402\nimport gym\n", 1))
    run = run_grader(str(old_gym), "--quick")
    assert run.code == 1 and run.results["score"] == 0
    assert run.output.count("No module named 'gym'") == 1
    assert "    import gym" in run.output  # the student's line
    assert "write import gymnasium as gym" in run.output
    for test in run.results["tests"]:
        assert test["output"].startswith("not graded: the file could not be imported"), test
    assert last_step(run).startswith("gym is the slides' old package")


def test_a_method_checked_alone_runs_without_init_only_when_init_fails_and_says_so(run_grader, tmp_path):
    broken = tmp_path / "model_raises.py"
    broken.write_text(SOLUTION.read_text().replace(
        "        model = keras.Sequential(\n", "        raise ValueError('oops')\n        model = keras.Sequential(\n"))
    run = run_grader(str(broken), "--check", "get_action", "--check", "filter_episodes")
    assert run.code == 0, run.output
    for check_id in ("get_action", "filter_episodes"):
        output = run.test(check_id)["output"]
        assert "Note: Agent(env) raised ValueError: oops, so this check ran on an agent built without your " \
               "__init__" in output, output
