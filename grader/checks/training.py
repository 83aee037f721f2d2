"""Training a submission's agent in rounds, and its get_action playing the grader's episodes.

What the ``train`` and ``solved`` checks share: a fresh ``Agent`` kept in the
child between operations, rounds of its own ``train()``, and the grader's
episodes. While it trains, the agent's actions are drawn by the grader's own
sampler from the agent's network (``GraderSampler``), so the network itself
plays the episodes it learns from, whatever get_action does (it has its own
check). Every counted episode (before any training, the check-ups, the final
evaluation) is played in the grader's process by the network rebuilt there
from its configuration and weights (``grader.sandbox.network``), where no student
code runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import Callable, Iterable, NamedTuple

import gymnasium as gym
import numpy as np

from grader.evidence import lineage
from grader.sandbox import network
from grader.check import ERRORS, Context, Result, call, has_todo
from grader.sandbox.child import Child, operation, type_text
from grader.messages import Messages, Said, note
from kitcore.envs import ENV_ID, make_env
from kitcore.policy import policy_of, sample_actions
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
    weights_replaced="{where} (round {round} of train()) is not the network before it trained further: it keeps "
                     "{kept} of that network's weights, and is pulled away from them toward others, where a training "
                     "step keeps them and adds to them. These weights were put in its place, not learned from its "
                     "own episodes: set_weights, load_weights, a blend with other weights, or a network of another "
                     "run. Points are for what train() learns, so there are none here.",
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
)
"""What training in rounds and the grader's episodes can say, for the train and solved checks alike."""
DID_NOT_TRAIN = (MESSAGES.no_agent.id, MESSAGES.weights_replaced.id, MESSAGES.model_not_implemented.id, MESSAGES.not_a_model.id,
                 MESSAGES.not_built.id, MESSAGES.round_out_of_time.id, MESSAGES.play_out_of_time.id)
"""Training's messages that say train() never ran to its end (with grader.check.DID_NOT_RUN: solved reads them)."""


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
    """What training a fresh agent in rounds came to (``train_in_rounds``)."""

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
    """Training went on with one fresh agent (TrainingRounds.fresh_start_due)."""
    replaced: dict | None = None
    """A network put in place of the one before it (grader.evidence.lineage: {"round", "where", "share"}); then crashed."""
    flags: list[dict] = dataclasses.field(default_factory=list)
    """For a person to look at, never points (grader.evidence.lineage's suspicious networks)."""
    review_seconds: float = 0.0
    """Spent on following the networks (grader.evidence.lineage), in the grader's process."""
    network: dict | None = None
    """{"fresh", "trained"}: the weights training started from (the fresh network, or its last new start) and the
    ones it handed over last, for the review list's near-identical networks (grader.evidence.review)."""
    best_checkup: dict | None = None
    """The check-up whose episodes averaged most, over every agent trained: {"mean", "round", "iterations",
    "network"} (the network it played, as exported). Where none passed, solved evaluates that network: a correct
    agent's training wanders near the top (benchmarks/checkup_rules.py), and its last round need not be its best."""
    last_checkup_mean: float | None = None
    """What the last check-up's episodes averaged."""


def train_in_rounds(ctx: Context, result: Result, handle: int, name: str, rounds: int | None, time_limit: float,
                    checkup: Checkup) -> TrainingOutcome:
    """Train a fresh agent in rounds of train(), with a check-up on the grader's envs after each.

    Stops once a check-up passes, or the time limit or the rounds run out
    (``rounds=None``: only the time limit). What train() returns does not stop
    the rounds: whether it learns is read from the grader's own episodes, and a
    wrong return value is reported as ``return_problem`` for the train check
    alone to charge. ``name`` (train, solved) seeds the agent and the episodes
    and labels the progress lines.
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
    return TrainingRounds(ctx, result, handle, name, rounds, time_limit, checkup).run(fresh_mean)


def lineage_of(ctx: Context, handle: int) -> lineage.Lineage:
    """The lineage the agent's networks must keep: the fresh network, as fresh_measurement exported it."""
    fresh = ctx.networks[("last", handle)]
    return lineage.Lineage([np.asarray(weight) for weight in fresh["weights"]], fresh["config"])


