"""``train``: a short train() from a fresh agent clearly beats random actions on the grader's own episodes."""

from __future__ import annotations

import numpy as np

from grader.check import Check, Context, Result, hangs
from grader.checks import trainee, training
from grader.checks.rounds import train_in_rounds
from grader.checks.training import TRAINING_NEEDS, CheckupResult, TrainingOutcome, grader_episodes
from grader.messages import Messages, Said, hint, note

RANDOM_POLICY_MEAN = 22.4
"""Mean reward of uniformly random actions on CartPole-v0 (measured over 10,000 episodes)."""
TRAIN_ROUNDS = 6
TRAIN_EVAL_EPISODES = 20
TRAIN_TIME_LIMIT = 150.0
"""Seconds of training within which the train check's rounds start (a started round may finish)."""
LEARNING_SHARE = 0.5
"""The share of the points for learning when train() returns the wrong thing (the rest is for its return value)."""
RANDOM_BOUND = 30.5
"""Above random play, by the grader's 20 episodes: random actions average 22.4 with a standard deviation of 2.7
for a mean of 20 episodes, so 30.5 is three of them above. A train check whose best round stays below it did
not beat random play, and solved is not attempted."""
TRAIN_BAR = 50.0
"""The mean a short training must reach over the grader's 20 episodes. A random
policy averages 22.4 (standard deviation 12 per episode, 2.7 for a mean of 20):
50 is ten standard deviations above it."""

MESSAGES = Messages(
    "train",
    learnt=note("after {trained_for} the agent averages {mean:.1f} over the grader's {episodes} episodes (random "
                "actions: {random})"),
    learns_wrong_return="It learns ({learnt}): {share:.0%} of the points; the rest is for returning (reward_means, "
                        "reward_bounds), one entry of each per iteration run.",
    not_learning="after {trained_for} ({seconds:.0f} s) the agent averages {mean:.1f} over the grader's {episodes} "
                 "episodes; random actions average {random}, and a learning agent passes {bar:.0f}.",
    fit_the_elite=hint("each iteration must fit self.model on the elite that filter_episodes returns (x_train, "
                       "y_train), and keep the same model between calls. A learning rate of 0.01 learns CartPole in "
                       "a few dozen steps."),
    not_attempted="not attempted: {method} does not finish (see its check above), and train runs through it; fix "
                  "{method} first.",
)


def check_train(ctx: Context, result: Result) -> None:
    """A short train() from a fresh agent clearly beats random actions on the grader's own episodes.

    train(percentile=70, num_iterations=5, num_episodes=16) in up to six
    rounds; after each, 20 episodes on the grader's envs, the agent's
    get_action choosing. Passing needs a mean of 50 (random actions: 22.4).
    """
    means: list[float] = []

    def checkup(round_number: int, timeout: float) -> CheckupResult | None:
        seeds = [ctx.derived_seed(f"train:round{round_number}:{i}") for i in range(TRAIN_EVAL_EPISODES)]
        evaluation = grader_episodes(ctx, result, 1, seeds, timeout, "the grader's episodes")
        if evaluation is None:
            return None
        means.append(float(np.mean(evaluation["totals"])))
        return CheckupResult(means[-1] >= TRAIN_BAR,
                             f"the grader's {TRAIN_EVAL_EPISODES} episodes average {means[-1]:.1f}", means[-1])

    outcome = train_in_rounds(ctx, result, 1, "train", TRAIN_ROUNDS, TRAIN_TIME_LIMIT, checkup)
    outcome.record_facts(result, verdicts=True)
    if outcome.crashed:
        return
    result.details.append(training.fresh_detail(outcome.fresh_mean))
    result.facts["best_mean"] = max(means) if means else 0.0
    if outcome.return_problem:
        result.fail(outcome.return_problem)
    if outcome.passed:
        learnt(result, outcome, means[-1])
    else:
        result.fail(MESSAGES.not_learning(trained_for=outcome.trained_for, seconds=outcome.seconds,
                                          mean=means[-1] if means else 0, episodes=TRAIN_EVAL_EPISODES,
                                          random=RANDOM_POLICY_MEAN, bar=TRAIN_BAR),
                    training.training_shape(outcome.curve), MESSAGES.fit_the_elite())


def learnt(result: Result, outcome: TrainingOutcome, mean: float) -> None:
    """A check-up passed: full points, or LEARNING_SHARE of them when what train() returns is wrong."""
    said = MESSAGES.learnt(trained_for=outcome.trained_for, mean=mean, episodes=TRAIN_EVAL_EPISODES,
                           random=RANDOM_POLICY_MEAN)
    if outcome.return_problem:
        result.score = result.max_score * LEARNING_SHARE
        result.fail(MESSAGES.learns_wrong_return(learnt=said.text, share=LEARNING_SHARE))
    else:
        result.score = result.max_score
        result.details.append(said.line)


def not_attempted(ctx: Context) -> Said | None:
    """Why train is not attempted: a method it runs through never returns (its own check timed out)."""
    endless = hangs(ctx, CHECK)
    return MESSAGES.not_attempted(method=endless) if endless else None


CHECK = Check("train", 10, "a short training clearly beats random actions on the grader's episodes", "train", check_train,
              operations=trainee.OPERATIONS, depends_on=TRAINING_NEEDS, plays_network=True, afterwards=training.how_played,
              precondition=not_attempted, training_time=TRAIN_TIME_LIMIT, messages=MESSAGES)
