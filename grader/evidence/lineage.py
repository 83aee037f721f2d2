"""Whether the networks train() hands over were learned from the network before them, or put in its place.

Everything the child reports can be forged by code that runs in it, so the
evidence is networks the grader's process holds and measures: the fresh
network (exported and played before any training), every network the
grader's sampler read while train() ran (``GraderSampler.played``), and the
network exported after each round, the one the grader scores.

Learning keeps the start. Training adds steps to a network's weights, W' = W + Δ, and an optimizer's steps are
nearly orthogonal to the weights they start from: the share of a kernel the next network keeps,
<W', W> / <W, W>, is 1 plus a term of about d / sqrt(entries) either way, d = |W' - W| / |W| the size of the
change. Weights put in place of W (another run's network, hand-designed weights, a blend with one) keep 0 of
it, or less than 1 by much more than that term: the step is not added to W but pulls it toward other weights.
So each kernel's z = (share - 1) · sqrt(entries) / d is about 0 or above for a training step (honest runs lean
positive: a network grows its initial features) and far below 0 for a replacement (-sqrt(entries) / sqrt(1 + r²)
for a network r times W's size). Every pair of networks in a row is checked: the network before the round, each
one the sampler read, the one handed over. A controller added to the network (W + s·C, or beside a huge weight
on a dead unit) keeps W's share but not its size: a kernel that grows more than GROWN times in one step is the
other sign. A very large honest step keeps as little, and grows as much (REINFORCE's five fit epochs at Adam 0.05
grew a kernel 28 times), so a network is flagged only where nothing vouches for the step: the one before it
played fewer than UNVOUCHED_EPISODES episodes and no Keras fit on the episodes' own actions left it
(``replaced_step``); and never when it plays like an untrained network (a restart, a re-initialised layer: it
earned nothing by being put in place). Any layer counts, the output layer's too. Everything here is a
flag for a person, never points. ``python benchmarks/learned_weights.py --replay`` counts each flag on 29 honest
kinds of learner.

What this cannot see, said in docs/grader.md: weights put in place right
after a step an elite or a fit vouches for look like a large honest step;
a controller added in small steps keeps its share and grows no faster than
training; the sampler's record of what it read is the
child's own, so a forged record of networks that each keep the one before
is followed as learning. The review list's source signs (grader.evidence.review) are
for those.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, Sequence

import numpy as np

REPLACED_SHARE = 0.25
"""A kernel that keeps less than this share of the one before it keeps none of it (a network unrelated to it keeps
0 ± its size / sqrt(entries)); honest runs kept a third at least (Adam at 0.05, ten fit epochs, the first
iteration) and an L2-regularised network shrinking under Adam 0.63."""
SHRUNK = 0.5
"""A kernel less than half its size before was shrunk (weight decay, L2 regularisation under Adam), not replaced."""
REPLACED_Z = -10.0
"""A kernel below REPLACED_SHARE whose z is below this was put in place, not trained: a network
of the same size as W replaces a kernel of 512 entries at z about -16, one of twice its size at about -10. Honest
runs' lowest z of such a kernel is printed by benchmarks/learned_weights.py (-5.5 seen: Adam at 0.05, ten fit
epochs, the first iteration)."""
# No flag between "kept" and "replaced" on the weights alone: honest Adam at 0.05 with ten fit epochs reaches a z
# of -5.5 in its first iteration, and a normal fit of 102 such first steps puts a z below -7 at up to 6e-3 of runs
# (benchmarks/learned_weights.py --first-steps), far above the 1e-4 a flag may cost honest students. In judge's
# verdict the output layer decides nothing either: honest training with a large step refits it from scratch (Adam
# at 0.05 for ten fit epochs: z -9.8 at a share of 0.89). The "replaced" flag (replaced_step) reads it too, since a
# controller can be written through the output layer alone: only after a step nothing played vouches for, and at a
# share below REPLACED_SHARE, which that honest refit (0.89) is far above.
GROWN = 8.0
"""A kernel that grows to more than this many times the larger of its size before and a fresh kernel's (Keras'
default Glorot-uniform of its shape) in one step after which nothing vouches for it was written in (replaced_step): a
controller added to the network (W + s·C), or one beside a huge weight on a dead unit, keeps the share of the one
before, but not its size (60 to 254 times in the calibration); the most an honest step that nothing vouches for grew
a kernel is printed under the replay's table (benchmarks/learned_weights.py --replay; benchmarks/README.md)."""
UNVOUCHED_EPISODES = 2
"""A network that played fewer whole episodes than this since it was read has no elite to vouch for the step
after it (replaced_step)."""
MIN_ELITE_EPISODES = 8
"""A network's elite is compared with the next network's (elite_changes) only when it played this many whole
episodes or more: hill climbing's and an evolution strategy's one-episode networks, a restart or a re-initialised
layer then tell nothing of labels (benchmarks/learned_weights.py --replay)."""
MIN_ENTRIES = 32
"""Kernels with fewer entries say too little alone (1/sqrt(32) = 0.18): a network whose kernels are all smaller is
never called replaced, only flagged."""
MAX_PLAYED = 2000
"""Networks the sampler keeps per round (it reads the weights once per episode): a longer record is cut (so is one
past its byte limit, grader.checks.trainee.RECORD_BYTES), and a round with a cut record is flagged, never called
replaced."""