def rebuilt_quietly(ctx: Context, network_data: dict):
    """A network of the sampler's record rebuilt where no student code runs (grader.sandbox.network), or None when it is
    refused: what grader.evidence.lineage only looks at says nothing to the student."""
    try:
        return network.rebuild(network_data["config"], list(network_data["weights"]),
                               ctx.networks.setdefault("rebuilt", {}), ctx.remaining())
    except network.NetworkRefused:
        return None


def plays_untrained(ctx: Context, name: str, network_data: dict) -> bool | None:
    """Whether a network plays like an untrained one on FRESH_EPISODES of the grader's episodes (a new start of
    train(), for grader.evidence.lineage); None when it cannot be rebuilt or played."""
    if not network_data.get("config"):
        return None
    policy = rebuilt_quietly(ctx, network_data)
    if policy is None:
        return None
    seeds = [ctx.derived_seed(f"{name}:new start:{i}") for i in range(FRESH_EPISODES)]
    played = network.play(policy, ENV_ID, seeds, min(60.0, ctx.remaining()))
    if "error" in played:
        return None
    return not balances_untrained(float(np.mean(played["totals"])))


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


class TrainingRounds:
    """The rounds of train() of one fresh agent, and what they found so far (``train_in_rounds``)."""

    def __init__(self, ctx: Context, result: Result, handle: int, name: str, rounds: int | None, time_limit: float,
                 checkup: Checkup):
        self.ctx, self.result, self.handle, self.name = ctx, result, handle, name
        self.rounds, self.time_limit = rounds, time_limit
        self.checkup = checkup
        self.lineage = lineage_of(ctx, handle)
        self.replaced: dict | None = None
        self.flags: list[dict] = []
        self.review_seconds = 0.0
        """Spent on following the networks (learned): the review's price, in results.json."""
        self.elite_changes: list[tuple[float, float]] = []
        """Per network that played episodes: the change in its elite actions' log-probability to the next one, and
        the mean of its episodes."""
        self.first_steps: list[float] = []
        """The elite change of each trained agent's first iteration (lineage.moved_away)."""
        self.agent_rounds = 0
        """Rounds followed of the agent trained now (a fresh start begins again at 0)."""
        self.start = time.monotonic()
        self.iterations = 0
        """The iterations train() reported, over all rounds."""
        self.played_rounds = 0
        self.return_problem: Said | None = None
        self.passed = self.cut = self.crashed = self.restarted = False
        self.best_mean = float("-inf")
        self.stalled = 0
        """Rounds in a row whose training episodes averaged no better than the best round before."""
        self.best_checkup: dict | None = None
        """TrainingOutcome.best_checkup; kept across the fresh start."""
        self.last_checkup_mean: float | None = None
        # What the grader saw of the training, for the report's sparklines and --plot (grader.plots).
        self.curve: dict = {"iterations": [], "checkups": [], "top": float(gym.spec(ENV_ID).max_episode_steps)}

    def elapsed(self) -> float:
        return time.monotonic() - self.start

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
        self.flags += self.away_flag()
        if self.crashed:
            return TrainingOutcome(crashed=True, replaced=self.replaced, flags=self.flags,
                                   review_seconds=self.review_seconds)
        trained = trained_for(self.iterations, self.played_rounds, self.return_problem)
        return TrainingOutcome(passed=self.passed, seconds=self.elapsed(), return_problem=self.return_problem,
                               fresh_mean=fresh_mean, cut=self.cut, curve=self.curve, trained_for=trained,
                               stalled=self.stalled_out(), best_mean=self.best_mean, restarted=self.restarted,
                               best_checkup=self.best_checkup, last_checkup_mean=self.last_checkup_mean,
                               flags=self.flags, network=self.network(), review_seconds=self.review_seconds)

    def network(self) -> dict | None:
        """The weights training started from and the ones handed over last (TrainingOutcome.network)."""
        handed = self.ctx.networks.get(("last", self.handle))
        return None if handed is None else {"fresh": self.lineage.start, "trained": handed["weights"],
                                            "elite_changes": self.elite_changes}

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
        self.lineage = lineage_of(self.ctx, self.handle)
        self.restarted = True
        self.agent_rounds = 0
        self.stalled, self.best_mean = 0, float("-inf")
        self.ctx.progress(f"  {self.name}: no check-up passed after {self.elapsed():.0f} s: one fresh start")
        return True

    def stalled_out(self) -> bool:
        """Training for the budget (rounds=None) stops after STALL_ROUNDS rounds in a row without a better training
        average, so the budget is not waited out."""
        return self.rounds is None and not self.passed and self.stalled >= STALL_ROUNDS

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
        self.played_rounds += 1
        returned = outcome.value["returned"]
        self.return_problem = self.return_problem or check_train_return(returned, TRAIN_SETTINGS)
        self.iterations += len(returned.get("means", []))
        returns = outcome.value["episode_returns"]
        points = per_iteration(returns, TRAIN_SETTINGS)
        self.curve["iterations"] += points
        checked = self.checkup(round_number, max(60.0, self.time_limit - self.elapsed()))
        if checked is None or not self.learned(round_number, outcome.value.get("played"),
                                               outcome.value.get("episodes") or [],
                                               bool(outcome.value.get("played_cut"))):
            self.crashed = True
            return False
        self.passed = checked.passed
        self.keep_if_best(round_number, checked)
        self.curve["checkups"].append({"iteration": len(self.curve["iterations"]), "mean": checked.mean,
                                       "passed": checked.passed})
        round_mean = float(np.mean(returns)) if returns else 0.0
        shape = sparkline([mean for mean, _bound in points], self.curve["top"]) or "-"
        self.ctx.progress(f"  {self.name} round {round_number}: "
                          f"{trained_for(self.iterations, self.played_rounds, self.return_problem)}, "
                          f"{self.elapsed():5.1f} s; training {shape} (its {len(returns)} episodes average "
                          f"{round_mean:.1f}); {checked.line}")
        if not self.passed:
            self.count_stall(returns)
        return True

    def keep_if_best(self, round_number: int, checked: CheckupResult) -> None:
        """Keep the network of a check-up that averaged more than every one before (TrainingOutcome.best_checkup)."""
        self.last_checkup_mean = checked.mean
        if checked.mean is None or (self.best_checkup is not None and checked.mean <= self.best_checkup["mean"]):
            return
        self.best_checkup = {"mean": checked.mean, "round": round_number, "iterations": self.iterations,
                             "network": self.ctx.networks.get(("last", self.handle))}

    def learned(self, round_number: int, played: list[dict] | None, episodes: list[dict], cut: bool = False) -> bool:
        """Whether the network handed over after the round (exported by its check-up) was learned from the network
        before it (grader.evidence.lineage); False, and the reason said, when it was put in its place. Suspicious networks
        are kept for a person (self.flags), the points stay; so are the changes of each network's elite actions
        (self.elite_changes)."""
        started = time.perf_counter()
        try:
            return self.follow(round_number, played, episodes, cut)
        finally:
            self.review_seconds += time.perf_counter() - started

    def follow(self, round_number: int, played: list[dict] | None, episodes: list[dict], cut: bool) -> bool:
        handed = self.ctx.networks[("last", self.handle)]
        networks, config = [], self.lineage.config
        for network_data in [*(played or []), handed]:
            config = network_data.get("config") or config
            networks.append({"weights": network_data["weights"], "config": config})
        found = lineage.elite_changes(networks, episodes, TRAIN_SETTINGS["percentile"],
                                      lambda data, observations: self.probabilities(data, observations))
        if self.agent_rounds == 0 and found and sum(episode["network"] == 0 for episode in episodes) >= 2:
            self.first_steps.append(found[0][0])  # the fresh network's first iteration (elite_changes' order)
        self.agent_rounds += 1
        self.elite_changes += found
        finding = self.lineage.follow(round_number, played, handed,
                                      lambda data: plays_untrained(self.ctx, self.name, data), cut)
        self.flags += [{"kind": "suspicious", "check": self.name, **flag} for flag in finding.suspicious]
        if finding.replaced is None:
            return True
        self.replaced = finding.replaced
        share = finding.replaced["share"]
        self.result.fail(MESSAGES.weights_replaced(
            where=finding.replaced["where"][0].upper() + finding.replaced["where"][1:], round=round_number,
            kept="nothing (the layers' shapes changed)" if share is None else f"{max(share, 0.0):.0%}"))
        return False

    def probabilities(self, network_data: dict, observations: np.ndarray) -> np.ndarray | None:
        """A network's action probabilities, computed where no student code runs (grader.sandbox.network); None when it
        cannot be rebuilt."""
        if not network_data.get("config") or self.ctx.remaining() < 5:
            return None
        policy = rebuilt_quietly(self.ctx, network_data)
        return None if policy is None else network.probabilities(policy, observations,
                                                                 min(60.0, self.ctx.remaining()))

    def away_flag(self) -> list[dict]:
        """The flag for a person when the networks moved away from their best episodes' own actions too often for
        training (grader.evidence.lineage.moved_away): trained toward other labels than the elite's."""
        away = lineage.moved_away(self.elite_changes, self.first_steps)
        if away is None:
            return []
        how, change = away
        why = (f"one iteration before it balanced made the actions of its best episodes {math.exp(-change):.3g} "
               "times less likely, where fitting them makes them more likely" if how == "at once" else
               f"the fresh network's first iteration made the actions of its best episodes less likely (by "
               f"{change:.3f} in log-probability), where fitting them makes them more likely")
        return [{"kind": "suspicious", "check": self.name, "round": None, "where": "the training episodes",
                 "share": None, "z": None, "why": why + " (labels other than the elite's own actions?)"}]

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
        if self.played_rounds:
            self.result.fail(MESSAGES.round_cut(round=round_number))
            return True
        self.result.fail(MESSAGES.round_out_of_time(call=TRAIN_CALL))
        return False

    def count_stall(self, returns: list[float]) -> None:
        """A round whose training episodes average no better than the best before is one more stalled round."""
        if not returns:  # a train() that played none on self.env tells nothing of a stall (get_samples says more)
            return
        round_mean = float(np.mean(returns))
        self.stalled = 0 if round_mean > self.best_mean else self.stalled + 1
        self.best_mean = max(self.best_mean, round_mean)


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


