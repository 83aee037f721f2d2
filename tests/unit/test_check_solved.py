"""The solved check's decisions (grader/checks/solved.py), on a scripted agent: no child process, no Keras."""

from __future__ import annotations

import time

import pytest

from grader.check import ERRORS, Result
from grader.checks import solved, train, training
from grader.checks.solved import check_solved, not_attempted, solved_score
from grader.checks.trainee import export_model, new_agent
from grader.checks.training import STALL_ROUNDS
from tests.unit.fakes import fake_context, timed_out
from tests.unit.test_training_rounds import Round, Trainee, ids

NOT_SOLVED = ["solved.not-solved", "solved.how-many", "training.shape", "solved.scheme"]


def graded(trainee: Trainee, budget: float = 60.0, deadline_in: float | None = None) -> Result:
    if deadline_in is not None:
        trainee.sandbox.deadline = time.monotonic() + deadline_in
    result = Result("solved", 25)
    check_solved(fake_context(trainee.sandbox, budget=budget), result)
    return result


def test_a_check_up_that_passes_ends_the_training_and_the_evaluation_decides(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(120), Round(200)])
    result = graded(trainee)
    assert result.score == 25 and result.said == [] and trainee.trained == 2
    assert result.details[1].startswith("after 10 iterations (") and result.details[1].endswith(
        "s of training), the evaluation: mean 200.0 ± 0.0 over 400 episodes (min 200): solved")
    assert result.details[2].startswith("The grader plays 100 evaluation episodes, and more (up to 3200) while their "
                                        "mean is within noise of 195")
    assert result.details[3].startswith("Training, the mean reward of each iteration by round")
    assert result.details[4].startswith("Scheme: a mean of 195 or more earns 25 points")
    # 100 episodes of 200 cannot rule out a true mean of 192 (a network failing 4 % of its episodes plays 100
    # without a fall one time in 60): the evaluation plays on, to 400.
    final = [played for played in trainee.played if played["timeout"] == pytest.approx(60.2, abs=0.1)]
    assert [played["episodes"] for played in final] == [100, 100, 200]
    assert result.facts["curve"]["final"] == 200.0 and result.facts["curve"]["final_episodes"] == 400


def test_a_stalled_training_earns_the_partial_score_and_says_why_it_stopped(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(110)])
    result = graded(trainee)
    assert trainee.trained == 1 + STALL_ROUNDS
    assert result.score == solved_score(110.0, 25) == 8.7
    assert ids(result) == NOT_SOLVED + ["solved.stalled"]
    # a mean below 195 fails from 800 episodes on (a fall in 70 is far from normal in 100 episodes)
    assert result.lines[0].endswith("mean 110.0 ± 0.0 over 800 episodes (min 110): not solved (needs 195).")
    assert result.lines[4] == ("Training stopped early: 10 rounds in a row without a better training average than "
                               "110.0, so the budget was not waited out.")


def test_without_a_passed_check_up_the_best_check_ups_network_is_evaluated(monkeypatch):
    # The network peaks at round 2 and falls back: the training stalls (no better training average for
    # STALL_ROUNDS rounds, no budget left for a fresh start), and the evaluation plays round 2's network.
    trainee = Trainee(monkeypatch, [Round(120), Round(190), Round(150)])
    result = graded(trainee)
    assert trainee.trained == 2 + STALL_ROUNDS and trainee.level == 150.0
    assert {played["level"] for played in trainee.played[-3:]} == {190.0}  # the evaluation's stages
    assert result.score == solved_score(190.0, 25)
    assert ids(result) == ["solved.not-solved", "solved.how-many", "solved.best-network", "training.shape",
                           "solved.scheme", "solved.stalled"]
    assert result.lines[2] == ("No check-up passed, so the grader evaluated the best network training produced: the "
                               "one after round 2 (10 iterations), whose check-up averaged 190.0, the highest.")


def test_a_budget_that_runs_out_says_so(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(110)])
    result = graded(trainee, budget=1.0)  # not even one round starts
    assert trainee.trained == 0 and result.score == 0
    assert ids(result) == NOT_SOLVED + ["solved.budget-ran-out"]
    assert result.lines[4].startswith("The training budget of 1 s ran out before a check-up passed")


def test_a_round_cut_off_by_the_grades_deadline_evaluates_the_network_of_the_round_before(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(120), timed_out(60)])
    result = graded(trainee, deadline_in=100.0)
    exported = len(trainee.sandbox.called(export_model))
    assert exported == 2  # before any training, and the check-up after round 1: the child is gone after the cut
    assert trainee.played[-1]["level"] == 120.0 and result.facts["curve"]["final_episodes"] == 800
    assert result.score == solved_score(120.0, 25)
    assert ids(result) == ["training.round-cut"] + NOT_SOLVED + ["solved.budget-ran-out"]


