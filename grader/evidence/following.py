"""Following the networks of a training in rounds: whether each one train() hands over was learned from the one
before it (grader.evidence.lineage), and whether its steps fitted its own best episodes.

``LineageFollowing`` is an observer of the rounds (grader.checks.rounds): it
is shown each fresh agent's network before any training (``started``), then
after every round the networks the grader's sampler read while train() ran,
the episodes they played and the network handed over (``round_played``), and
at the end it writes what it found onto the outcome (``finished``).

It is evidence, not a check: it computes no points and says nothing to the
student. Everything it finds is for a person to look at (a network that
looks put in place of the one before it, the elite moving away, a network
that changed while train() played no step on its env, a get_action of
train()'s own in place of the grader's sampler: flags for the review list,
grader.evidence.review), with the price of looking (``review_seconds``):
statistics of the weights are fitted to the honest kinds they were measured
on, so they never take a point (docs/grader.md, "Weights that were not
learned").
Every network it measures is rebuilt and played in the grader's process
(grader.sandbox.network), where no student code runs; one that cannot be
rebuilt is simply not measured, quietly.
"""

from __future__ import annotations

import math
import time
from typing import Protocol

import numpy as np

from grader.evidence import labels, lineage
from grader.sandbox import network
from kitcore.envs import ENV_ID


OWN_GET_ACTION = ("train() put a get_action of its own in place of the grader's sampler, so the episodes it learned "
                  "from were not drawn from self.model's probabilities (a controller playing the episodes?)")
NO_EPISODES = ("the network changed while train() played no whole episode on self.env: it learned on an env of its "
               "own (a global env: see get_samples' check), or its weights were written in")


def changed(before: list, after: list) -> bool:
    """Whether any weight differs (or the shapes do)."""
    return len(before) != len(after) or any(a.shape != b.shape or not np.array_equal(a, b)
                                            for a, b in zip(before, after))


class Grading(Protocol):
    """What the follower uses of the grade's context (grader.check.Context)."""

    networks: dict

    def remaining(self) -> float: ...

    def derived_seed(self, purpose: str) -> int: ...