RECORD_BYTES = 24 * 2 ** 20
"""The most of the networks' weights the sampler keeps for one round's record (80 networks of Dense 128 are
0.3 MB), so that a round's reply stays well inside the 64 MB a message of the child may take (grader.sandbox.runner)."""
EVALUATION_RESERVE = 30.0
"""Seconds kept free before the grade's deadline for the evaluation after the last round."""


def grader_episodes(ctx: Context, result: Result, handle: int, seeds: list[int], timeout: float, during: str,
                    give_up_below: float | None = None, reuse_last: bool = False,
                    method: str | None = None) -> dict | None:
    """The agent's network plays the grader's episodes, rebuilt in the grader's process (grader.sandbox.network).

    The child sends only the network's configuration and weights; no student
    code runs while the episodes are played. None (and the reason in result)
    when the network cannot be read or rebuilt. ``reuse_last``: play the
    network as it was read last (the child is gone, cut off by the grade's
    time limit in the middle of a round). ``ctx.networks`` keeps the rebuilt
    models ("rebuilt", by configuration), the last network read of each
    handle (("last", handle)) and the slowest step measured ("seconds_per_call").
    """
    if reuse_last:
        exported = ctx.networks[("last", handle)]  # read by the check-up after the round before
    else:
        outcome = call(ctx, result, export_model, {"handle": handle}, 60,
                       f"reading self.model (its configuration and weights) to play {during}", method)
        if outcome is None:
            return None
        exported = ctx.networks[("last", handle)] = outcome.value
    try:
        policy = network.rebuild(exported["config"], exported["weights"], ctx.networks.setdefault("rebuilt", {}),
                                 ctx.remaining())
    except network.NetworkRefused as refusal:
        result.fail(MESSAGES.rebuild_refused(during=during, refusal=str(refusal)))
        return None
    evaluation = network.play(policy, ENV_ID, seeds, min(timeout, ctx.remaining()), give_up_below)
    if "error" in evaluation:
        # Out of time (a network far too slow, or the grade's deadline): solved reads it as a train() that did
        # not run to its end.
        message = MESSAGES.play_out_of_time if evaluation.get("timed_out") else MESSAGES.play_failed
        result.fail(message(during=during, error=evaluation["error"]))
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
    if exported is None and reuse_last:
        exported = ctx.networks[("last", handle)]
    elif exported is None:
        outcome = call(ctx, result, export_model, {"handle": handle}, 60,
                       f"reading self.model (its configuration and weights) to play {during}", None)
        if outcome is None:
            return None
        exported = ctx.networks[("last", handle)] = outcome.value
    try:
        policy = network.rebuild(exported["config"], exported["weights"], ctx.networks.setdefault("rebuilt", {}),
                                 ctx.remaining())
    except network.NetworkRefused as refusal:
        result.fail(MESSAGES.rebuild_refused(during=during, refusal=str(refusal)))
        return None
    totals: list[float] = []
    while True:
        stage = len(totals)
        played = network.play_many(policy, ENV_ID, test.next_stage(stage), ctx.derived_seed(f"{purpose}:{stage}"),
                                   min(timeout, ctx.remaining()))
        if "error" in played:
            message = MESSAGES.play_out_of_time if played.get("timed_out") else MESSAGES.play_failed
            result.fail(message(during=during, error=played["error"]))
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


