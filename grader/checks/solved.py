"""``solved``: after training as long as the budget allows, 100 episodes on the grader's envs average >= 195."""

from __future__ import annotations

import functools
import math

import numpy as np

from grader.check import DID_NOT_RUN, Check, Context, Result
from grader.checks import train, trainee, training
from grader.checks.rounds import train_in_rounds
from grader.checks.training import (SOLVED_BAR, STALL_ROUNDS, TRAINING_NEEDS, CheckupResult, TrainingOutcome,
                                    evaluation_timeout, grader_test)
from grader.messages import Messages, Said, note
from grader.evidence.stats import MeanTest, mean_interval

SOLVED_EPISODES = 100
"""The criterion's episodes: the evaluation's first stage (FINAL_TEST plays more where their mean is within noise
of 195)."""
FINAL_TEST = MeanTest(low=192.0, high=197.0, bar=SOLVED_BAR, pass_error=0.01, fail_error=0.001,
                      stages=(SOLVED_EPISODES, 200, 400, 800, 1600, 3200), first_fail=800)
"""The evaluation: a network whose true mean is 197 or more fails with probability at most 0.1 %, one whose true
mean is 192 or less passes with at most 1 %; between, the mean of all the episodes played decides (>= 195). A
network below 195 fails from 800 episodes on (simulated on the worst returns, 0 or 200, tests/unit/test_scoring.py:
0.08 % of networks of true mean 197 fail, 0.16 % of 192 pass).
Episodes cost almost nothing here (the grader's process, the native vector env: 3200 in about 0.4 s)."""
CHECKUP_TEST = MeanTest(low=195.5, high=199.0, bar=197.5, pass_error=0.01, fail_error=0.1,
                        stages=(100, 200, 400))
"""The check-up after each round, the same statistics: "ready" (training stops) rules out a true mean of 195.5
or less (at most 1 % of such networks are called ready); "not yet" at 100 episodes already when the mean rules
out 199. Ready networks then pass FINAL_TEST all but never: ``python benchmarks/checkup_rules.py --full-rule``
replays the whole rule on recorded training runs of three correct agents (benchmarks/README.md)."""
PARTIAL_SHARE = 0.7
"""Below 195, at most this share of the points, rising linearly from a mean of 25."""


def solved_score(mean: float, points: float) -> float:
    """The points for the evaluation's mean: all of them from 195; below, PARTIAL_SHARE at most, rising linearly
    from a mean of 25, rounded down to a tenth."""
    if mean >= SOLVED_BAR:
        return points
    share = PARTIAL_SHARE * min(max((mean - 25.0) / (SOLVED_BAR - 25.0), 0.0), 1.0)
    return math.floor(points * share * 10) / 10


MESSAGES = Messages(
    "solved",
    train_does_not_run="not attempted: train() does not run (see the train check); fix it first.",
    balances_untrained="not attempted: before any training the network already averaged {mean:.1f} (see the train "
                       "check); points are for what train() learns.",
    grader_rewritten="not attempted: train() rewrote code the grader reads the network through (see the train "
                     "check); points are for what train() learns.",
    no_better_than_random="not attempted: train() does not beat random play (the train check's best round averaged "
                          "{best:.1f} over the grader's episodes; random actions average {random}); make it learn "
                          "first.",
    solved=note("after {trained_for} ({seconds:.0f} s of training), the evaluation: mean {mean:.1f} ± {half:.1f} "
                "over {episodes} episodes (min {min:.0f}): solved"),
    not_solved="after {trained_for} ({seconds:.0f} s of training), the evaluation: mean {mean:.1f} ± {half:.1f} "
               "over {episodes} episodes (min {min:.0f}): not solved (needs {bar:.0f}).",
    how_many=note("The grader plays {first} evaluation episodes, and more (up to {cap}) while their mean is within "
                  "noise of {bar:.0f}, so that luck does not decide: a network that truly averages {high:.0f} fails "
                  "at most {fail_error:.1%} of the time, one that averages {low:.0f} passes at most "
                  "{pass_error:.0%}. ± is the 95 % interval of the mean."),
    fresh_start=note("No check-up passed in the first part of the budget (or training stalled): the grader trained "
                     "one fresh agent."),
    best_network=note("No check-up passed, so the grader evaluated the best network training produced: the one "
                      "after round {round} ({iterations} iterations), whose check-up averaged {mean:.1f}, the "
                      "highest."),
    scheme=note("Scheme: a mean of {bar:.0f} or more earns {points:g} points; below, up to {share:.0%} of them, rising "
                "linearly from a mean of 25."),
    stalled=note("Training stopped early: {rounds} rounds in a row without a better training average than "
                 "{best:.1f}, so the budget was not waited out."),
    budget_ran_out=note("The training budget of {budget:.0f} s ran out before a check-up passed: learn faster (a "
                        "higher learning rate, a few gradient steps per iteration) or give it --budget."),
)
TRAIN_DID_NOT_RUN = (*DID_NOT_RUN, *training.DID_NOT_TRAIN, train.MESSAGES.not_attempted.id)
"""What the train check can say that means train() never ran to its end: then solved is not attempted."""