def kernels(weights: Sequence) -> list[np.ndarray]:
    """The 2-D weight arrays of a network (its Dense kernels), in order."""
    return [np.asarray(weight, dtype=np.float64) for weight in weights if np.ndim(weight) == 2]


def paired_kernels(now: Sequence, before: Sequence) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """(before's kernel, now's) in order, or None when there are none or their shapes differ (another
    architecture): what changes and growths both measure."""
    old, new = kernels(before), kernels(now)
    if not old or len(old) != len(new) or any(a.shape != b.shape for a, b in zip(old, new)):
        return None
    return list(zip(old, new))


def changes(now: Sequence, before: Sequence) -> list[tuple[int, float, float, float]] | None:
    """(entries, share, z, size) of each kernel of ``before`` (see change; size = |now| / |before|), or None when the
    shapes differ."""
    pairs = paired_kernels(now, before)
    if pairs is None:
        return None
    found = []
    for a, b in pairs:
        norm = float(np.linalg.norm(a))
        if norm == 0.0:
            changed = bool(np.any(b))
            found.append((a.size, 0.0 if changed else 1.0, -math.inf if changed else math.inf, math.inf))
            continue
        share = float(np.vdot(b, a)) / norm ** 2
        distance = float(np.linalg.norm(b - a)) / norm
        z = math.inf if distance == 0.0 else (share - 1.0) * math.sqrt(a.size) / distance
        found.append((a.size, share, z, float(np.linalg.norm(b)) / norm))
    return found


def change(now: Sequence, before: Sequence) -> tuple[float, float] | None:
    """(share, z) of the kernel of ``before`` that ``now`` keeps least of (the lowest z; only kernels of
    MIN_ENTRIES entries or more, where there are any): share = <now, before> / <before, before>, z = (share - 1) ·
    sqrt(entries) / d, d = |now - before| / |before|. None when the kernels' shapes differ (another architecture)
    or there are none; z is +inf for a kernel that did not change."""
    found = changes(now, before)
    if found is None:
        return None
    deciding = [(share, z) for size, share, z, _r in found if size >= MIN_ENTRIES] or \
        [(share, z) for _size, share, z, _r in found]
    return min(deciding, key=lambda item: item[1])


def judge(now: Sequence, before: Sequence) -> tuple[str, float | None, float | None]:
    """("kept" | "none", share, z): whether ``now`` kept the kernels of ``before`` that decide (at least
    MIN_ENTRIES entries, else all). The network was replaced ("none") when a kernel before its output layer kept
    less than REPLACED_SHARE, at a z below REPLACED_Z and at half its size or more (not shrunk: SHRUNK), or its
    architecture changed (share and z None). The output layer decides nothing. ``share`` and
    ``z`` are those of the kernel that decided, else of the deciding kernel with the lowest z."""
    found = changes(now, before)
    if found is None:
        return "none", None, None
    return verdict_of(found)


