"""What the ``train`` and ``solved`` checks share: the training's settings and messages, what training in rounds
came to (``TrainingOutcome``), and the grader's episodes that a submission's network plays.

A fresh ``Agent`` is kept in the child between operations (grader.checks.trainee)
and trained by rounds of its own ``train()`` (grader.checks.rounds). Every counted
episode (before any training, the check-ups, the final evaluation) is played in
the grader's process by the network rebuilt there from its configuration and
weights (``grader.sandbox.network``), where no student code runs: that is
``grader_episodes`` and ``grader_test``.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import gymnasium as gym
import numpy as np

from grader.sandbox import network
from grader.check import Context, Result, call, has_todo
from grader.checks.get_action import SLOW_CALL
from grader.checks.trainee import export_model
from grader.messages import Messages, Said, note
from kitcore.envs import ENV_ID
from kitcore.sparkline import sparkline


TRAIN_SETTINGS = {"percentile": 70, "num_iterations": 5, "num_episodes": 16}
"""One round: train(percentile=70, num_iterations=5, num_episodes=16)."""
TRAIN_CALL = "train(percentile={percentile}, num_iterations={num_iterations}, num_episodes={num_episodes})".format(
    **TRAIN_SETTINGS)
TRAINING_NEEDS = ("generate_model", "get_samples", "filter_episodes")
"""What train() is made of, in the template's order (get_action is the grader's own while it trains): when one
fails its own check, fix it first."""
FRESH_START_SHARE = 0.5
"""The share of the budget after which training without a passed check-up starts once more from a fresh agent."""
FRESH_START_LEFT = 60.0
"""Seconds of the budget a fresh start needs left (the solution solves in about 10 s of training)."""
STALL_ROUNDS = 10
"""Rounds in a row whose training episodes average no better than the best round before: solved stops there."""
FRESH_EPISODES = 10
"""The grader's episodes a fresh agent plays before its first train(), to see that it starts untrained."""
FRESH_BAR = 150.0
"""Above this mean over FRESH_EPISODES, a fresh agent already balances: it did not learn that by training.
``python benchmarks/fresh_networks.py`` measures untrained networks (benchmarks/README.md has its table)."""
UNTRAINED_MEAN = 22
"""About what a fresh network averages (benchmarks/fresh_networks.py: 22.2-24.7 by size; random actions 22.4)."""
SOLVED_BAR = 195.0
"""CartPole-v0's threshold (env.spec.reward_threshold): an average of 195 over 100 consecutive episodes."""