def not_attempted(ctx: Context) -> Said | None:
    """Why solved can no longer be earned, from what the train check found: then it is not attempted."""
    train_result = ctx.results.get(train.CHECK.id)
    if train_result is None:
        return None
    if train_result.facts.get("rewritten"):
        return MESSAGES.grader_rewritten()
    if train_result.score == 0 and train_result.has(*TRAIN_DID_NOT_RUN):
        return MESSAGES.train_does_not_run()
    untrained = train_result.facts.get("balances_untrained")
    if untrained is not None:
        return MESSAGES.balances_untrained(mean=untrained)
    best = train_result.facts.get("best_mean")
    if train_result.score == 0 and best is not None and best < train.RANDOM_BOUND:
        return MESSAGES.no_better_than_random(best=best, random=train.RANDOM_POLICY_MEAN)
    return None


def check_solved(ctx: Context, result: Result) -> None:
    """Training as long as the budget allows, then 100 consecutive episodes on the grader's envs average >= 195.

    The agent is trained by its own train() in rounds of 5 iterations of 16
    episodes (percentile 70). After each round the grader plays a check-up on
    its own envs (CHECKUP_TEST); once one passes, or the budget is spent, it
    plays fresh episodes, seeded from the grader's seed, in its own process: 100,
    and more while their mean is within noise of 195 (FINAL_TEST). Training
    without a passed check-up gets one fresh start while the budget allows. Its actions are drawn by the grader's sampler from the agent's
    network (trainee.GraderSampler), in training and in every counted episode.
    """
    budget = min(ctx.budget, ctx.remaining() - training.EVALUATION_RESERVE)
    ctx.progress(f"  training in rounds (budget {budget:.0f} s)")
    outcome = train_in_rounds(ctx, result, 2, "solved", None, budget, functools.partial(checkup, ctx, result))
    outcome.record_facts(result)
    if outcome.crashed:
        return
    best = best_network(outcome)
    evaluation = grader_test(ctx, result, 2, FINAL_TEST, "solved:final", evaluation_timeout(ctx), "the evaluation",
                             reuse_last=outcome.cut, exported=None if best is None else best["network"])
    if evaluation is not None:
        evaluated(result, outcome, np.asarray(evaluation["totals"]), budget, best)


def best_network(outcome: TrainingOutcome) -> dict | None:
    """The best check-up's network (TrainingOutcome.best_checkup) where no check-up passed and the last check-up
    averaged less: the network the evaluation plays then. None: the last network is played."""
    best, last = outcome.best_checkup, outcome.last_checkup_mean
    if outcome.passed or best is None or best["network"] is None or last is None or best["mean"] <= last:
        return None
    return best


def checkup(ctx: Context, result: Result, round_number: int, timeout: float) -> CheckupResult | None:
    """The check-up after a round: CHECKUP_TEST's stages on the grader's envs. None when the network could not
    play (the reason is in result)."""
    played = grader_test(ctx, result, 2, CHECKUP_TEST, f"solved:round{round_number}", timeout,
                         "the grader's check-up")
    if played is None:
        return None
    mean, half = mean_interval(played["totals"])
    verdict = "ready" if played["passed"] else f"not ready yet (ready: {CHECKUP_TEST.bar:g} and clear of " \
                                                f"{CHECKUP_TEST.low:g})"
    return CheckupResult(played["passed"], f"check-up: {len(played['totals'])} episodes average {mean:.1f} ± "
                                           f"{half:.1f}: {verdict}", mean)


def evaluated(result: Result, outcome: TrainingOutcome, totals: np.ndarray, budget: float,
              best: dict | None = None) -> None:
    """The score of the final evaluation's ``totals``, and the report: solved, or not and why the training ended;
    ``best``: the best check-up's, whose network was evaluated (best_network)."""
    mean, half = mean_interval(totals)
    summary = dict(episodes=len(totals), trained_for=outcome.trained_for, seconds=outcome.seconds, mean=mean,
                   half=half, min=float(totals.min()))
    how_many = MESSAGES.how_many(first=SOLVED_EPISODES, cap=FINAL_TEST.stages[-1], bar=SOLVED_BAR,
                                 high=FINAL_TEST.high, low=FINAL_TEST.low, fail_error=FINAL_TEST.fail_error,
                                 pass_error=FINAL_TEST.pass_error)
    scheme = MESSAGES.scheme(bar=SOLVED_BAR, points=result.max_score, share=PARTIAL_SHARE)
    result.score = solved_score(mean, result.max_score)
    result.facts["network"] = outcome.network
    result.facts["curve"] = curve = {**outcome.curve, "final": mean, "final_episodes": len(totals),
                                     "final_half": half, "bar": SOLVED_BAR}
    shapes = training.training_shape(curve)
    result.details.append(training.fresh_detail(outcome.fresh_mean))
    restarted = [MESSAGES.fresh_start()] if outcome.restarted else []
    if best is not None:
        restarted.append(MESSAGES.best_network(round=best["round"], iterations=best["iterations"],
                                               mean=best["mean"]))
    if mean >= SOLVED_BAR:
        result.details += [said.line for said in (MESSAGES.solved(**summary), how_many, *restarted, shapes, scheme)]
        return
    result.fail(MESSAGES.not_solved(**summary, bar=SOLVED_BAR), how_many, *restarted, shapes, scheme)
    if outcome.stalled:
        result.fail(MESSAGES.stalled(rounds=STALL_ROUNDS, best=outcome.best_mean))
    elif not outcome.passed:
        result.fail(MESSAGES.budget_ran_out(budget=budget))


CHECK = Check("solved", 25, "after training, the evaluation episodes on the grader's envs average >= 195", "train",
              check_solved, operations=trainee.OPERATIONS, slow=True, precondition=not_attempted,
              depends_on=(*TRAINING_NEEDS, train.CHECK.method), plays_network=True, afterwards=training.how_played, training_time=None,
              messages=MESSAGES)