def verdict_of(found: Sequence[Sequence]) -> tuple[str, float, float | None]:
    """judge's verdict from the kernels' (entries, share, z, size), as ``changes`` gives them (z None or inf:
    unchanged; a record without the size has it worked out from share and z)."""
    rows = []
    for index, row in enumerate(found):
        size, share, z = row[0], row[1], math.inf if row[2] is None else row[2]
        ratio = row[3] if len(row) > 3 else _size_from(share, z, size)
        rows.append((index, size, share, z, ratio))
    last = len(rows) - 1
    deciding = [row for row in rows if row[1] >= MIN_ENTRIES] or rows
    inner = [row for row in deciding if row[0] != last and row[2] < REPLACED_SHARE and row[4] >= SHRUNK]
    replaced = [row for row in inner if row[3] < REPLACED_Z]
    _index, _size, share, z, _ratio = (replaced or [min(deciding, key=lambda row: row[3])])[0]
    verdict = "none" if replaced else "kept"
    return verdict, share, None if math.isinf(z) else z


def _size_from(share: float, z: float, entries: int) -> float:
    """|now| / |before| from a kernel's share and z: d = (share - 1) sqrt(entries) / z, and |now|² = share² + the
    orthogonal part² = share² + d² - (1 - share)²."""
    if math.isinf(z) or z == 0:
        return 1.0
    distance = (share - 1.0) * math.sqrt(entries) / z
    return math.sqrt(max(share ** 2 + distance ** 2 - (1.0 - share) ** 2, 0.0))


def freshly_built(weights: Sequence) -> bool:
    """Whether a network looks as Keras builds it: every bias (1-D weight) one constant (zeros, or a constant
    initialiser: training never leaves a bias vector all equal), and at least one bias."""
    biases = [np.asarray(weight) for weight in weights if np.ndim(weight) == 1]
    return bool(biases) and all(bias.size == 0 or np.all(bias == bias.flat[0]) for bias in biases)


def unrelated_layers(found: Sequence[Sequence] | None) -> list[int]:
    """The kernels (by index, the output layer's included) of MIN_ENTRIES entries or more that keep less than
    REPLACED_SHARE of the one before them at a z below REPLACED_Z, at any size (shrunk or not)."""
    return [index for index, row in enumerate(found or []) if row[0] >= MIN_ENTRIES and row[1] < REPLACED_SHARE
            and row[2] is not None and row[2] < REPLACED_Z]


def unrelated(found: Sequence[Sequence] | None) -> tuple[float | None, float | None] | None:
    """(share, z) of the first kernel that keeps none of the one before it (``unrelated_layers``: any layer, the
    output layer's included, since a controller can be written through any of them); (None, None) for another
    architecture (``found`` None); None when every kernel keeps the one before it."""
    if found is None:
        return None, None
    hit = unrelated_layers(found)
    return (found[hit[0]][1], found[hit[0]][2]) if hit else None


def fresh_size(shape: Sequence[int]) -> float:
    """The size (Frobenius norm) Keras' default kernel initialiser, Glorot-uniform, gives a kernel of this shape:
    sqrt(entries) · limit / sqrt(3), limit = sqrt(6 / (fan_in + fan_out))."""
    fan_in, fan_out = int(shape[0]), int(np.prod(shape[1:]))
    return math.sqrt(fan_in * fan_out) * math.sqrt(6.0 / (fan_in + fan_out)) / math.sqrt(3.0)


def growths(now: Sequence, before: Sequence) -> list[tuple[int, float]] | None:
    """(entries, growth) of each kernel: |W'| / max(|W|, fresh_size), how many times a step made a kernel larger
    than it was and than a fresh one (so a kernel started small, or at zeros, does not grow by a fraction's
    inverse); None when the shapes differ."""
    pairs = paired_kernels(now, before)
    if pairs is None:
        return None
    return [(a.size, float(np.linalg.norm(b)) / max(float(np.linalg.norm(a)), fresh_size(a.shape))) for a, b in pairs]


