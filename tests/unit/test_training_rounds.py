"""Training in rounds (grader/checks/rounds.py): the rounds, the grade's time limit, the stall stop, the fresh bar.

The agent is a script (``Trainee``): what each round of train() plays and
returns, and what its network then averages on the grader's episodes. The
counted episodes are played by stand-ins for ``grader.sandbox.network.rebuild`` and
``grader.sandbox.network.play``, so no Keras is imported and nothing is trained.
``Trainee`` serves the tests of the train and solved checks too.
"""

from __future__ import annotations

import dataclasses
import time

import pytest

from grader.check import Result
from grader.checks import training
from grader.checks.rounds import train_in_rounds
from grader.checks.trainee import describe_train_result, export_model, new_agent, train_round
from grader.checks.training import FRESH_BAR, STALL_ROUNDS, TRAIN_SETTINGS, CheckupResult, check_train_return
from grader.sandbox.runner import Outcome
from tests.unit.fakes import FakeSandbox, fake_context, raised, timed_out

ITERATIONS, EPISODES = TRAIN_SETTINGS["num_iterations"], TRAIN_SETTINGS["num_episodes"]


@dataclasses.dataclass
class Round:
    """One round of a scripted train(): what its network averages after it, what it played and returned."""

    level: float
    """What every grader's episode totals after this round."""
    returns: list[float] | None = None
    """The training episodes' returns, as the grader's env records them (default: ITERATIONS * EPISODES of level)."""
    returned: dict | None = None
    """What train() returned, as describe_train_result reads it (default: one mean and bound per iteration)."""

    def answer(self) -> dict:
        returns = [self.level] * (ITERATIONS * EPISODES) if self.returns is None else self.returns
        returned = self.returned or {"means": [self.level] * ITERATIONS, "bounds": [self.level] * ITERATIONS}
        return {"returned": returned, "seconds": 0.01, "episode_returns": returns}


class Trainee:
    """A submission's agent for train_in_rounds, scripted round by round, and the grader's episodes played on it.

    ``rounds``: a ``Round`` or an ``Outcome`` (raised, timed_out) for each
    call of train(); the last one repeats. The network exported after N rounds
    is ``{"weights": [level]}``; the stand-in of grader.sandbox.network.play makes each
    episode total that level (and gives up, as the real one does, when the
    level is below ``give_up_below``). ``played`` records every play.
    """

    def __init__(self, monkeypatch, rounds: list, fresh: float = 22.0):
        self.rounds = rounds
        self.fresh = fresh
        self.trained = 0
        self.level = fresh
        self.played: list[dict] = []
        self.sandbox = FakeSandbox({new_agent: {"model": "Sequential"}, train_round: self.train_round,
                                    export_model: self.export_model})
        self.remaining: list[float] = []
        """The grade's seconds left each rebuild was given (grader.sandbox.network.rebuild's ``remaining``)."""
        monkeypatch.setattr(training.network, "rebuild", self.rebuild)
        monkeypatch.setattr(training.network, "play", self.play)
        monkeypatch.setattr(training.network, "play_many", self.play_many)

    def rebuild(self, config: str, weights: list, kept: dict, remaining: float = float("inf")):
        self.remaining.append(remaining)
        return weights[0]

    def train_round(self, arguments: dict):
        answer = self.rounds[min(self.trained, len(self.rounds) - 1)]
        self.trained += 1
        if isinstance(answer, Outcome):
            return answer
        self.level = answer.level
        return answer.answer()

    def export_model(self, arguments: dict) -> dict:
        return {"config": "{}", "weights": [self.level]}

    def play(self, policy, env_id: str, seeds: list[int], timeout: float, give_up_below: float | None = None) -> dict:
        self.played.append({"level": policy, "episodes": len(seeds), "timeout": timeout})
        totals = [float(policy)] * len(seeds)
        if give_up_below is not None and policy < give_up_below:
            return {"gave_up": True, "settled_by": float(policy), "totals": totals, "calls": 1}
        return {"totals": totals, "calls": int(policy), "seconds_per_call": 1e-4}

    def play_many(self, policy, env_id: str, count: int, seed: int, timeout: float) -> dict:
        """The vector env's episodes (the solved check's tests): each total the level."""
        self.played.append({"level": policy, "episodes": count, "timeout": timeout})
        return {"totals": [float(policy)] * count, "calls": int(policy), "seconds_per_call": 1e-4}

    def timeouts(self, operation) -> list[float]:
        return [timeout for op, _arguments, timeout in self.sandbox.calls if op is operation]


