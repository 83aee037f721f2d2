"""``solved``: after training as long as the budget allows, 100 episodes on the grader's envs average >= 195."""

from __future__ import annotations

import functools
import math

import numpy as np

from grader.check import DID_NOT_RUN, Check, Context, Result
from grader.checks import train, training
from grader.checks.training import (SOLVED_BAR, STALL_ROUNDS, TRAINING_NEEDS, CheckupResult, TrainingOutcome,
                                    evaluation_timeout, grader_episodes, train_in_rounds)
from grader.messages import Messages, Said, note

SOLVED_EPISODES = 100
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
    no_better_than_random="not attempted: train() does not beat random play (the train check's best round averaged "
                          "{best:.1f} over the grader's episodes; random actions average {random}); make it learn "
                          "first.",
    solved=note("{episodes} evaluation episodes after {trained_for} ({seconds:.0f} s of training): mean {mean:.1f}, "
                "min {min:.0f}, std {std:.1f}: solved"),
    not_solved="{episodes} evaluation episodes after {trained_for} ({seconds:.0f} s of training): mean {mean:.1f}, "
               "min {min:.0f}, std {std:.1f}: not solved (needs {bar:.0f}).",
    scheme=note("Scheme: a mean of {bar:.0f} or more earns {points:g} points; below, up to {share:.0%} of them, rising "
                "linearly from a mean of 25."),
    stalled=note("Training stopped early: {rounds} rounds in a row without a better training average than "
                 "{best:.1f}, so the budget was not waited out."),
    budget_ran_out=note("The training budget of {budget:.0f} s ran out before a check-up passed: learn faster (a "
                        "higher learning rate, a few gradient steps per iteration) or give it --budget."),
)
TRAIN_DID_NOT_RUN = (*DID_NOT_RUN, *training.DID_NOT_TRAIN, train.MESSAGES.not_attempted.id)
"""What the train check can say that means train() never ran to its end: then solved is not attempted."""


SOLVED_CHECKUP = [(10, 198.0), (30, 199.0), (40, 199.0)]
"""The check-up after each round of the solved check, in stages: 10 episodes averaging 198, then 30 more with
the 40 averaging 199, then 40 more with the 80 averaging 199. A stage stops at the episode that makes its bar
unreachable, so a policy that is not ready costs a few episodes, not 80.

Stricter than 195 on purpose: a policy that learned by sampling still drops an episode now and then, and one
whose check-up averages 195 often averages less over the 100 final episodes. With the old rule (10 episodes
at 195, twice in a row) the solution lost 7.8 points on seed 3 after two check-ups at 200.
``python benchmarks/checkup_rules.py`` replays rules on recorded training runs (benchmarks/README.md has its table).
"""


def not_attempted(ctx: Context) -> Said | None:
    """Why solved can no longer be earned, from what the train check found: then it is not attempted."""
    train_result = ctx.results.get(train.CHECK.id)
    if train_result is None:
        return None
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
    its own envs (SOLVED_CHECKUP); once one passes, or the budget is spent, it
    plays 100 fresh consecutive episodes, seeded from the grader's seed, in its
    own process. Its actions are drawn by the grader's sampler from the agent's
    network (training.GraderSampler), in training and in every counted episode.
    """
    budget = min(ctx.budget, ctx.remaining() - training.EVALUATION_RESERVE)
    ctx.progress(f"  training in rounds (budget {budget:.0f} s)")
    outcome = train_in_rounds(ctx, result, 2, "solved", None, budget, functools.partial(checkup, ctx, result))
    if outcome.crashed:
        return
    seeds = [ctx.derived_seed(f"solved:final:{i}") for i in range(SOLVED_EPISODES)]
    evaluation = grader_episodes(ctx, result, 2, seeds, evaluation_timeout(ctx), "the evaluation",
                                 reuse_last=outcome.cut)
    if evaluation is not None:
        evaluated(result, outcome, np.asarray(evaluation["totals"]), budget)


def checkup(ctx: Context, result: Result, round_number: int, timeout: float) -> CheckupResult | None:
    """The check-up after a round, in SOLVED_CHECKUP's stages; each stops at the episode that makes its bar
    unreachable. None when the network could not play (the reason is in result)."""
    played: list[float] = []
    parts = []
    passed = True
    for stage, (episodes, bar) in enumerate(SOLVED_CHECKUP):
        seeds = [ctx.derived_seed(f"solved:round{round_number}:{stage}:{i}") for i in range(episodes)]
        count = len(played) + episodes
        # The episodes of this stage must bring the mean of all so far to the bar.
        needed = (bar * count - sum(played)) / episodes
        evaluation = grader_episodes(ctx, result, 2, seeds, timeout, "the grader's check-up", needed)
        if evaluation is None:
            return None
        if evaluation.get("gave_up"):
            parts.append(f"an episode of {evaluation['settled_by']:.0f} steps: {count} can no longer average {bar:g}")
            played.append(float(evaluation["settled_by"]))  # the episode that settled it, for the picture
            passed = False
            break
        played += evaluation["totals"]
        mean = float(np.mean(played))
        parts.append(f"{count} episodes average {mean:.1f} (needs {bar:g})")
        if mean < bar:
            passed = False
            break
    mean = float(np.mean(played)) if played else None  # of the episodes it saw end
    return CheckupResult(passed, "check-up: " + ", then ".join(parts) + (": solved" if passed else ""), mean)


def evaluated(result: Result, outcome: TrainingOutcome, totals: np.ndarray, budget: float) -> None:
    """The score of the final evaluation's ``totals``, and the report: solved, or not and why the training ended."""
    mean = float(totals.mean())
    summary = dict(episodes=SOLVED_EPISODES, trained_for=outcome.trained_for, seconds=outcome.seconds, mean=mean,
                   min=float(totals.min()), std=float(totals.std()))
    scheme = MESSAGES.scheme(bar=SOLVED_BAR, points=result.max_score, share=PARTIAL_SHARE)
    result.score = solved_score(mean, result.max_score)
    result.facts["curve"] = curve = {**outcome.curve, "final": mean, "final_episodes": SOLVED_EPISODES,
                                     "bar": SOLVED_BAR}
    shapes = training.training_shape(curve)
    result.details.append(training.fresh_detail(outcome.fresh_mean))
    if mean >= SOLVED_BAR:
        result.details += [MESSAGES.solved(**summary).line, shapes.line, scheme.line]
        return
    result.fail(MESSAGES.not_solved(**summary, bar=SOLVED_BAR), shapes, scheme)
    if outcome.stalled:
        result.fail(MESSAGES.stalled(rounds=STALL_ROUNDS, best=outcome.best_mean))
    elif not outcome.passed:
        result.fail(MESSAGES.budget_ran_out(budget=budget))


CHECK = Check("solved", 25, "after training, 100 evaluation episodes on the grader's envs average >= 195", "train",
              check_solved, operations=training.OPERATIONS, slow=True, precondition=not_attempted,
              depends_on=(*TRAINING_NEEDS, train.CHECK.method), training_time=None, messages=MESSAGES)