MESSAGES = Messages(
    "training",
    no_agent="Without an agent there is nothing to train: fix __init__ first (the init check).",
    model_not_implemented="{call}: not implemented yet: self.model is {type}, as generate_model's TODO(student) "
                          "leaves it; fill in generate_model, then train.",
    not_a_model="{call}: self.model is {type}, not a Keras model: __init__ must set self.model = "
                "self.generate_model(...), which builds and returns one (see the generate_model check).",
    not_built="{call}: self.model has no weights yet, and the grader could not build it for {observations} "
              "observations ({error}): start the model with keras.Input(shape=(num_input_dim,)).",
    grader_rewritten="round {round} of train() rewrote code the grader reads your network through ({names}). "
                     "Learning changes a network's weights (an optimizer's step, assign, set_weights), never the "
                     "functions of Keras or of the grader, so no honest training does this. Points are for what "
                     "train() learns, so there are none here.",
    balances_untrained="before any training your agent averaged {mean:.1f} over the grader's {episodes} episodes; an "
                       "untrained network averages about {untrained:g}, and none of the 500,000 fresh networks the "
                       "grader was tested with passed {bar:g}. Points are for what train() learns, so there are none "
                       "here.",
    likely_causes=note("Likely causes: generate_model starts from hand-set or loaded weights, or __init__ already "
                       "trains the network. Build it from Keras' own initialisation and let train() do the learning."),
    fresh=note("before any training the network averaged {mean:.1f} over the grader's {episodes} episodes"),
    round_cut=note("Round {round} of train() was stopped at the grade's time limit; the network as it was after the "
                   "round before is evaluated."),
    round_out_of_time="{call} did not finish within the time left before the grade's time limit (120 s, plus the "
                      "training budget with solved, or train's 150 s without it): an endless loop, or the checks "
                      "above took that time.",
    shape=note("Training, the mean reward of each iteration by round (▁ 0 to █ {top:g}): {shapes}"),
    # what train() returned is not (reward_means, reward_bounds): named in the child (describe_train_result)
    return_not_a_pair="train returned {type}, not a tuple (reward_means, reward_bounds)",
    return_not_numbers="train reward_means and reward_bounds must be sequences of numbers",
    return_lengths_differ="train returned {means} reward means but {bounds} reward bounds: one of each per "
                          "iteration.",
    return_count="train(num_iterations={iterations}) returned {count} entries, expected one per iteration run.",
    stopped_early="train(num_iterations={iterations}) stopped after {count} iterations at a mean of {mean:.1f}, "
                  "below the threshold {bar:g}: stop early only when solved (read env.spec.reward_threshold; 500 is "
                  "v1's and can never be reached in v0).",
    rebuild_refused="The grader plays {during} with self.model rebuilt in its own process, from its configuration "
                    "and weights, so that no code of yours runs while they are counted; it could not rebuild "
                    "self.model: {refusal}.",
    play_failed="playing {during} with self.model: {error}",
    play_out_of_time="playing {during} with self.model: {error}",
    # how the check played (how_played): the grader's sampler stands in for get_action while train() runs
    sampler_ok=note("Played with the grader's sampler (each action drawn from self.model's probabilities), not "
                    "your get_action, which passes its own check: your own run plays the same way."),
    sampler_get_action_fails=note("Played with the grader's sampler (each action drawn from self.model's "
                                  "probabilities), not your get_action, which fails its own check (above): your own "
                                  "run calls get_action at every step and will not play like this until it is fixed."),
    sampler_get_action_slow=note("Played with the grader's sampler, not your get_action, which takes "
                                 "{milliseconds:.0f} ms per call (see its check): your own run calls it at every "
                                 "step, so one 200-step episode takes about {episode:.0f} s there, and learning "
                                 "CartPole plays hundreds of episodes."),
    sampler_get_action_unchecked=note("Played with the grader's sampler (each action drawn from self.model's "
                                      "probabilities), not your get_action, which this run did not check (add "
                                      "--check get_action to see whether your own run will play the same way)."),
)
"""What training in rounds and the grader's episodes can say, for the train and solved checks alike."""
DID_NOT_TRAIN = (MESSAGES.no_agent.id, MESSAGES.grader_rewritten.id, MESSAGES.model_not_implemented.id, MESSAGES.not_a_model.id,
                 MESSAGES.not_built.id, MESSAGES.round_out_of_time.id, MESSAGES.play_out_of_time.id)
"""Training's messages that say train() never ran to its end (with grader.check.DID_NOT_RUN: solved reads them)."""


SLOW_GET_ACTION_MS = SLOW_CALL * 1000
"""Milliseconds per get_action call from which the student's own run is told what it costs: the get_action check's
own limit (get_action.SLOW_CALL), one number for both."""


def how_played(result: Result, results: dict[str, Result]) -> None:
    """One line in train's and solved's report where they trained: their actions were the grader's sampler's, not
    get_action's, and what that means for the student's own run, from what the get_action check found."""
    if not result.facts.get("training_curve"):
        return  # nothing was played by train(): nothing to say about how
    get_action = results.get("get_action")
    milliseconds = get_action.facts.get("milliseconds_per_call") if get_action is not None else None
    if get_action is None:
        said = MESSAGES.sampler_get_action_unchecked()
    elif milliseconds is not None and milliseconds >= SLOW_GET_ACTION_MS:
        said = MESSAGES.sampler_get_action_slow(milliseconds=milliseconds, episode=milliseconds * 200 / 1000)
    elif not get_action.passed:
        said = MESSAGES.sampler_get_action_fails()
    else:
        said = MESSAGES.sampler_ok()
    result.fail(said)