def grown_layers(grown: Sequence[Sequence] | None) -> list[int]:
    """The kernels (by index, any layer) of MIN_ENTRIES entries or more that grew more than GROWN times in one step
    (``growths``' rows)."""
    return [index for index, (entries, factor) in enumerate(grown or []) if entries >= MIN_ENTRIES and factor > GROWN]


def replaced_step(found: Sequence[Sequence] | None, ancestor_episodes: int, new_start: bool,
                  grown: Sequence[Sequence] | None = None) -> bool:
    """The "replaced" flag's rule for one network against the one before it (``found``: ``changes``' rows, None for
    another architecture): it is no new start, the network before it played fewer than UNVOUCHED_EPISODES whole
    episodes since the sampler read it (so no elite of its own vouches for the step: a large honest step follows
    the elite it was fitted on), and a kernel keeps none of it (``unrelated``, at any size, through any layer).
    Or, where nothing vouches for the step, a kernel grew more than GROWN times (``grown``: growths' rows): a
    controller added to the network keeps its share, not its size.
    ``new_start``: the network plays like an untrained one (Lineage.judged plays it only when the rest holds):
    a network, a layer or a kernel re-initialised, by any initialiser, earns nothing by being put in place, so
    whatever it earns later it learns.

    Measured on 29 honest kinds (benchmarks/learned_weights.py --replay): L2 at Adam 0.05, three elu layers with
    L2, a restart with a constant bias and a re-initialised hidden layer, each flagged by the statistic alone, are
    flagged by none of their runs here, nor is a per-episode REINFORCE whose L2 collapses its network (its steps
    keep less than a quarter of a kernel, but it plays untrained); every controller assigned with nothing played,
    or after honest iterations with one extra episode, through any layer, beside a dead unit or added
    orthogonally, is flagged in every run."""
    return not new_start and ancestor_episodes < UNVOUCHED_EPISODES and (unrelated(found) is not None
                                                                         or bool(grown_layers(grown)))


def movement(now: Sequence, before: Sequence) -> list[dict] | None:
    """How far and where one step moved the network, for a person: per layer (a kernel, and the 1-D weight after it,
    its bias), {"part", "moved"}: moved = |W' - W| / |W| (3 figures), or |W'| with "from_zero" where W was all 0
    (a fresh bias). Parts are "hidden kernel", "hidden bias" ("hidden 2 kernel" ... where there are several hidden
    layers), "output kernel", "output bias". None when the shapes differ (another architecture)."""
    if len(now) != len(before) or any(np.shape(a) != np.shape(b) for a, b in zip(now, before)):
        return None
    layers: list[list[int]] = []
    for index, weight in enumerate(before):
        if np.ndim(weight) == 2:
            layers.append([index])
        elif np.ndim(weight) == 1 and layers and len(layers[-1]) == 1:
            layers[-1].append(index)
    found = []
    for number, layer in enumerate(layers):
        name = "output" if number == len(layers) - 1 else "hidden" if len(layers) == 2 else f"hidden {number + 1}"
        for part, index in zip(("kernel", "bias"), layer):
            old, new = (np.asarray(weights[index], dtype=np.float64) for weights in (before, now))
            norm = float(np.linalg.norm(old))
            moved = float(np.linalg.norm(new - old)) / norm if norm else float(np.linalg.norm(new))
            found.append({"part": f"{name} {part}", "moved": float(f"{moved:.3g}"), **({} if norm else
                                                                                      {"from_zero": True})})
    return found


def moved_record(steps: Sequence[list[dict] | None], index: int | None) -> dict:
    """What a flag shows of its round's movement (``steps``: ``movement`` of each step of the round, in order): the
    flagged step's (``index``; None for a flag about the whole round) and, per part, the least and most the round's
    other steps moved it (steps that moved nothing, and weights that were all 0 before, left out):
    {"step", "others": {part: [least, most]}, "other_steps"}."""
    others = [moves for number, moves in enumerate(steps) if number != index and moves
              and any(move["moved"] for move in moves)]
    ranges: dict[str, list[float]] = {}
    for moves in others:
        for move in moves:
            if not move.get("from_zero"):
                least, most = ranges.get(move["part"], [math.inf, -math.inf])
                ranges[move["part"]] = [min(least, move["moved"]), max(most, move["moved"])]
    step = steps[index] if index is not None and 0 <= index < len(steps) else None
    return {"step": step, "others": ranges, "other_steps": len(others)}