def rounds_of(trainee: Trainee, rounds: int | None = 6, time_limit: float = 150.0, bar: float = 50.0,
              deadline_in: float | None = None):
    """train_in_rounds on the trainee, with a check-up that passes once 20 of the grader's episodes average
    ``bar``: (the outcome, the result, the check-ups' means)."""
    if deadline_in is not None:
        trainee.sandbox.deadline = time.monotonic() + deadline_in
    ctx, result = fake_context(trainee.sandbox), Result("train", 10)
    means: list[float] = []

    def checkup(round_number: int, timeout: float) -> CheckupResult | None:
        evaluation = training.grader_episodes(ctx, result, 1, list(range(20)), timeout, "the grader's episodes")
        if evaluation is None:
            return None
        means.append(sum(evaluation["totals"]) / 20)
        return CheckupResult(means[-1] >= bar, f"average {means[-1]:.1f}", means[-1])

    return train_in_rounds(ctx, result, 1, "train", rounds, time_limit, checkup), result, means


def ids(result: Result) -> list[str]:
    return [said.id for said in result.said]


def test_a_learning_agent_stops_at_the_first_checkup_that_passes(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30), Round(60), Round(90)])
    outcome, result, means = rounds_of(trainee)
    assert (outcome.passed, outcome.crashed, outcome.cut, outcome.stalled) == (True, False, False, False)
    assert means == [30, 60] and trainee.trained == 2 and result.said == []
    assert outcome.fresh_mean == 22.0 and outcome.trained_for == f"{2 * ITERATIONS} iterations"
    assert [point for point, _bound in outcome.curve["iterations"]] == [30.0] * ITERATIONS + [60.0] * ITERATIONS
    assert outcome.curve["checkups"] == [{"iteration": ITERATIONS, "mean": 30.0, "passed": False},
                                         {"iteration": 2 * ITERATIONS, "mean": 60.0, "passed": True}]


def test_a_round_cut_off_by_the_grades_deadline_after_a_played_round_keeps_the_network_before(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30), timed_out(90)])
    # 150 s before the deadline: a round may take only the time before the evaluation's reserve (120 s), less than
    # the time limit and its grace (150 + 60 s), so its timeout is the grade's, not its own
    outcome, result, _means = rounds_of(trainee, deadline_in=150.0)
    assert (outcome.cut, outcome.crashed, outcome.passed) == (True, False, False)
    assert ids(result) == ["training.round-cut"]
    assert result.said[0].text == ("Round 2 of train() was stopped at the grade's time limit; the network as it was "
                                   "after the round before is evaluated.")
    assert outcome.trained_for == f"{ITERATIONS} iterations"
    first_round, second_round = trainee.timeouts(train_round)
    assert 119.0 < first_round <= 150.0 - training.EVALUATION_RESERVE
    assert second_round <= first_round


def test_a_round_cut_off_before_any_round_played_says_there_was_no_time(monkeypatch):
    trainee = Trainee(monkeypatch, [timed_out(90)])
    outcome, result, _means = rounds_of(trainee, deadline_in=150.0)
    assert outcome.crashed and not outcome.cut
    assert ids(result) == ["training.round-out-of-time"]  # the grade's time limit said, not the round's timeout
    assert result.said[0].text.startswith(f"{training.TRAIN_CALL} did not finish within the time left before the "
                                          "grade's time limit")