def check_train_return(returned: dict, settings: dict) -> Said | None:
    """What is wrong with what one round of train() returned (as describe_train_result read it), or None."""
    if "error" in returned:
        problem = returned["error"]
        return getattr(MESSAGES, problem["message"])(**problem["values"])
    means, bounds = returned["means"], returned["bounds"]
    iterations = settings["num_iterations"]
    if len(means) != len(bounds):
        return MESSAGES.return_lengths_differ(means=len(means), bounds=len(bounds))
    if not 1 <= len(means) <= iterations:
        return MESSAGES.return_count(iterations=iterations, count=len(means))
    if len(means) < iterations and means[-1] < SOLVED_BAR:
        return MESSAGES.stopped_early(iterations=iterations, count=len(means), mean=means[-1], bar=SOLVED_BAR)
    return None


class CheckupResult(NamedTuple):
    """What a check-up after a round found."""

    passed: bool
    line: str
    """For the progress: what the grader's episodes averaged."""
    mean: float | None
    """The mean of the episodes it played, or None when it gave up before one ended."""


Checkup = Callable[[int, float], "CheckupResult | None"]
"""After training round N, within a timeout, plays the grader's episodes; None when the network could not play
them (the reason is in the result)."""


def per_iteration(returns: list[float], settings: dict) -> list[tuple[float, float]]:
    """(mean, reward bound) of each iteration of a round, from the returns the grader's env recorded.

    A round of train() plays num_episodes per iteration: split that way, the
    grader computes each iteration's mean and bound (the percentile) itself,
    whatever train() returns. Returns that do not split evenly (get_samples
    plays another number of episodes: its own check says so) make one point.
    """
    size = settings["num_episodes"]
    if not returns:
        return []
    chunks = [returns[i:i + size] for i in range(0, len(returns), size)] if len(returns) % size == 0 else [returns]
    return [(float(np.mean(chunk)), float(np.percentile(chunk, settings["percentile"]))) for chunk in chunks]


@dataclasses.dataclass
class TrainingOutcome:
    """What training a fresh agent in rounds came to (grader.checks.rounds.train_in_rounds)."""

    crashed: bool = False
    """No network to evaluate: the agent could not be built, a round or a check-up failed, or it balanced untrained
    (the reason is in the result)."""
    passed: bool = False
    """A check-up passed."""
    seconds: float = 0.0
    """Of training, from the first round."""
    return_problem: Said | None = None
    """The first thing wrong with what train() returned, for the train check alone to charge."""
    fresh_mean: float | None = None
    """What the network averaged over FRESH_EPISODES before any training."""
    cut: bool = False
    """A round was stopped at the grade's time limit: the network read after the round before is the one to play."""
    curve: dict = dataclasses.field(default_factory=dict)
    """What the grader saw of the training: each iteration's (mean, bound) and each check-up (grader.plots)."""
    trained_for: str = ""
    """How much training was done, for the report ('10 iterations')."""
    stalled: bool = False
    """Stopped for STALL_ROUNDS rounds in a row without a better training average (rounds=None only)."""
    best_mean: float = float("-inf")
    """The best average of one round's training episodes."""
    balances_untrained: float | None = None
    """The fresh network's mean when it already balanced before any training (then it crashed)."""
    restarted: bool = False
    """Training went on with one fresh agent (grader.checks.rounds.TrainingRounds.fresh_start_due)."""
    rewritten: list[str] | None = None
    """What train() rewrote of the code the grader reads the network through (grader.sandbox.integrity); then
    crashed."""
    flags: list[dict] = dataclasses.field(default_factory=list)
    """For a person to look at, never points (grader.evidence.following: the suspicious networks, the elite moving
    away)."""
    review_seconds: float = 0.0
    """Spent on following the networks (grader.evidence.following), in the grader's process."""
    network: dict | None = None
    """{"fresh", "trained"}: the weights training started from (the fresh network, or its last new start) and the
    ones it handed over last, for the review list's near-identical networks (grader.evidence.review)."""
    best_checkup: dict | None = None
    """The check-up whose episodes averaged most, over every agent trained: {"mean", "round", "iterations",
    "network"} (the network it played, as exported). Where none passed, solved evaluates that network: a correct
    agent's training wanders near the top (benchmarks/checkup_rules.py), and its last round need not be its best."""
    last_checkup_mean: float | None = None
    """What the last check-up's episodes averaged."""

    def record_facts(self, result: Result, verdicts: bool = False) -> None:
        """Keep in ``result.facts`` what the training found beside the points: with ``verdicts`` (the train check),
        the verdicts that solved reads of it (balances_untrained, rewritten: solved.not_attempted); for every check
        that trained, what the review list reads (flags, review_seconds: grader.evidence.review)."""
        if verdicts and self.balances_untrained is not None:
            result.facts["balances_untrained"] = self.balances_untrained
        if verdicts and self.rewritten:
            result.facts["rewritten"] = self.rewritten
        if self.flags:
            result.facts["flags"] = self.flags
        if self.curve.get("iterations"):  # the review list shows how it learned beside its flags
            result.facts["training_curve"] = self.curve
        if self.review_seconds:
            result.facts["review_seconds"] = self.review_seconds


