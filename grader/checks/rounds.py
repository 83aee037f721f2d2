"""Training a submission's agent in rounds of its own train(), with a check-up on the grader's envs after each.

What the ``train`` and ``solved`` checks both run (``train_in_rounds``). A
fresh ``Agent`` is kept in the child between operations; while it trains,
the agent's actions are drawn by the grader's own sampler from the agent's
network (grader.checks.trainee.GraderSampler), so the network itself plays
the episodes it learns from, whatever get_action does (it has its own check).
The rounds are the loop (``TrainingRounds``: when a round starts, is cut off,
stalls, starts afresh) and the record of what they measured
(``RoundsRecord``); observers watch the rounds beside them
(``RoundsObserver``: grader.evidence.following follows the lineage of the
networks handed over).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from typing import Iterable, Protocol, Sequence

import gymnasium as gym
import numpy as np

from grader.check import ERRORS, Context, Result, call, has_todo
from grader.checks.trainee import new_agent, train_round
from grader.checks.training import (EVALUATION_RESERVE, FRESH_BAR, FRESH_EPISODES, FRESH_START_LEFT,
                                    FRESH_START_SHARE, MESSAGES, STALL_ROUNDS, TRAIN_CALL, TRAIN_SETTINGS,
                                    UNTRAINED_MEAN, Checkup, CheckupResult, TrainingOutcome, balances_untrained,
                                    check_train_return, fresh_measurement, model_problem, per_iteration, trained_for)
from grader.evidence.following import LineageFollowing
from grader.messages import Said
from kitcore.envs import ENV_ID
from kitcore.sparkline import sparkline


class RoundsObserver(Protocol):
    """What watches the rounds beside them (grader.evidence.following.LineageFollowing), told at three moments."""

    def started(self, fresh: dict) -> None:
        """A fresh agent's network, as exported before any training ({"config", "weights"}): the first agent's,
        then that of its fresh start."""

    def round_played(self, round_number: int, handed: dict, played: list[dict] | None, episodes: list[dict],
                     cut: bool = False, own_get_action: bool = False, fitted: dict | None = None) -> None:
        """After a round and its check-up: the network handed over (the check-up's export), the networks the
        sampler read while train() ran (None: no record), the whole episodes it played (StepRecorder.finished),
        whether the record was cut, whether train() put a get_action of its own in place of the grader's
        sampler, and what the child saw of Keras' fits (grader.checks.trainee.FitWatch). What it finds is for a
        person: the rounds go on."""

    def finished(self, outcome: TrainingOutcome, handed: dict | None) -> None:
        """At the end, before the outcome is handed back: write what was observed onto it (``handed``: the
        network read last, None when none was)."""


def train_in_rounds(ctx: Context, result: Result, handle: int, name: str, rounds: int | None, time_limit: float,
                    checkup: Checkup) -> TrainingOutcome:
    """Train a fresh agent in rounds of train(), with a check-up on the grader's envs after each.

    Stops once a check-up passes, or the time limit or the rounds run out
    (``rounds=None``: only the time limit). What train() returns does not stop
    the rounds: whether it learns is read from the grader's own episodes, and a
    wrong return value is reported as ``return_problem`` for the train check
    alone to charge. ``name`` (train, solved) seeds the agent and the episodes
    and labels the progress lines. Every network handed over is followed from
    the fresh one (grader.evidence.following).
    """
    outcome = call(ctx, result, new_agent, {"handle": handle, "env_id": ENV_ID, "seed": ctx.derived_seed(name)},
                   60, "Agent(gymnasium.make('CartPole-v0'))", "__init__")
    if outcome is None:
        if not result.has(ERRORS.fix_first.id):
            result.fail(MESSAGES.no_agent())
        return TrainingOutcome(crashed=True)
    unusable = model_problem(ctx, outcome.value)
    if unusable is not None:  # generate_model's problem, told as such: never a grader error here
        result.fail(unusable)
        if has_todo(ctx, "train"):
            result.fail(ERRORS.todo_marker(method="train"))
        return TrainingOutcome(crashed=True)
    fresh_mean = fresh_measurement(ctx, result, handle, name)
    if fresh_mean is None:
        return TrainingOutcome(crashed=True)
    if balances_untrained(fresh_mean):
        result.fail(MESSAGES.balances_untrained(mean=fresh_mean, episodes=FRESH_EPISODES, untrained=UNTRAINED_MEAN,
                                                bar=FRESH_BAR), MESSAGES.likely_causes())
        return TrainingOutcome(crashed=True, fresh_mean=fresh_mean, balances_untrained=fresh_mean)
    following = LineageFollowing(ctx, name, TRAIN_SETTINGS["percentile"], FRESH_EPISODES, FRESH_BAR)
    return TrainingRounds(ctx, result, handle, name, rounds, time_limit, checkup, following).run(fresh_mean)


def new_curve() -> dict:
    """What the grader saw of the training, for the report's sparklines and --plot (grader.plots)."""
    return {"iterations": [], "checkups": [], "top": float(gym.spec(ENV_ID).max_episode_steps)}


@dataclasses.dataclass
class RoundsRecord:
    """What the rounds measured so far: of train()'s rounds, their training episodes and their check-ups."""

    iterations: int = 0
    """The iterations train() reported, over all rounds."""
    played_rounds: int = 0
    return_problem: Said | None = None
    best_mean: float = float("-inf")
    stalled: int = 0
    """Rounds in a row whose training episodes averaged no better than the best round before."""
    best_checkup: dict | None = None
    """TrainingOutcome.best_checkup; kept across the fresh start."""
    last_checkup_mean: float | None = None
    curve: dict = dataclasses.field(default_factory=new_curve)

    def trained(self, returned: dict, returns: list[float]) -> list[tuple[float, float]]:
        """One round played: what its train() returned (as describe_train_result read it) and the returns of its
        training episodes; its iterations' (mean, bound)."""
        self.played_rounds += 1
        self.return_problem = self.return_problem or check_train_return(returned, TRAIN_SETTINGS)
        self.iterations += len(returned.get("means", []))
        points = per_iteration(returns, TRAIN_SETTINGS)
        self.curve["iterations"] += points
        return points

    def checked(self, round_number: int, checked: CheckupResult, network: dict | None) -> None:
        """A round's check-up, on the curve; its ``network`` kept when it averaged more than every one before
        (TrainingOutcome.best_checkup)."""
        self.last_checkup_mean = checked.mean
        self.curve["checkups"].append({"iteration": len(self.curve["iterations"]), "mean": checked.mean,
                                       "passed": checked.passed})
        if checked.mean is None or (self.best_checkup is not None and checked.mean <= self.best_checkup["mean"]):
            return
        self.best_checkup = {"mean": checked.mean, "round": round_number, "iterations": self.iterations,
                             "network": network}

    def clocked(self, seconds: float, network: dict | None, agent: int) -> None:
        """A round's check-up done ``seconds`` into the training, with the network it played (as exported): when,
        after how many of the grader's iterations, and the optimizer's step count then, for the class report's
        designs (grader.evidence.design); the network's configuration is kept as the design the grader read."""
        steps = network.get("optimizer_steps") if network else None
        self.curve.setdefault("rounds", []).append({"iteration": len(self.curve["iterations"]), "agent": agent,
                                                    "seconds": round(seconds, 2), "optimizer_steps": steps})
        if network and network.get("config"):
            self.curve["network_config"] = network["config"]

    def count_stall(self, returns: list[float]) -> None:
        """A round whose training episodes average no better than the best before is one more stalled round."""
        if not returns:  # a train() that played none on self.env tells nothing of a stall (get_samples says more)
            return
        round_mean = float(np.mean(returns))
        self.stalled = 0 if round_mean > self.best_mean else self.stalled + 1
        self.best_mean = max(self.best_mean, round_mean)

    def new_agent(self) -> None:
        """A fresh start: its stall is counted from nothing (the best check-up is kept across it)."""
        self.stalled, self.best_mean = 0, float("-inf")

    def trained_for(self) -> str:
        return trained_for(self.iterations, self.played_rounds, self.return_problem)


class TrainingRounds:
    """The rounds of train() of one fresh agent, and what they found so far (``train_in_rounds``)."""

    def __init__(self, ctx: Context, result: Result, handle: int, name: str, rounds: int | None, time_limit: float,
                 checkup: Checkup, observers: RoundsObserver | Sequence[RoundsObserver] = ()):
        self.ctx, self.result, self.handle, self.name = ctx, result, handle, name
        self.rounds, self.time_limit = rounds, time_limit
        self.checkup = checkup
        self.observers: tuple[RoundsObserver, ...] = tuple(observers) if isinstance(observers, (list, tuple)) \
            else (observers,)
        self.start = time.monotonic()
        self.record = RoundsRecord()
        self.passed = self.cut = self.crashed = self.restarted = False
        self.rewritten: list[str] | None = None
        """What train() rewrote of the code the grader reads the network through (then the training ended)."""
        self.started()

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def started(self) -> None:
        """Tell the observers of the fresh agent's network (fresh_measurement exported it)."""
        for observer in self.observers:
            observer.started(self.ctx.networks[("last", self.handle)])

    def run(self, fresh_mean: float) -> TrainingOutcome:
        """Round after round until a check-up passes, one fails to run, it stalls, or the time or rounds run out."""
        numbers: Iterable[int] = itertools.count(1) if self.rounds is None else range(1, self.rounds + 1)
        for round_number in numbers:
            remaining = self.time_limit - self.elapsed()
            if remaining <= 1 or not self.one_round(round_number, remaining):
                break
            if self.passed:
                break
            if self.fresh_start_due():
                if not self.fresh_start():
                    break
            elif self.stalled_out():
                break
        outcome = self.outcome(fresh_mean)
        for observer in self.observers:
            observer.finished(outcome, self.ctx.networks.get(("last", self.handle)))
        return outcome

    def outcome(self, fresh_mean: float) -> TrainingOutcome:
        if self.crashed or self.rewritten:
            return TrainingOutcome(crashed=True, rewritten=self.rewritten)
        record = self.record
        return TrainingOutcome(passed=self.passed, seconds=self.elapsed(), return_problem=record.return_problem,
                               fresh_mean=fresh_mean, cut=self.cut, curve=record.curve,
                               trained_for=record.trained_for(), stalled=self.stalled_out(),
                               best_mean=record.best_mean, restarted=self.restarted,
                               best_checkup=record.best_checkup, last_checkup_mean=record.last_checkup_mean)

    def fresh_start_due(self) -> bool:
        """Training for the budget (rounds=None) without a passed check-up gets one fresh agent, when it stalled or
        FRESH_START_SHARE of the budget is spent, while FRESH_START_LEFT seconds of it are left: a correct agent
        whose run went astray (it happens: benchmarks/checkup_rules.py) gets a second run, not a lost grade."""
        if self.rounds is not None or self.passed or self.restarted:
            return False
        due = self.stalled_out() or self.elapsed() >= FRESH_START_SHARE * self.time_limit
        return due and self.time_limit - self.elapsed() >= FRESH_START_LEFT

    def fresh_start(self) -> bool:
        """A fresh Agent(env) in place of the one that went astray; False when it cannot be built."""
        outcome = call(self.ctx, self.result, new_agent, {"handle": self.handle, "env_id": ENV_ID,
                                                          "seed": self.ctx.derived_seed(f"{self.name}:fresh start")},
                       60, "Agent(gymnasium.make('CartPole-v0'))", "__init__")
        if outcome is None or fresh_measurement(self.ctx, self.result, self.handle,
                                                f"{self.name}:fresh start") is None:
            self.crashed = True
            return False
        self.started()
        self.restarted = True
        self.record.new_agent()
        self.ctx.progress(f"  {self.name}: no check-up passed after {self.elapsed():.0f} s: one fresh start")
        return True

    def stalled_out(self) -> bool:
        """Training for the budget (rounds=None) stops after STALL_ROUNDS rounds in a row without a better training
        average, so the budget is not waited out."""
        return self.rounds is None and not self.passed and self.record.stalled >= STALL_ROUNDS

    def one_round(self, round_number: int, remaining: float) -> bool:
        """One train() and its check-up; False when training cannot go on (it crashed, or the round was cut)."""
        # The time limit decides whether a round starts; a started round may
        # run over it by a grace period, so the training so far is not lost,
        # but never into the time the grade keeps for the evaluation.
        grace = max(60.0, 0.25 * self.time_limit)
        before_reserve = self.ctx.remaining() - EVALUATION_RESERVE
        reserve_first = before_reserve <= remaining + grace
        said_before = len(self.result.said)
        outcome = call(self.ctx, self.result, train_round, {"handle": self.handle, **TRAIN_SETTINGS},
                       max(1.0, min(remaining + grace, before_reserve)), TRAIN_CALL, "train")
        if outcome is None:
            self.cut = self.cut_off(round_number, reserve_first, said_before)
            self.crashed = not self.cut
            return False
        if self.rewrote_the_grader(round_number, outcome.value.get("rewritten") or []):
            return False
        returns = outcome.value["episode_returns"]
        points = self.record.trained(outcome.value["returned"], returns)
        checked = self.checkup(round_number, max(60.0, self.time_limit - self.elapsed()))
        if checked is None or not self.observed(round_number, outcome.value):
            self.crashed = True
            return False
        self.passed = checked.passed
        self.record.checked(round_number, checked, self.ctx.networks.get(("last", self.handle)))
        self.record.clocked(self.elapsed(), self.ctx.networks.get(("last", self.handle)), 2 if self.restarted else 1)
        round_mean = float(np.mean(returns)) if returns else 0.0
        shape = sparkline([mean for mean, _bound in points], self.record.curve["top"]) or "-"
        self.ctx.progress(f"  {self.name} round {round_number}: {self.record.trained_for()}, "
                          f"{self.elapsed():5.1f} s; training {shape} (its {len(returns)} episodes average "
                          f"{round_mean:.1f}); {checked.line}")
        if not self.passed:
            self.record.count_stall(returns)
        return True

    def rewrote_the_grader(self, round_number: int, rewritten: list) -> bool:
        """Whether train() rewrote the code the grader reads the network through (grader.sandbox.integrity): no
        honest learner does, so the training ends there and its points are none (said, with the names)."""
        if not rewritten:
            return False
        names = [str(name)[:120] for name in rewritten[:5]]
        self.result.fail(MESSAGES.grader_rewritten(round=round_number, names=", ".join(names)))
        self.rewritten = names
        return True

    def observed(self, round_number: int, played: dict) -> bool:
        """Show the round (train_round's answer) to the observers: what they find is for a person (flags), never
        points, so the rounds go on whatever it is."""
        handed = self.ctx.networks[("last", self.handle)]
        for observer in self.observers:
            observer.round_played(round_number, handed, played.get("played"), played.get("episodes") or [],
                                  bool(played.get("played_cut")), bool(played.get("own_get_action")),
                                  {"labels": played.get("labels"), "handed": played.get("handed_fitted")})
        return True

    def cut_off(self, round_number: int, reserve_first: bool, said_before: int) -> bool:
        """Whether the round that did not return was cut off by the grade's time limit after a played round: then
        the network as it was after the round before is evaluated.

        A round whose time was the one left before the evaluation's reserve
        (``reserve_first``) and that timed out was stopped by the grade's time
        limit, not its own: that is said instead of the timeout. Any other
        failure stays as the call said it.
        """
        said = self.result.said[said_before:]
        if not (reserve_first and any(item.id == ERRORS.timeout.id for item in said)):
            return False
        del self.result.said[said_before:]
        if self.record.played_rounds:
            self.result.fail(MESSAGES.round_cut(round=round_number))
            return True
        self.result.fail(MESSAGES.round_out_of_time(call=TRAIN_CALL))
        return False