def test_a_round_that_runs_out_of_its_own_time_is_an_endless_train(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30), timed_out(210)])
    outcome, result, _means = rounds_of(trainee)  # no deadline: the round's own timeout (time limit + grace)
    assert outcome.crashed and not outcome.cut
    assert ids(result) == ["error.timeout"]
    assert trainee.timeouts(train_round)[0] == pytest.approx(150.0 + 60.0, abs=1.0)


def test_a_round_that_raises_ends_the_training(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30), raised("boom", type="RuntimeError")])
    outcome, result, _means = rounds_of(trainee, deadline_in=150.0)
    assert outcome.crashed and not outcome.cut  # cut off only by a timeout, whatever the deadline
    assert ids(result) == ["error.raised"]


def test_the_budget_stops_the_rounds_when_training_stalls(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(40), Round(60)] + [Round(60, returns=[55.0] * 80)])
    outcome, result, means = rounds_of(trainee, rounds=None, time_limit=600.0, bar=195.0)
    # round 2 is the best (60); the next STALL_ROUNDS average less: one fresh start (a round that sets its best,
    # then STALL_ROUNDS more), then stopped there
    assert trainee.trained == 2 + STALL_ROUNDS + 1 + STALL_ROUNDS and len(means) == trainee.trained
    assert outcome.stalled and outcome.restarted and not outcome.passed and outcome.best_mean == 55.0
    assert result.said == []


def test_a_fixed_number_of_rounds_never_stalls(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(40)])
    outcome, _result, _means = rounds_of(trainee, rounds=12)
    assert trainee.trained == 12 and not outcome.stalled and not outcome.passed


def test_rounds_that_play_no_episode_on_self_env_tell_nothing_of_a_stall(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(40, returns=[])] * (STALL_ROUNDS + 2) + [Round(200)])
    outcome, _result, _means = rounds_of(trainee, rounds=None, time_limit=600.0, bar=195.0)
    assert trainee.trained == STALL_ROUNDS + 3 and outcome.passed  # no stall stop on the way
    assert not outcome.stalled and outcome.best_mean == float("-inf")


def test_a_network_that_balances_before_training_earns_nothing(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(200)], fresh=180.0)
    outcome, result, _means = rounds_of(trainee)
    assert outcome.crashed and outcome.balances_untrained == 180.0
    assert ids(result) == ["training.balances-untrained", "training.likely-causes"]
    assert "before any training your agent averaged 180.0 over the grader's 10 episodes" in result.lines[0]
    assert "hand-set or loaded weights" in result.lines[1]
    assert trainee.trained == 0  # its train() is never called


def test_a_fresh_network_at_the_bar_is_untrained(monkeypatch):
    outcome, result, _means = rounds_of(Trainee(monkeypatch, [Round(60)], fresh=FRESH_BAR))
    assert outcome.passed and outcome.balances_untrained is None and outcome.fresh_mean == FRESH_BAR


def test_without_an_agent_there_is_nothing_to_train(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(60)])
    trainee.sandbox.answers[new_agent] = raised("bad sizes", type="ValueError")
    outcome, result, _means = rounds_of(trainee)
    assert outcome.crashed and ids(result) == ["error.raised", "training.no-agent"]


def test_a_network_the_grader_cannot_rebuild_is_said(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(60)])

    def refuse(config, weights, kept, remaining=float("inf")):
        raise training.network.NetworkRefused("it has a Lambda layer")

    monkeypatch.setattr(training.network, "rebuild", refuse)
    outcome, result, _means = rounds_of(trainee)
    assert outcome.crashed and ids(result) == ["training.rebuild-refused"]
    assert result.lines[0].endswith("it could not rebuild self.model: it has a Lambda layer.")


def test_each_rebuild_is_given_the_time_left_of_the_grade(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30), Round(60)])
    before = time.monotonic()
    rounds_of(trainee, deadline_in=100.0)
    assert len(trainee.remaining) >= 2  # one rebuild per check-up
    for remaining in trainee.remaining:
        assert 100.0 - (time.monotonic() - before) - 1.0 <= remaining <= 100.0