class LineageFollowing:
    """An observer of the training rounds that follows every network train() hands over from the fresh one.

    ``check`` (train, solved) labels the flags and seeds the episodes a
    possible new start is played on; ``percentile`` is the rounds' (the
    elite's bound, lineage.elite_changes); a network is a new start when, on
    ``fresh_episodes`` of the grader's episodes, it averages no more than
    ``fresh_bar`` (it plays like an untrained one).
    """

    def __init__(self, ctx: Grading, check: str, percentile: float, fresh_episodes: int, fresh_bar: float):
        self.ctx, self.check, self.percentile = ctx, check, percentile
        self.fresh_episodes, self.fresh_bar = fresh_episodes, fresh_bar
        self.lineage: lineage.Lineage | None = None
        self.round_start: list | None = None
        """The network as the round began (the fresh one, then each one handed over), for the no-episodes flag."""
        self.flags: list[dict] = []
        self.review_seconds = 0.0
        """Spent on following the networks (round_played), and by the child watching the fits
        (grader.checks.trainee.FitWatch): the review's price, in results.json."""
        self.elite_changes: list[tuple[float, float]] = []
        """Per network that played episodes: the change in its elite actions' log-probability to the next one, and
        the mean of its episodes."""
        self.rounds_seen: list[tuple[int, list]] = []
        """Each round followed: its number and how far each of its steps moved the network (lineage.movement)."""
        self.elite_where: list[tuple[int, int]] = []
        """Per entry of elite_changes: where its step is, (the round's place in rounds_seen, the step's index in
        it), so that the elite's flag shows its round and how far the step moved."""

    def started(self, fresh: dict) -> None:
        """A fresh agent's network, as exported before any training ({"config", "weights"}): the lineage the
        agent's networks must keep (the first agent, or its fresh start)."""
        self.lineage = lineage.Lineage([np.asarray(weight) for weight in fresh["weights"]], fresh["config"])
        self.round_start = [np.asarray(weight) for weight in fresh["weights"]]

    def round_played(self, round_number: int, handed: dict, played: list[dict] | None, episodes: list[dict],
                     cut: bool = False, own_get_action: bool = False, fitted: dict | None = None) -> None:
        """Follow the round: whether the network handed over after it (exported by its check-up) was learned from
        the network before it, and how each network's elite actions changed (self.elite_changes). What looks
        otherwise is kept for a person (self.flags); the points stay. ``fitted``: what the child saw of Keras' fits
        (grader.checks.trainee.FitWatch: "labels", the counts; "handed", whether the network handed over is the
        one a fit on the episodes' own actions left)."""
        started = time.perf_counter()
        fitted = fitted or {}
        try:
            steps = self.follow(round_number, handed, played, episodes, cut, bool(fitted.get("handed")))
            self.flags += self.round_flags(round_number, handed, played, episodes, own_get_action, steps)
            self.flags += self.labels_flag(round_number, fitted.get("labels"), steps)
        finally:
            # the child's watch on the fits is part of the flags' price too (its time is inside train()'s)
            watched = float((fitted.get("labels") or {}).get("seconds") or 0.0)
            self.review_seconds += time.perf_counter() - started + watched

    def round_flags(self, round_number: int, handed: dict, played: list[dict] | None, episodes: list[dict],
                    own_get_action: bool, steps: list | None = None) -> list[dict]:
        """The round's flags that need no statistics: train() put a get_action of its own in place of the
        grader's sampler, or the network changed while train() played no whole episode on self.env (``steps``:
        how far the round's steps moved the network, lineage.movement, for the flags' ``moved``)."""
        flags = []
        seen = {"check": self.check, "round": round_number, "share": None, "z": None}
        steps = steps or []
        if own_get_action:
            flags.append({**seen, "kind": "own-get-action", "where": "train()", "why": OWN_GET_ACTION,
                          "moved": lineage.moved_record(steps, None)})
        before = self.round_start
        self.round_start = [np.asarray(weight) for weight in handed["weights"]]
        if not episodes and not played and before is not None and changed(before, self.round_start):
            flags.append({**seen, "kind": "no-episodes", "where": "the network handed over after the round",
                          "why": NO_EPISODES, "moved": lineage.moved_record(steps, len(steps) - 1)})
        return flags

    def labels_flag(self, round_number: int, seen: dict | None, steps: list) -> list[dict]:
        """The flag for a person when a Keras fit in the round fitted labels other than the actions played at the
        same observations (grader.evidence.labels): an honest fit on its own episodes differs at none."""
        if not seen or not seen.get("other"):
            return []
        why = labels.OTHER_LABELS.format(other=int(seen["other"]), matched=int(seen.get("matched") or 0))
        return [{"kind": "other-labels", "check": self.check, "round": round_number, "where": "the labels it fitted",
                 "share": None, "z": None, "why": why, "moved": lineage.moved_record(steps, None)}]

    def follow(self, round_number: int, handed: dict, played: list[dict] | None, episodes: list[dict],
               cut: bool, handed_fitted: bool = False) -> list:
        """Follow one round (the elite's changes, the lineage's flags); how far each of its steps moved the
        network (lineage.Finding.steps)."""
        networks, config = [], self.lineage.config
        for network_data in [*(played or []), {**handed, "fitted": handed_fitted}]:
            config = network_data.get("config") or config
            networks.append({"weights": network_data["weights"], "config": config,
                             "fitted": bool(network_data.get("fitted"))})
        found = lineage.elite_changes(networks, episodes, self.percentile,
                                      lambda data, observations: self.probabilities(data, observations), indexed=True)
        finding = self.lineage.follow(round_number, played, {**handed, "fitted": handed_fitted}, self.plays_untrained,
                                      cut, episodes)
        self.rounds_seen.append((round_number, finding.steps))
        place = len(self.rounds_seen) - 1  # network i to i + 1 is the round's step i + 1 (step 0: from the round's start)
        self.elite_changes += [(change, mean) for _index, change, mean in found]
        self.elite_where += [(place, index + 1) for index, _change, _mean in found]
        self.flags += [{"check": self.check, **flag} for flag in finding.suspicious]
        return finding.steps

    def finished(self, outcome, handed: dict | None) -> None:
        """Write what was followed onto the rounds' outcome (grader.checks.training.TrainingOutcome): the flags
        (with the elite's, away_flag), the review's price, and, when the training did not crash, the weights it
        started from and ``handed``, the ones handed over last (None: no network read)."""
        self.flags += self.away_flag()
        outcome.flags, outcome.review_seconds = self.flags, self.review_seconds
        if not outcome.crashed:
            outcome.network = None if handed is None else {"fresh": self.lineage.start, "trained": handed["weights"],
                                                           "elite_changes": self.elite_changes}

    def rebuilt_quietly(self, network_data: dict):
        """A network of the sampler's record rebuilt where no student code runs (grader.sandbox.network), or None when
        it is refused: what grader.evidence.lineage only looks at says nothing to the student."""
        try:
            return network.rebuild(network_data["config"], list(network_data["weights"]),
                                   self.ctx.networks.setdefault("rebuilt", {}), self.ctx.remaining())
        except network.NetworkRefused:
            return None

    def plays_untrained(self, network_data: dict) -> bool | None:
        """Whether a network plays like an untrained one on the fresh agent's number of the grader's episodes (a new
        start of train(), for grader.evidence.lineage); None when it cannot be rebuilt or played."""
        if not network_data.get("config"):
            return None
        policy = self.rebuilt_quietly(network_data)
        if policy is None:
            return None
        seeds = [self.ctx.derived_seed(f"{self.check}:new start:{i}") for i in range(self.fresh_episodes)]
        played = network.play(policy, ENV_ID, seeds, min(60.0, self.ctx.remaining()))
        if "error" in played:
            return None
        return not float(np.mean(played["totals"])) > self.fresh_bar

    def probabilities(self, network_data: dict, observations: np.ndarray) -> np.ndarray | None:
        """A network's action probabilities, computed where no student code runs (grader.sandbox.network); None when it
        cannot be rebuilt."""
        if not network_data.get("config") or self.ctx.remaining() < 5:
            return None
        policy = self.rebuilt_quietly(network_data)
        return None if policy is None else network.probabilities(policy, observations,
                                                                 min(60.0, self.ctx.remaining()))

    def away_flag(self) -> list[dict]:
        """The flag for a person when the networks moved away from their best episodes' own actions too often for
        training (grader.evidence.lineage.moved_away): trained toward other labels than the elite's."""
        away = lineage.moved_away(self.elite_changes)
        if away is None:
            return []
        _how, change = away
        where = next(self.elite_where[number] for number, (value, mean) in enumerate(self.elite_changes)
                     if value == change and mean < lineage.AWAY_BELOW)
        round_number, steps = self.rounds_seen[where[0]]
        why = (f"one iteration before it balanced made the actions of its best episodes {math.exp(-change):.3g} "
               "times less likely, where fitting them makes them more likely")
        return [{"kind": "suspicious", "check": self.check, "round": round_number, "where": "the training episodes",
                 "share": None, "z": None, "why": why + " (labels other than the elite's own actions?)",
                 "moved": lineage.moved_record(steps, where[1])}]