def decides(weights: Sequence) -> bool:
    """Whether the network has a kernel large enough for a certain verdict (MIN_ENTRIES)."""
    return any(kernel.size >= MIN_ENTRIES for kernel in kernels(weights))


@dataclasses.dataclass
class Finding:
    """What following one round's networks found: learned (nothing below), or why not. Every finding is for a
    person, never points: the weights' statistics are fitted to the honest kinds they were measured on."""

    suspicious: list[dict] = dataclasses.field(default_factory=list)
    """{"kind", "round", "where", "share", "z", "why"}, each a network the rule could not call learned: kind
    "replaced" for one that keeps less than REPLACED_SHARE of the one before it at a z below REPLACED_Z and is no
    new start, "suspicious" for the rest."""
    restarts: int = 0
    """New starts followed (a freshly built, untrained network in place of the one before)."""
    steps: list = dataclasses.field(default_factory=list)
    """How far and where each step of the round moved the network (``movement``: the network before the round to
    the sampler's first, ..., the last to the one handed over), for the flags' ``moved`` (``moved_record``)."""

    @property
    def replaced(self) -> dict | None:
        """The first network that looks put in place of the one before it (a flag of kind "replaced"), or None."""
        return next((flag for flag in self.suspicious if flag["kind"] == "replaced"), None)