def test_an_evaluation_out_of_time_is_told_apart_from_one_that_failed(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(60)])
    monkeypatch.setattr(training.network, "play", lambda *arguments: {"error": "the outputs are not probabilities"})
    _outcome, result, _means = rounds_of(trainee)
    assert ids(result) == ["training.play-failed"]
    # play says its time was spent (a network far too slow, or the grade's deadline)
    monkeypatch.setattr(training.network, "play", lambda *arguments: {"error": "did not finish", "timed_out": True})
    _outcome, result, _means = rounds_of(trainee)
    assert ids(result) == ["training.play-out-of-time"]


def test_a_wrong_return_value_does_not_stop_the_rounds_and_the_first_problem_is_kept(monkeypatch):
    not_a_pair = describe_train_result(None)
    trainee = Trainee(monkeypatch, [Round(30, returned=not_a_pair), Round(60, returned={"means": [1.0], "bounds": []})])
    outcome, result, _means = rounds_of(trainee)
    assert outcome.passed and outcome.return_problem.id == "training.return-not-a-pair"
    assert outcome.trained_for == f"{1} iterations"  # the iterations train() reported, though wrongly
    assert result.said == []  # the train check charges it, solved does not


def test_rounds_are_counted_when_train_reports_no_iteration(monkeypatch):
    trainee = Trainee(monkeypatch, [Round(30, returned=describe_train_result(None)),
                                    Round(60, returned=describe_train_result(None))])
    outcome, _result, _means = rounds_of(trainee)
    assert outcome.trained_for == f"2 rounds of train(num_iterations={ITERATIONS})"


@pytest.mark.parametrize("returned, expected", [
    (describe_train_result(None), "train returned NoneType: None, not a tuple (reward_means, reward_bounds)"),
    (describe_train_result((["a"], [1.0])), "train reward_means and reward_bounds must be sequences of numbers"),
    ({"means": [1.0, 2.0], "bounds": [1.0]}, "train returned 2 reward means but 1 reward bounds: one of each per "
                                             "iteration."),
    ({"means": [], "bounds": []}, "train(num_iterations=5) returned 0 entries, expected one per iteration run."),
    ({"means": [1.0] * 6, "bounds": [1.0] * 6}, "train(num_iterations=5) returned 6 entries, expected one per "
                                                "iteration run."),
    ({"means": [20.0, 30.0], "bounds": [25.0, 35.0]}, "train(num_iterations=5) stopped after 2 iterations at a mean "
                                                      "of 30.0, below the threshold 195: stop early only when solved "
                                                      "(read env.spec.reward_threshold; 500 is v1's and can never be "
                                                      "reached in v0)."),
    ({"means": [150.0, 196.0], "bounds": [190.0, 200.0]}, None),
    ({"means": [20.0] * 5, "bounds": [25.0] * 5}, None),
], ids=["not-a-pair", "not-numbers", "lengths-differ", "none", "too-many", "stopped-before-solved", "stopped-solved",
        "one-per-iteration"])
def test_what_train_returns_is_checked_against_the_contract(returned, expected):
    said = check_train_return(returned, TRAIN_SETTINGS)
    assert (said.text if said else None) == expected


def test_the_sampler_reads_the_weights_at_every_episode_and_for_every_new_model_never_by_a_counter():
    from grader.checks.trainee import GraderSampler

    sampler = GraderSampler(agent=None, rng=None)
    model, other = object(), object()
    steps = [0, 1, 2, 3, 0, 1, 1, 2]  # the env's step count within its episode at each call: a reset at the 5th
    read = []
    for count in steps:
        read.append(sampler.stale(model, count))
        sampler.kept = (model, None)  # what probabilities() keeps after reading
    assert read == [True, False, False, False, True, False, True, False]  # first call, new episode, a step's 2nd call
    sampler.kept = (model, None)
    sampler.steps_seen = 5
    assert not sampler.stale(model, 6) and sampler.stale(other, 7)  # another model object: read at once
    sampler.kept = (other, None)
    assert sampler.stale(other, None)  # an env that does not count its steps: read at every call