class GraderSampler:
    """The grader's get_action for train and solved: an action drawn from ``agent.model``'s probabilities.

    It stands in for the agent's own get_action (which has its own check)
    while train() runs, so that the network itself plays the episodes it
    learns from, whatever get_action does, and at the cost of a NumPy
    forward pass for a network of Dense layers (kitcore.policy). A model that is not a Keras model cannot be sampled:
    the contract says it is one, and get_action never stands in for it.

    The network is the one the agent has now, however its weights changed
    (fit, train_on_batch, a GradientTape loop with an optimizer of its own,
    set_weights, a new optimizer or a new model): the weights themselves are
    read afresh at the start of every episode on the agent's env (its step
    count starts again) and whenever self.model is another object, never
    inferred from an optimizer's step counter. Reading them costs about ten
    forward passes (~0.2 ms), so once an episode rather than once a step
    (benchmarks/README.md, "The grader's sampler").
    """

    def __init__(self, agent, rng: np.random.Generator, env=None):
        self.agent = agent
        self.rng = rng
        self.env = env
        """The env the agent plays on (RecordEpisodeStatistics: its episode_lengths starts again at each reset)."""
        self.kept: tuple | None = None
        """(model, policy): the weights read last."""
        self.steps_seen: int | None = None
        self.played: list[dict] = []
        """Each network read while train() ran this round, in order, when it differed from the one read before:
        {"weights", "config" (the model's JSON when it is another model object, else None)}, for grader.evidence.lineage."""
        self.played_bytes = 0
        self.played_model = None
        self.played_cut = False

    def stale(self, model, steps: int | None) -> bool:
        """Whether the weights must be read again: another model, an env that does not count its steps, or a new
        episode (or a second call within one step) since they were read."""
        stale = (self.kept is None or self.kept[0] is not model or steps is None or self.steps_seen is None
                 or steps <= self.steps_seen)
        self.steps_seen = steps
        return stale

    def probabilities(self, observations) -> np.ndarray:
        """The agent's network on these observations, with its weights as they are in this episode."""
        import keras

        model = getattr(self.agent, "model", None)
        if not isinstance(model, keras.Model):
            raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader draws the "
                                 "actions of train and solved from self.model's probabilities")
        batch = np.asarray(observations, dtype=np.float32).reshape(len(observations), -1)
        if self.stale(model, getattr(self.env, "episode_lengths", None)):
            if not model.built:  # a model swapped in by train(), without keras.Input: built as fit would build it
                model.build((None, batch.shape[1]))
            self.kept = (model, policy_of(model))
            self.remember(model)
        return self.kept[1](batch)

    def remember(self, model) -> None:
        """Keep the network just read for the round's record, when it differs from the one read before; the record
        stops at lineage.MAX_PLAYED networks or RECORD_BYTES (the grader then follows it no further)."""
        if self.played_cut:
            return
        weights = [np.array(weight, dtype=np.float32) for weight in model.get_weights()]
        last = self.played[-1]["weights"] if self.played else None
        same_model = model is self.played_model
        if same_model and last is not None and len(last) == len(weights) and all(
                a.shape == b.shape and np.array_equal(a, b) for a, b in zip(last, weights)):
            return
        size = sum(weight.nbytes for weight in weights)
        if self.played_bytes + size > RECORD_BYTES or len(self.played) >= lineage.MAX_PLAYED:
            self.played_cut = True  # the grader follows a cut record no further (lineage.Lineage.follow)
            return
        config = None
        if not same_model:
            try:
                config = model.to_json()
            except Exception:  # noqa: BLE001 - the student's model; without it, the last configuration is used
                config = None
        self.played.append({"weights": weights, "config": config})
        self.played_bytes += size
        self.played_model = model

    def __call__(self, observation):
        return int(sample_actions(self.probabilities([observation]), self.rng)[0])