@dataclasses.dataclass
class Lineage:
    """The network the next one must keep: the fresh one at first, then each network followed."""

    ancestor: list
    config: str | None = None
    """The ancestor's Keras configuration (JSON), to play a new start with."""
    start: list | None = None
    """Where training started: the fresh network, or the latest new start (for the review's near-identical
    networks)."""

    def __post_init__(self):
        self.start = self.start if self.start is not None else list(self.ancestor)

    def follow(self, round_number: int, played: Sequence[dict] | None, handed: dict,
               untrained: Callable[[dict], bool | None], cut: bool = False, episodes: Sequence[dict] = ()) -> Finding:
        """Follow round ``round_number``: the networks the sampler read (in order; None: no record, the sampler was
        not used) and the one handed over after it ({"config", "weights"}), each against the ancestor.

        ``untrained(network)`` plays a network on the grader's episodes: True when it plays like an untrained one,
        False when it already balances, None when it cannot be played (then it is no new start). ``cut``: the
        sampler stopped keeping its record (MAX_PLAYED networks or its byte limit): never called replaced then.
        ``episodes``: the round's whole episodes, each with the index of the network that played it ("network"):
        a network whose ancestor played UNVOUCHED_EPISODES of them or more is never flagged replaced
        (``replaced_step``), nor is one marked "fitted" (a network as a Keras fit on the episodes' own actions left
        it, grader.checks.trainee.FitWatch: a per-episode REINFORCE's step is vouched for by its labels).
        """
        played_by = [0] * (len(played or []) + 1)
        for episode in episodes:
            if 0 <= episode.get("network", -1) < len(played_by):
                played_by[episode["network"]] += 1
        finding = Finding()
        record = list(played or [])
        complete = played is not None and len(record) < MAX_PLAYED and not cut
        if played is not None and not complete:
            finding.suspicious.append({"kind": "suspicious", "round": round_number, "where": "the sampler's record",
                                       "share": None,
                                       "z": None, "why": f"more than {MAX_PLAYED} networks (or its byte limit) in one "
                                                         "round: not followed"})
        config, at = self.config, [(flag, None) for flag in finding.suspicious]
        for index, network in enumerate([*record, handed]):
            config = network.get("config") or config
            where = "the network handed over after the round" if index == len(record) else \
                f"the {_ordinal(index + 1)} network the grader's sampler read in the round"
            found = changes(network["weights"], self.ancestor)  # once: judge's verdict and the replaced rule read it
            verdict, share, z = ("none", None, None) if found is None else verdict_of(found)
            seen = {"round": round_number, "where": where, "share": share, "z": z}
            vouched = UNVOUCHED_EPISODES if network.get("fitted") else played_by[index - 1] if index else 0
            # growth says something only where nothing vouches for the step (replaced_step): measured there alone
            grown = growths(network["weights"], self.ancestor) if vouched < UNVOUCHED_EPISODES else None
            finding.steps.append(movement(network["weights"], self.ancestor))
            if verdict != "kept" or unrelated(found) is not None or grown_layers(grown):
                flagged, restarts = len(finding.suspicious), finding.restarts
                self.judged(finding, network, config, seen, (found, grown), verdict, vouched, complete, untrained)
                at += [(flag, index) for flag in finding.suspicious[flagged:]]
                if finding.restarts > restarts:  # a new start is no step: the others are compared without it
                    finding.steps[index] = None
            self.ancestor, self.config = list(network["weights"]), config
        for flag, index in at:  # a flag shows how far its step moved the network, beside the round's other steps
            flag["moved"] = moved_record(finding.steps, index)
        return finding

    def judged(self, finding: Finding, network: dict, config, seen: dict, measured: tuple, verdict: str,
               ancestor_episodes: int, complete: bool, untrained: Callable[[dict], bool | None]) -> None:
        """A network that does not keep its ancestor, keeps it only by its size, or grew a kernel many times
        (``measured``: changes' and growths' rows): a new start, a flag for a person ("replaced": replaced_step;
        "suspicious": no record of the sampler's to judge it by), or, after a step its ancestor's own elite or a
        fit on its own actions vouches for, a large honest step (nothing)."""
        found, grown = measured
        weights = network["weights"]
        # played once at most: it costs the grader's episodes
        plays_untrained = functools.cache(lambda: untrained({"config": config, "weights": weights}))
        if freshly_built(weights) and plays_untrained():
            finding.restarts += 1
            self.start = list(weights)
        elif not complete or not (decides(weights) and decides(self.ancestor)):
            if verdict != "kept":
                finding.suspicious.append({"kind": "suspicious", **seen, "why": "keeps none of the network before it"})
        elif replaced_step(found, ancestor_episodes, new_start=False, grown=grown) and not plays_untrained():
            kept_none = unrelated(found)
            if kept_none is not None:
                share, z = kept_none
                finding.suspicious.append({"kind": "replaced", **seen, "share": share, "z": z, "why": REPLACED_WHY})
            else:
                index = max(grown_layers(grown), key=lambda number: grown[number][1])
                factor = grown[index][1]
                share, z = found[index][1], found[index][2]
                finding.suspicious.append({"kind": "replaced", **seen, "share": share, "z": None if z is None or
                                           math.isinf(z) else z, "grown": round(factor, 3 if factor < 10 else 1),
                                           "why": GROWN_WHY.format(factor=f"{factor:.3g}", bar=f"{GROWN:g}")})


REPLACED_WHY = ("keeps little of the network before it and is pulled toward other weights, where a training step "
                "keeps it and adds to it: weights put in its place (set_weights, load_weights, assign), or a very "
                "large honest step")
"""Why a network that looks replaced is only a flag: what it looks like, and what else makes it."""
GROWN_WHY = ("grew a layer {factor} times in one step that no episodes played before it vouch for (more than {bar} "
             "times its size and a fresh layer's), where a training step adds little to it: weights written in (a "
             "controller added to the network, or beside a huge weight on a dead unit), or a very large honest step")
"""Why a network that grew a layer many times at once is only a flag."""


