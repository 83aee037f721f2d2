"""benchmarks/full_grades.py's arithmetic: the upper bound on the loss rate, what it reads of a report, its table.

No grading and no TensorFlow: the module imports only the standard library at its top.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def full_grades():
    spec = importlib.util.spec_from_file_location("full_grades", ROOT / "benchmarks" / "full_grades.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("losses, grades, expected", [
    (0, 30, 1 - 0.05 ** (1 / 30)),  # 0.0950: the exact bound with no loss, just under the rule of three's 0.1
    (1, 30, 0.1486),                # the one-sided 95 % Clopper-Pearson bounds, as tables give them
    (3, 10, 0.6066),
    (10, 10, 1.0),
])
def test_the_upper_bound_is_clopper_pearsons(full_grades, losses, grades, expected):
    assert full_grades.upper_bound(losses, grades) == pytest.approx(expected, abs=1e-4)


def test_with_no_loss_the_bound_is_just_under_the_rule_of_three(full_grades):
    for grades in (10, 30, 60, 300):
        assert full_grades.upper_bound(0, grades) < full_grades.rule_of_three(grades) < 1.05 * 3.1 / grades


def results(solved_score: float, output: str) -> dict:
    return {"score": 75 + solved_score, "tests": [{"name": "init", "score": 10, "max_score": 10},
                                                   {"name": "solved", "score": solved_score, "max_score": 25,
                                                    "execution_time": 20.5, "output": output}]}


def test_a_record_reads_the_iterations_and_the_evaluation_off_the_report(full_grades):
    output = ("before any training the network averaged 27.0 over the grader's 10 episodes\n"
              "after 29 iterations (5 s of training), the evaluation: mean 199.9 ± 0.2 over 400 episodes (min 168): "
              "solved\n")
    record = full_grades.record_of("solution", 3, results(25, output), 21.0, 0, (1.5, 1.0, 0.5), 0.61)
    assert (record["iterations"], record["eval_mean"], record["eval_half"], record["eval_episodes"]) == (29, 199.9,
                                                                                                         0.2, 400)
    assert not record["lost"] and not record["fresh_start"]
    lost = full_grades.record_of("solution", 4, results(22.8, output.replace(": solved", ": not solved (needs 195).")
                                                         + "No check-up passed in the first part of the budget (or "
                                                           "training stalled): the grader trained one fresh agent."),
                                       30.0, 1, (2, 2, 2), 0.7)
    assert lost["lost"] and lost["fresh_start"] and lost["solved"] == 22.8


def test_the_table_counts_losses_per_agent_and_takes_medians(full_grades):
    def record(agent, seed, lost, seconds, iterations, episodes):
        return {"agent": agent, "seed": seed, "score": 95 if lost else 100, "lost": lost, "seconds": seconds,
                "iterations": iterations, "eval_episodes": episodes, "eval_mean": 199.0, "eval_half": 0.5, "load": [1.0, 1.0, 1.0],
                "per_call_ms": 0.6, "solved": 20 if lost else 25, "solved_max": 25}

    records = [record("solution", 1, False, 10.0, 20, 400), record("solution", 2, False, 30.0, 40, 100),
               record("solution", 3, False, 20.0, 30, 400), record("student", 1, True, 50.0, 60, 800)]
    row = full_grades.summary([r for r in records if r["agent"] == "solution"])
    assert (row["grades"], row["losses"], row["wall_median"], row["wall_max"]) == (3, 0, 20.0, 30.0)
    assert (row["iterations_median"], row["episodes_median"]) == (30, 400)
    assert row["rule_of_three"] == pytest.approx(1.0)
    text = full_grades.tables(records, ["solution", "student"])
    assert "| solution | 3 | 0 | 63.2% (rule of three: 100.0%) |" in text
    assert "| student | 1 | 1 | 100.0% |" in text and "Lost: student seed 1" in text