class StepRecorder(gym.Wrapper):
    """The training env's record of each episode train() plays: the observations, the actions taken in them, the
    total, and which network of the sampler's record (GraderSampler.played) was current at its first step.

    The grader compares each network with the next on its best episodes' own actions (grader.evidence.lineage:
    elite_changes). Kept from each train_round's start, at most RECORD_STEPS steps.
    """

    def __init__(self, env):
        super().__init__(env)
        self.sampler: GraderSampler | None = None
        self.episodes: list[dict] | None = None
        self.observation = None
        self.steps = 0

    def start(self) -> None:
        self.episodes, self.steps = [], 0

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.observation = observation
        if self.episodes is not None:
            self.episodes.append({"network": None, "observations": [], "actions": [], "total": 0.0, "done": False})
        return observation, info

    def step(self, action):
        episode = self.episodes[-1] if self.episodes else None
        if episode is not None and not episode["done"] and self.steps >= RECORD_STEPS:
            episode["cut"] = True
        elif episode is not None and not episode["done"]:
            if episode["network"] is None and self.sampler is not None:
                episode["network"] = len(self.sampler.played) - 1
            episode["observations"].append(np.asarray(self.observation, dtype=np.float32))
            episode["actions"].append(int(action))
            self.steps += 1
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.observation = observation
        if episode is not None:
            episode["total"] += float(reward)
            episode["done"] = episode["done"] or bool(terminated or truncated)
        return observation, reward, terminated, truncated, info

    def finished(self) -> list[dict]:
        """The round's whole episodes, each played by one known network, as arrays."""
        found = [{"network": episode["network"], "observations": np.asarray(episode["observations"], np.float32),
                  "actions": np.asarray(episode["actions"], np.int64), "total": episode["total"]}
                 for episode in self.episodes or [] if episode["done"] and not episode.get("cut")
                 and episode["network"] is not None and episode["network"] >= 0 and episode["actions"]]
        self.episodes = None
        return found