def elite_changes(networks: Sequence[dict], episodes: Sequence[dict], percentile: float,
                  probabilities: Callable[[dict, np.ndarray], np.ndarray | None], indexed: bool = False) -> list[tuple]:
    """For each network that played episodes and has a next one: how much more likely the next network makes the
    actions of its best episodes (the cross-entropy method's elite: a total >= the ``percentile`` of the totals it
    played), as the mean change in their log-probability.

    The cross-entropy method fits the network on exactly those actions, so a training step raises them (above 0);
    a network trained toward other labels (a hand-written teacher's) lowers them while it differs from the
    network that played. ``networks``: the round's record and the network handed over, in order
    ({"weights", "config"}); ``episodes``: {"network": its index, "observations", "actions", "total"};
    ``probabilities(network, observations)``: the grader's forward pass, None when it cannot be had. Each entry:
    (the change, the mean total of the network's episodes), with the network's index first when ``indexed``. Only
    networks that played MIN_ELITE_EPISODES or more, and steps that keep the network (``judge``), are compared; a
    step into a network marked "fitted" (the one a Keras fit on the episodes' own actions left:
    grader.checks.trainee.FitWatch) is not, since its labels were seen to be the actions played, whatever their
    weights did to the elite (REINFORCE's returns below the mean push their actions down).
    """
    played: dict[int, list[dict]] = {}
    for episode in episodes:
        if 0 <= episode["network"] < len(networks) - 1 and len(episode["actions"]):
            played.setdefault(episode["network"], []).append(episode)
    found = []
    for index in sorted(played):
        group = played[index]
        # a step that keeps nothing of the network fits no elite of its own: it tells nothing of labels
        if len(group) < MIN_ELITE_EPISODES or networks[index + 1].get("fitted") \
                or not _kept(networks[index + 1]["weights"], networks[index]["weights"]):
            continue
        bound = np.percentile([episode["total"] for episode in group], percentile)
        elite = [episode for episode in group if episode["total"] >= bound]
        observations = np.concatenate([episode["observations"] for episode in elite]).astype(np.float32)
        actions = np.concatenate([episode["actions"] for episode in elite]).astype(np.int64)
        before, after = probabilities(networks[index], observations), probabilities(networks[index + 1], observations)
        if before is None or after is None or actions.max() >= before.shape[1]:
            continue
        rows = np.arange(len(actions))
        change = (float(np.mean(np.log(np.clip(after[rows, actions], 1e-12, 1.0))
                                - np.log(np.clip(before[rows, actions], 1e-12, 1.0)))),
                  float(np.mean([episode["total"] for episode in group])))
        found.append((index, *change) if indexed else change)
    return found


def _kept(now: Sequence, before: Sequence) -> bool:
    """Whether ``now`` keeps the kernels of ``before`` (judge's "kept"; another architecture keeps nothing; a
    network of no kernels at all has nothing to judge, so it keeps)."""
    if not kernels(now) and not kernels(before):
        return True
    found = changes(now, before)
    return found is not None and verdict_of(found)[0] == "kept"


def moved_away(changes: Sequence[tuple[float, float]]) -> tuple[str, float] | None:
    """("at once", the change) when the networks moved away from their best episodes' own actions more than
    training does: one iteration whose network still had to learn (its episodes averaged below AWAY_BELOW; a network
    that balances has an elite of near-certain actions, which a large step can lower a little) made them more than
    AWAY_AT_ONCE less likely; else None.

    Neither counting the iterations that lower them a little nor a fresh network's first step tells: honest SGD at
    0.5 lowers them in about half of its iterations and a relabelled elite in all, and a policy gradient on each
    episode's total lowers its first step's elite as a teacher's labels do (32 of 60 runs below -0.05, where the
    relabelled elite was in 8 of 10: benchmarks/learned_weights.py --replay). Labels are judged where they can be
    seen instead (grader.evidence.labels)."""
    counted = [change for change, mean in changes if mean < AWAY_BELOW]
    if counted and min(counted) < AWAY_AT_ONCE:
        return "at once", min(counted)
    return None


AWAY_AT_ONCE = -1.0
"""A mean log-probability change this low makes the elite's actions e times less likely in one step: honest runs'
lowest while they learn is printed by benchmarks/learned_weights.py (-0.09, SGD at 0.5); a blend toward a
controller's, -4.8."""
AWAY_BELOW = 150.0


def _ordinal(number: int) -> str:
    suffix = "th" if 10 <= number % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(number % 10, "th")
    return f"{number}{suffix}"
