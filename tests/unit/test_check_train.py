"""The train check's decisions (grader/checks/train.py), on a scripted agent: no child process, no Keras."""

from __future__ import annotations

import pytest

from grader.check import ERRORS, Result
from grader.checks import train
from grader.checks.train import LEARNING_SHARE, TRAIN_ROUNDS, check_train, not_attempted
from grader.checks.trainee import describe_train_result, new_agent
from tests.unit.fakes import fake_context, raised
from tests.unit.test_training_rounds import Round, Trainee, ids


def graded(trainee: Trainee, **results: Result) -> Result:
    result = Result("train", 10)
    check_train(fake_context(trainee.sandbox, results=results), result)
    return result


def test_an_agent_that_learns_earns_every_point(monkeypatch):
    result = graded(Trainee(monkeypatch, [Round(30), Round(60)]))
    assert result.score == 10 and result.said == []
    assert result.details == ["before any training the network averaged 22.0 over the grader's 10 episodes",
                              "after 10 iterations the agent averages 60.0 over the grader's 20 episodes (random "
                              "actions: 22.4)"]
    assert result.facts["best_mean"] == 60.0


def test_an_agent_that_learns_but_returns_the_wrong_thing_earns_the_learning_share(monkeypatch):
    result = graded(Trainee(monkeypatch, [Round(60, returned=describe_train_result(None))]))
    assert result.score == 10 * LEARNING_SHARE
    assert ids(result) == ["training.return-not-a-pair", "train.learns-wrong-return"]
    assert result.lines[1] == ("It learns (after 1 round of train(num_iterations=5) the agent averages 60.0 over the "
                               "grader's 20 episodes (random actions: 22.4)): 50% of the points; the rest is for "
                               "returning (reward_means, reward_bounds), one entry of each per iteration run.")


def test_an_agent_that_does_not_learn_is_shown_its_training_and_the_likely_fix(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(20), Round(25), Round(24)])
    result = graded(trainee)
    assert result.score == 0 and trainee.trained == TRAIN_ROUNDS
    assert ids(result) == ["train.not-learning", "training.shape", "train.fit-the-elite"]
    assert [said.kind for said in result.said] == ["problem", "note", "hint"]
    assert result.lines[0].startswith("after 30 iterations (") and result.lines[0].endswith(
        "s) the agent averages 24.0 over the grader's 20 episodes; random actions average 22.4, and a learning agent "
        "passes 50.")
    assert result.lines[1].startswith("Training, the mean reward of each iteration by round (▁ 0 to █ 200): ")
    assert len(result.lines[1].split(": ", 1)[1].split()) == TRAIN_ROUNDS  # a sparkline per round
    assert result.lines[2].startswith("Hint: each iteration must fit self.model on the elite")
    assert result.facts["best_mean"] == 25.0


def test_a_train_that_raises_is_said_once(monkeypatch):
    result = graded(Trainee(monkeypatch, [Round(30), raised("boom", type="RuntimeError")]))
    assert result.score == 0 and ids(result) == ["error.raised"]
    assert "best_mean" not in result.facts  # solved reads the raise, not a best round


def test_a_network_that_balances_untrained_is_a_fact_for_solved(monkeypatch):
    result = graded(Trainee(monkeypatch, [Round(200)], fresh=190.0))
    assert result.score == 0 and result.facts == {"balances_untrained": 190.0}


def test_an_init_that_fails_inside_a_method_with_its_own_failing_check_says_fix_that_first(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(60)])
    trainee.sandbox.answers[new_agent] = raised("boom", functions=["__init__", "generate_model"])
    result = graded(trainee, generate_model=Result("generate_model", 10))
    assert ids(result) == ["error.raised", "error.fix-first"]  # not also "nothing to train: fix __init__ first"
    result = graded(trainee, generate_model=Result("generate_model", 10, score=10))
    assert ids(result) == ["error.raised", "training.no-agent"]


@pytest.mark.parametrize("said, attempted", [
    (ERRORS.timeout(call="get_samples(3)", message="did not finish within 30 s"), False),
    (ERRORS.raised(call="get_samples(3)", type="ValueError", message="did not finish within 30 s"), True),
], ids=["it-hangs", "it-raises"])
def test_train_is_not_attempted_when_a_method_it_runs_through_hangs(said, attempted):
    ctx = fake_context(results={"get_samples": Result("get_samples", 15).fail(said)})
    reason = not_attempted(ctx)
    if attempted:
        assert reason is None
    else:
        assert reason.id == "train.not-attempted" and reason.text == (
            "not attempted: get_samples does not finish (see its check above), and train runs through it; fix "
            "get_samples first.")


def test_the_check_declares_its_messages():
    assert train.CHECK.messages is train.MESSAGES
    assert {message.id for message in train.MESSAGES} >= {"train.not-learning", "train.fit-the-elite"}


@pytest.mark.parametrize("agent, todo, said", [
    ({"model": "NoneType", "keras": False}, True, "training.model-not-implemented"),
    ({"model": "NoneType", "keras": False}, False, "training.not-a-model"),
    ({"model": "Sequential", "keras": True, "observations": 4, "build_error": "ValueError: no"}, False,
     "training.not-built"),
], ids=["template", "not-keras", "cannot-be-built"])
def test_a_model_that_cannot_be_trained_is_generate_models_problem_never_a_grader_error(monkeypatch, agent, todo,
                                                                                         said):
    trainee = Trainee(monkeypatch, [Round(60)])
    trainee.sandbox.answers[new_agent] = agent
    ctx = fake_context(trainee.sandbox, results={"generate_model": Result("generate_model", 10)})
    ctx.description["methods"]["generate_model"]["todo"] = todo
    result = Result("train", 10)
    check_train(ctx, result)
    assert ids(result) == [said] and result.score == 0
    if said == "training.model-not-implemented":
        assert "not implemented yet" in result.lines[0] and "NotAKerasModel" not in result.lines[0]
    from grader.checks import solved
    assert solved.not_attempted(fake_context(results={"train": result})).id == "solved.train-does-not-run"


@pytest.mark.parametrize("get_action, said", [
    (None, "training.sampler-get-action-unchecked"),
    (Result("get_action", 10, score=10, facts={"milliseconds_per_call": 0.9}), "training.sampler-ok"),
    (Result("get_action", 10, facts={"milliseconds_per_call": 0.9}), "training.sampler-get-action-fails"),
    (Result("get_action", 10, score=6, facts={"milliseconds_per_call": 157.0}), "training.sampler-get-action-slow"),
    (Result("get_action", 10), "training.sampler-get-action-fails"),  # it raised: no time measured
], ids=["unchecked", "ok", "fails", "slow", "raised"])
def test_train_and_solved_say_they_played_with_the_graders_sampler_and_what_the_students_own_run_will_do(
        get_action, said):
    from grader.checks import solved, training

    results = {} if get_action is None else {"get_action": get_action}
    for check in (train.CHECK, solved.CHECK):
        result = Result(check.id, check.points, score=check.points, facts={"training_curve": {"iterations": [5]}})
        check.afterwards(result, results)
        assert [item.id for item in result.said] == [said]
        assert "grader's sampler" in result.lines[0]
    slow = Result("train", 10, facts={"training_curve": {"iterations": [5]}})
    training.how_played(slow, {"get_action": Result("get_action", 10, score=6, facts={"milliseconds_per_call": 157.0})})
    assert "157 ms per call" in slow.lines[0] and "about 31 s there" in slow.lines[0]
    untrained = Result("train", 10)  # not attempted, or nothing played: nothing said about how it played
    training.how_played(untrained, results)
    assert untrained.said == []