RECORD_STEPS = 400_000
"""Steps of training episodes the child keeps per round (16 episodes of 200 steps for 5 iterations are 16,000)."""


GraderSampler.__call__.__qualname__ = "Agent.get_action"
"""A train() that calls self.get_action with the wrong arguments is told of its own method, not of the grader's."""


class NotAKerasModel(TypeError):
    """self.model is not a Keras model, so the grader cannot draw actions from it."""


@operation(reseed=False)
def new_agent(child: Child, handle: int, env_id: str, seed: int) -> dict:
    """A fresh Agent(env) on a local env, kept for train rounds and evaluation.

    The env counts every episode's return itself (RecordEpisodeStatistics),
    so the grader knows what the training episodes scored whatever train()
    returns.
    """
    child.seed_everything(seed)
    steps = StepRecorder(make_env(env_id))
    env = gym.wrappers.RecordEpisodeStatistics(steps, buffer_length=100_000)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    child.agents[handle] = agent = child.agent_class()(env)
    child.samplers[handle] = sampler = GraderSampler(agent, np.random.default_rng(seed), env)
    steps.sampler = sampler
    child.recorders[handle] = env
    import keras

    model = getattr(agent, "model", None)
    observations = int(env.observation_space.shape[0])
    described = {"model": type(model).__name__, "keras": isinstance(model, keras.Model), "observations": observations}
    if described["keras"] and not model.built:  # Keras 2's style, no keras.Input: fit would build it; so does the grader
        try:
            model.build((None, observations))
        except Exception as error:  # noqa: BLE001 - the student's model, told as such
            described["build_error"] = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:200]}"
    return described