def test_a_training_that_stalls_with_budget_left_gets_one_fresh_start(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(110)] * (1 + STALL_ROUNDS) + [Round(120), Round(200)])
    result = graded(trainee, budget=300.0)
    assert len(trainee.sandbox.called(new_agent)) == 2  # the first agent, and one fresh start
    assert trainee.trained == 1 + STALL_ROUNDS + 2 and result.score == 25
    assert any(line.startswith("No check-up passed in the first part of the budget") for line in result.details)


def test_a_check_up_is_ready_only_clear_of_195_and_not_ready_at_once_below(monkeypatch):
    for level, ready, episodes in [(200.0, True, 400), (199.0, True, 400), (197.0, False, 200), (190.0, False, 100)]:
        trainee = Trainee(monkeypatch, [Round(level)])
        trainee.level = level  # the network as a round left it
        checked = solved.checkup(fake_context(trainee.sandbox), Result("solved", 25), 1, 60.0)
        assert (checked.passed, sum(played["episodes"] for played in trainee.played)) == (ready, episodes), level
        assert checked.line.startswith(f"check-up: {episodes} episodes average {level:.1f} ± 0.0: ")


def test_a_network_that_cannot_play_ends_the_check(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(200)])
    monkeypatch.setattr(training.network, "play", lambda *arguments: {"error": "the outputs are not probabilities"})
    result = graded(trainee)
    assert result.score == 0 and ids(result) == ["training.play-failed"]


def train_result(said=(), score: float = 0.0, **facts) -> Result:
    return Result("train", 10, score=score, facts=facts).fail(*said)


DOES_NOT_RUN = [
    ERRORS.raised(call="train(...)", type="RuntimeError", message="boom"),
    ERRORS.not_implemented(call="train(...)"),
    ERRORS.timeout(call="train(...)", message="did not finish within 210 s"),
    ERRORS.deadline(call="train(...)", message="stopped at the grade's time limit"),
    train.MESSAGES.not_attempted(method="get_samples"),
    training.MESSAGES.no_agent(),
    training.MESSAGES.round_out_of_time(call=training.TRAIN_CALL),
    training.MESSAGES.play_out_of_time(during="the grader's episodes", error="the evaluation did not finish"),
]


@pytest.mark.parametrize("said", DOES_NOT_RUN, ids=[said.id for said in DOES_NOT_RUN])
def test_solved_is_not_attempted_when_train_does_not_run(said):
    reason = not_attempted(fake_context(results={"train": train_result([said], best_mean=60.0)}))
    assert reason.id == "solved.train-does-not-run"
    assert reason.text == "not attempted: train() does not run (see the train check); fix it first."


@pytest.mark.parametrize("train_check, expected", [
    (None, None),
    (train_result(balances_untrained=190.0), "not attempted: before any training the network already averaged 190.0 "
                                             "(see the train check); points are for what train() learns."),
    (train_result(best_mean=25.0), "not attempted: train() does not beat random play (the train check's best round "
                                   "averaged 25.0 over the grader's episodes; random actions average 22.4); make it "
                                   "learn first."),
    (train_result(best_mean=40.0), None),
    (train_result(score=5.0, best_mean=25.0), None),
    (train_result([ERRORS.raised(call="train(...)", type="RuntimeError", message="boom")], score=5.0), None),
    # the words do not decide: a network that plays badly is not a train() that raised
    (train_result([training.MESSAGES.play_failed(during="the grader's episodes", error="it raised")]), None),
    (train_result([training.MESSAGES.rebuild_refused(during="the grader's episodes", refusal="a Lambda layer")]), None),
    (train_result([training.MESSAGES.grader_rewritten(round=1, names="keras.src.models.model.Model.get_weights")],
                  rewritten=["keras.src.models.model.Model.get_weights"]),
     "not attempted: train() rewrote code the grader reads the network through (see the train check); points are "
     "for what train() learns."),
    # a network that looks put in place of the one before it is a flag for a person: solved is attempted
    (train_result(score=10.0, flags=[{"kind": "replaced", "check": "train", "round": 1, "share": 0.0, "z": -15.0,
                                      "where": "the network handed over after the round", "why": "..."}]), None),
], ids=["train-not-graded", "balances-untrained", "no-better-than-random", "better-than-random", "train-earned-points",
        "raised-after-earning", "play-failed", "rebuild-refused", "grader-rewritten", "looks-replaced-is-a-flag"])
def test_why_solved_is_not_attempted_is_read_from_the_train_check(train_check, expected):
    results = {} if train_check is None else {"train": train_check}
    reason = not_attempted(fake_context(results=results))
    assert (reason.text if reason else None) == expected


def test_the_check_declares_its_messages():
    assert solved.CHECK.messages is solved.MESSAGES
    assert {"solved.stalled", "solved.budget-ran-out", "solved.scheme"} <= {message.id for message in solved.MESSAGES}
    assert [message.kind for message in (solved.MESSAGES.scheme, solved.MESSAGES.stalled)] == ["note", "note"]