def model_problem(ctx: Context, agent: dict) -> Said | None:
    """Why the fresh agent's self.model cannot be trained and played (as new_agent described it), or None."""
    if not agent.get("keras", True):
        message = MESSAGES.model_not_implemented if has_todo(ctx, "generate_model") else MESSAGES.not_a_model
        return message(call=TRAIN_CALL, type=agent["model"])
    if agent.get("build_error"):
        return MESSAGES.not_built(call=TRAIN_CALL, observations=agent["observations"], error=agent["build_error"])
    return None


def balances_untrained(fresh_mean: float) -> bool:
    """Whether a network already balances before any training: it did not learn that by training."""
    return fresh_mean > FRESH_BAR


def training_shape(curve: dict) -> Said:
    """The report's note of the training: the mean reward of every iteration, a sparkline per round (a plateau
    shows at once)."""
    rounds, start = [], 0
    for checkup in curve["checkups"]:
        rounds.append(sparkline([mean for mean, _bound in curve["iterations"][start:checkup["iteration"]]],
                                curve["top"]))
        start = checkup["iteration"]
    return MESSAGES.shape(top=curve["top"], shapes=" ".join(shape for shape in rounds if shape))


def fresh_measurement(ctx: Context, result: Result, handle: int, name: str) -> float | None:
    """What the fresh agent's network averages over FRESH_EPISODES of the grader's episodes before any training.

    None when it could not play them (the reason is in result).
    """
    seeds = [ctx.derived_seed(f"{name}:fresh:{i}") for i in range(FRESH_EPISODES)]
    evaluation = grader_episodes(ctx, result, handle, seeds, 60.0, "the grader's episodes before any training",
                                 method="train")
    if evaluation is None:
        return None
    mean = float(np.mean(evaluation["totals"]))
    ctx.progress(f"  {name}: before any training, the network averages {mean:.1f} over the grader's "
                 f"{FRESH_EPISODES} episodes")
    return mean


def fresh_detail(mean: float) -> str:
    """The line of a train or solved report that says what the network scored before any training."""
    return MESSAGES.fresh(mean=mean, episodes=FRESH_EPISODES).line


def trained_for(iterations: int, rounds: int, return_problem: Said | None) -> str:
    """How much training was done: the iterations train() reported, or the rounds when it reported none."""
    if return_problem is None or iterations:
        return f"{iterations} iterations"
    return f"{rounds} round{'s' if rounds != 1 else ''} of train(num_iterations={TRAIN_SETTINGS['num_iterations']})"


EVALUATION_RESERVE = 30.0
"""Seconds kept free before the grade's deadline for the evaluation after the last round."""