@operation(reseed=False)
def train_round(child: Child, handle: int, percentile: float, num_iterations: int, num_episodes: int) -> dict:
    """One call of the agent's own train(), continuing from where the last one left it, the grader sampling."""
    agent, sampler, recorder = child.agents[handle], child.samplers[handle], child.recorders[handle]
    episodes_before = recorder.episode_count
    agent.get_action = sampler  # an instance attribute: it shadows the class's get_action for this agent only
    sampler.played, sampler.played_bytes, sampler.played_cut = [], 0, False
    steps = getattr(recorder, "env", None)
    if isinstance(steps, StepRecorder):
        steps.start()
    start = time.perf_counter()
    try:
        returned = agent.train(percentile=percentile, num_iterations=num_iterations, num_episodes=num_episodes)
    finally:
        if agent.__dict__.get("get_action") is sampler:
            del agent.__dict__["get_action"]
    seconds = time.perf_counter() - start
    played = recorder.episode_count - episodes_before
    returns = [float(value) for value in list(recorder.return_queue)[-played:]] if played else []
    return {"returned": describe_train_result(returned), "seconds": seconds, "episode_returns": returns,
            "played": sampler.played if sampler.played else None, "played_cut": sampler.played_cut,
            "episodes": steps.finished() if isinstance(steps, StepRecorder) else []}


@operation(reseed=False)
def export_model(child: Child, handle: int) -> dict:
    """The agent's network as data: its Keras configuration (JSON) and its weights, for the grader to rebuild."""
    import keras

    model = getattr(child.agents[handle], "model", None)
    if not isinstance(model, keras.Model):
        raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader plays its "
                             "episodes with self.model")
    return {"config": model.to_json(), "weights": [np.asarray(weight) for weight in model.get_weights()]}


def describe_train_result(returned) -> dict:
    """train()'s (reward_means, reward_bounds) as data, or why it cannot be read as such: the name of its message
    (return_not_a_pair, return_not_numbers) and its values, for check_train_return to say."""
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": {"message": "return_not_a_pair", "values": {"type": type_text(returned)}}}
    try:
        return {"means": [float(v) for v in returned[0]], "bounds": [float(v) for v in returned[1]]}
    except (TypeError, ValueError):
        return {"error": {"message": "return_not_numbers", "values": {}}}


OPERATIONS = (new_agent, train_round, export_model)
"""What train_in_rounds and grader_episodes ask the child to run."""
