"""check_filter_episodes on scripted submissions: full marks, the first problem with its hint, errors.

The child's operation (filter_elite) runs here, in-process, on the
student's Agent class of this file, so the check sees exactly what a real
run reports of it: no process, no TensorFlow.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from grader.check import Result
from grader.checks.filter_episodes import CHECK, MESSAGES, check_filter_episodes, filter_cases, filter_elite
from grader.sandbox.runner import Outcome
from tests.unit.fakes import FakeSandbox, fake_context, raised, timed_out
from tests.unit.test_check_get_samples import InProcessChild


class StudentAgent:
    """A student's Agent.filter_episodes: the solution's, or with one of the catalogue's mistakes."""

    mistake: str | None = None

    def filter_episodes(self, rewards, episodes, percentile):
        mistake = self.mistake
        reward_bound = float(np.mean(rewards) if mistake == "mean" else np.percentile(rewards, percentile))
        observations, actions = [], []
        for reward, steps in zip(rewards, episodes):
            if reward > reward_bound if mistake == "strictly_above" else reward >= reward_bound:
                observations.extend(observation for observation, _action in steps)
                actions.extend(action for _observation, action in steps)
        x_train = np.asarray(observations, dtype=np.float32).reshape(-1, self.observations)
        y_train = np.asarray(actions, dtype=np.int64)
        if mistake == "one_hot":
            y_train = np.eye(self.actions)[y_train]
        if mistake == "clears_episodes":
            episodes.clear()
        if mistake == "no_bound":
            return x_train, y_train
        return x_train, y_train, reward_bound


def filtered_by(mistake: str | None = None):
    """FakeSandbox's answer to filter_elite: the operation itself, run on the student's class in-process.

    On copies of the arguments, as the child gets them over the wire: what the student modifies is its own.
    """
    agent_class = type("Agent", (StudentAgent,), {"mistake": mistake})
    return lambda arguments: filter_elite(InProcessChild(agent_class), **copy.deepcopy(arguments))


def graded(answer) -> tuple[Result, FakeSandbox]:
    sandbox = FakeSandbox({filter_elite: answer})
    result = Result(CHECK.id, CHECK.points)
    check_filter_episodes(fake_context(sandbox), result)
    return result, sandbox


CASE_NAMES = [case["name"] for case in filter_cases(seed=1)]


@pytest.mark.parametrize("mistake", [None, "one_hot"], ids=["integer-labels", "one-hot-labels"])
def test_a_correct_filter_gets_full_marks_on_every_case(mistake):
    result, sandbox = graded(filtered_by(mistake))
    assert result.passed and not result.said
    assert len(sandbox.called(filter_elite)) == len(CASE_NAMES) == 6
    assert result.details == [f"ok: {name}" for name in CASE_NAMES]


def test_keeping_only_the_episodes_above_the_bound_is_said_on_the_first_case_with_its_hint():
    result, sandbox = graded(filtered_by("strictly_above"))
    assert result.score == 0 and len(sandbox.calls) == 1
    assert [said.id for said in result.said] == [MESSAGES.x_train_shape.id, MESSAGES.strictly_above.id]
    assert result.lines == (
        "filter_episodes on the lectorial's example: rewards 50, 80, 0, percentile 50: x_train has shape (4, 4), "
        "expected (7, 4): the 2 episodes with reward >= 50 have 7 steps.",
        "Hint: Those are the episodes strictly above the bound: keep ties, reward >= reward_bound.")


@pytest.mark.parametrize("mistake, ids", [
    ("mean", ["filter_episodes.wrong-bound", "filter_episodes.bound-is-the-mean"]),
    ("no_bound", ["filter_episodes.not-a-triple"]),
    ("clears_episodes", ["filter_episodes.inputs-modified"]),
], ids=["mean", "no-bound", "clears-episodes"])
def test_each_mistake_costs_the_check_with_its_message(mistake, ids):
    result, _sandbox = graded(filtered_by(mistake))
    assert result.score == 0 and [said.id for said in result.said] == ids


def test_a_raising_filter_costs_the_check_and_says_where():
    traceback = '  File "agent.py", line 60, in filter_episodes\n    raise KeyError("x")\n'
    result, sandbox = graded(raised("'x'", type="KeyError", traceback=traceback, functions=["filter_episodes"]))
    assert result.score == 0 and len(sandbox.calls) == 1
    assert [said.id for said in result.said] == ["error.raised", "error.traceback"]
    assert result.lines[0] == f"filter_episodes on {CASE_NAMES[0]} raised KeyError: 'x'"


def test_an_endless_loop_and_megabytes_of_prints_cost_the_check():
    assert graded(timed_out())[0].has("error.timeout")
    printed = Outcome(value=None, output="x" * 100, output_chars=3_000_000)
    result, _sandbox = graded(printed)
    assert result.score == 0 and [said.id for said in result.said] == ["error.printed-too-much"]