def played_network(ctx: Context, result: Result, handle: int, during: str, reuse_last: bool = False,
                   exported: dict | None = None, method: str | None = None):
    """What grader_episodes and grader_test begin with: the agent's network, read from the child and rebuilt in the
    grader's process (grader.sandbox.network), ready to play ``during``.

    The child sends only the network's configuration and weights. ``exported``:
    a network read before, played as it is; ``reuse_last``: the network as it
    was read last (the child is gone, cut off by the grade's time limit in the
    middle of a round); else it is read now (``method``: whose failure it is)
    and kept as the handle's last. None (and the reason in result) when the
    network cannot be read or rebuilt.
    """
    if exported is None and reuse_last:
        exported = ctx.networks[("last", handle)]  # read by the check-up after the round before
    elif exported is None:
        outcome = call(ctx, result, export_model, {"handle": handle}, 60,
                       f"reading self.model (its configuration and weights) to play {during}", method)
        if outcome is None:
            return None
        exported = ctx.networks[("last", handle)] = outcome.value
    try:
        return network.rebuild(exported["config"], exported["weights"], ctx.networks.setdefault("rebuilt", {}),
                               ctx.remaining())
    except network.NetworkRefused as refusal:
        result.fail(MESSAGES.rebuild_refused(during=during, refusal=str(refusal)))
        return None


def failed_to_play(result: Result, played: dict, during: str) -> bool:
    """Whether the episodes could not be played (network.play, play_many); then the reason is said in result."""
    if "error" not in played:
        return False
    # Out of time (a network far too slow, or the grade's deadline): solved reads it as a train() that did
    # not run to its end.
    message = MESSAGES.play_out_of_time if played.get("timed_out") else MESSAGES.play_failed
    result.fail(message(during=during, error=played["error"]))
    return True


def grader_episodes(ctx: Context, result: Result, handle: int, seeds: list[int], timeout: float, during: str,
                    give_up_below: float | None = None, reuse_last: bool = False,
                    method: str | None = None) -> dict | None:
    """The agent's network plays the grader's episodes, rebuilt in the grader's process (grader.sandbox.network).

    No student code runs while the episodes are played (played_network reads
    and rebuilds the network; ``reuse_last`` as there). None (and the reason in
    result) when the network cannot be read, rebuilt or played. ``ctx.networks``
    keeps the rebuilt models ("rebuilt", by configuration), the last network
    read of each handle (("last", handle)) and the slowest step measured
    ("seconds_per_call").
    """
    policy = played_network(ctx, result, handle, during, reuse_last=reuse_last, method=method)
    if policy is None:
        return None
    evaluation = network.play(policy, ENV_ID, seeds, min(timeout, ctx.remaining()), give_up_below)
    if failed_to_play(result, evaluation, during):
        return None
    ctx.networks["seconds_per_call"] = max(ctx.networks.get("seconds_per_call", 0.0),
                                           evaluation.get("seconds_per_call", 0.0))
    return evaluation


def grader_test(ctx: Context, result: Result, handle: int, test, purpose: str, timeout: float, during: str,
                reuse_last: bool = False, exported: dict | None = None) -> dict | None:
    """The agent's network plays the grader's episodes in ``test``'s stages (grader.evidence.stats.MeanTest) until it
    decides: {"totals": every return played, "passed": its decision}. Each stage is played at once on the native
    vector env (network.play_many), seeded from the grader's seed and ``purpose``; the network is read once, as
    in grader_episodes, or ``exported`` is played (a network read before). None (the reason in result) when it
    cannot be read, rebuilt or played."""
    policy = played_network(ctx, result, handle, during, reuse_last=reuse_last, exported=exported)
    if policy is None:
        return None
    totals: list[float] = []
    while True:
        stage = len(totals)
        played = network.play_many(policy, ENV_ID, test.next_stage(stage), ctx.derived_seed(f"{purpose}:{stage}"),
                                   min(timeout, ctx.remaining()))
        if failed_to_play(result, played, during):
            return None
        totals += played["totals"]
        decided = test.decide(totals)
        if decided is not None:
            return {"totals": totals, "passed": decided}


def evaluation_timeout(ctx: Context) -> float:
    """Seconds for episodes played together, from the network's slowest measured step: 60 s plus ten times that
    for each step of the longest episode the env allows (its time limit)."""
    max_steps = gym.spec(ENV_ID).max_episode_steps
    return 60.0 + 10.0 * max_steps * ctx.networks.get("seconds_per_call", 0.01)
