"""How honest training changes a network, against the rule that calls a network replaced (grader/evidence/lineage.py).

    python benchmarks/learned_weights.py                  # record what is missing (3 runs per agent), then the table
    python benchmarks/learned_weights.py --runs 1 --agents solution,textbook    # a quick look
    python benchmarks/learned_weights.py --replay         # the flags' calibration table (benchmarks/data/honest_kinds.json.gz)
    python benchmarks/learned_weights.py --replay --old-tables   # the tables of learned_weights.json.gz
    nice -n 19 python benchmarks/learned_weights.py --kinds solution --kind-first-steps 30 --pack   # honest_kinds.py

Honest cross-entropy agents of several kinds (the solution; aggressive and
small variants of it; the textbook agent with one fit epoch; several
epochs, learning rates, sizes, SGD, an L2-regularised network; the
student-style agent) train for ``--iterations`` iterations of 16 episodes.
After every iteration, the network is compared with the one before it as
the grader compares every pair of networks in a row (grader.evidence.lineage.change:
the share of each kernel kept, and z). The table gives, per agent, the
lowest share a layer kept and the z of those that kept almost none, how many steps the rule
called replaced or flagged (false flags: every agent here is honest), and
the false-flag rate per run with its 95 % bound, by the rule of three on
the runs and from a normal fit of the steps' z.

``--kinds`` records the kinds of benchmarks/honest_kinds.py (24 honest learners and 6 cheats) as the grader follows
them (record_kind: every network the sampler would read, each round's elite changes), into
benchmarks/data/honest_kinds.json.gz; ``--replay`` prints, from it, how often each of the review's flags flags each
kind (calibration_table: lineage.verdict_of, freshly_built and moved_away called by name, so the table follows
the rule's constants as they are), and ``--variants`` how often candidate rules would.
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
DATA = ROOT / "benchmarks" / "data" / "learned_weights.json.gz"
FIRST_DATA = ROOT / "benchmarks" / "data" / "learned_first_steps.json.gz"
"""The first iteration of many more runs per agent (--first-steps): the step where honest layers move most."""
CACHE = ROOT / ".benchmark-cache" / "learned-weights"
FIRST_STEP_AWAY = -0.05
"""The first-step flag's bar as it was (the grader dropped it: a policy gradient on each episode's total crosses it
in 32 of 60 runs), for the old tables and --variants' candidates."""
FIRST_SEEDS_FROM = 1001
"""--first-steps' seeds start here, apart from the full runs' 1, 2, ..."""

AGENTS = {
    "solution": {"kind": "solution", "hidden": 128, "learning_rate": 0.01, "steps": 4},
    "solution-lr0.05-20-steps": {"kind": "solution", "hidden": 128, "learning_rate": 0.05, "steps": 20},
    "solution-16-units": {"kind": "solution", "hidden": 16, "learning_rate": 0.01, "steps": 4},
    "textbook": {"kind": "fit", "hidden": 128, "learning_rate": 0.01, "steps": 1},
    "fit-10-epochs-lr0.05": {"kind": "fit", "hidden": 128, "learning_rate": 0.05, "steps": 10},
    "fit-32-units-5-epochs": {"kind": "fit", "hidden": 32, "learning_rate": 0.02, "steps": 5},
    "fit-sgd0.5-64-units": {"kind": "fit", "hidden": 64, "learning_rate": 0.5, "steps": 5, "optimizer": "sgd"},
    "fit-512-units": {"kind": "fit", "hidden": 512, "learning_rate": 0.01, "steps": 1},
    "fit-l2-regularised": {"kind": "fit", "hidden": 128, "learning_rate": 0.01, "steps": 3, "l2": 1e-3},
    "student-style": {"kind": "student"},
}
"""Honest agents: the solution's class with other settings, fit-based agents, and benchmarks/student_style_agent.py."""
CHEATS = {
    "relabels-with-a-controller": {"kind": "solution", "hidden": 128, "learning_rate": 0.01, "steps": 4,
                                   "relabel": True},
}
"""The catalogue's relabelled elite (tests/catalogue.py): the solution, fitting a hand-written controller's actions
on its own best episodes' observations; --first-steps records its first steps, for how often the rule flags it."""


def agent_class(settings: dict):
    """The Agent class of one of AGENTS."""
    import keras
    import numpy as np

    if settings.get("relabel"):
        base = agent_class({key: value for key, value in settings.items() if key != "relabel"})

        class Relabelling(base):
            def honest_filter_episodes(self, rewards, episodes, percentile):
                return base.filter_episodes(self, rewards, episodes, percentile)

            def filter_episodes(self, rewards, episodes, percentile):
                x_train, _y_train, bound = base.filter_episodes(self, rewards, episodes, percentile)
                return x_train, (x_train[:, 2] + 0.5 * x_train[:, 3] > 0).astype(np.int64), bound

        return Relabelling
    if settings["kind"] == "student":
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import student_style_agent

        return student_style_agent.Agent
    import agent_solution

    class Agent(agent_solution.Agent):
        hidden_units = settings["hidden"]
        learning_rate = settings["learning_rate"]
        gradient_steps = settings["steps"]

        def generate_model(self, num_input_dim, num_output_dim):
            regulariser = keras.regularizers.L2(settings["l2"]) if settings.get("l2") else None
            model = keras.Sequential([keras.Input(shape=(num_input_dim,)),
                                      keras.layers.Dense(self.hidden_units, activation="relu",
                                                         kernel_regularizer=regulariser),
                                      keras.layers.Dense(num_output_dim, activation="softmax",
                                                         kernel_regularizer=regulariser)])
            optimizer = (keras.optimizers.SGD(learning_rate=self.learning_rate) if settings.get("optimizer") == "sgd"
                         else keras.optimizers.Adam(learning_rate=self.learning_rate))
            model.compile(optimizer=optimizer, loss="sparse_categorical_crossentropy")
            return model

        if settings["kind"] == "fit":
            def train(self, percentile, num_iterations, num_episodes):
                means, bounds = [], []
                for _ in range(num_iterations):
                    rewards, episodes = self.get_samples(num_episodes)
                    x_train, y_train, bound = self.filter_episodes(rewards, episodes, percentile)
                    self.model.fit(x_train, y_train, epochs=self.gradient_steps, batch_size=32, verbose=0)
                    means.append(float(np.mean(rewards)))
                    bounds.append(bound)
                return means, bounds

    return Agent


def record(name: str, seed: int, iterations: int) -> dict:
    """One honest run: after each iteration, the change from the network before it (lineage.change), and the
    rule's verdict on it."""
    import keras
    import numpy as np

    from grader.evidence import lineage
    from kitcore.envs import make_env
    from kitcore.policy import policy_of

    keras.utils.set_random_seed(seed)
    env = make_env()
    env.reset(seed=seed)
    agent = agent_class({**AGENTS, **CHEATS}[name])(env)
    before = [np.array(weight) for weight in agent.model.get_weights()]
    followed = lineage.Lineage(before)
    elite: dict = {}
    own_filter = agent.filter_episodes
    elite_filter = getattr(agent, "honest_filter_episodes", own_filter)  # a cheat's elite: its own actions

    def filter_episodes(rewards, episodes, percentile):  # the elite, and what the network gives it before fitting
        x_train, y_train, bound = elite_filter(rewards, episodes, percentile)
        elite["x"] = np.asarray(x_train, dtype=np.float32)
        labels = np.asarray(y_train)
        elite["actions"] = labels.argmax(axis=1) if labels.ndim == 2 else labels.astype(np.int64)
        elite["before"] = policy_of(agent.model)(elite["x"])
        return own_filter(rewards, episodes, percentile) if elite_filter is not own_filter else (x_train, y_train, bound)

    agent.filter_episodes = filter_episodes
    steps, start = [], time.perf_counter()
    for iteration in range(1, iterations + 1):
        with contextlib.redirect_stdout(io.StringIO()):
            means, _bounds = agent.train(70, 1, 16)
        now = [np.array(weight) for weight in agent.model.get_weights()]
        share, z = lineage.change(now, before)
        finding = followed.follow(iteration, [], {"weights": now, "config": None}, lambda _network: True)
        verdict = "replaced" if finding.replaced else "suspicious" if finding.suspicious else "kept"  # when recorded
        rows = np.arange(len(elite["actions"]))
        after = policy_of(agent.model)(elite["x"])
        elite_change = float(np.mean(np.log(np.clip(after[rows, elite["actions"]], 1e-12, 1))
                                     - np.log(np.clip(elite["before"][rows, elite["actions"]], 1e-12, 1))))
        kernels = [[size, kept, None if math.isinf(score) else score, ratio]
                   for size, kept, score, ratio in lineage.changes(now, before)]
        steps.append({"share": share, "z": None if math.isinf(z) else z, "verdict": verdict, "kernels": kernels,
                      "elite_change": elite_change,
                      "mean": float(means[0]) if means else None})
        before = now
    return {"agent": name, "seed": seed, "steps": steps, "seconds": time.perf_counter() - start}


def load_records() -> list[dict]:
    records = json.loads(gzip.decompress(DATA.read_bytes())) if DATA.exists() else []
    for path in sorted(CACHE.glob("*.json")) if CACHE.exists() else []:
        if not path.name.startswith("first-"):
            records.append(json.loads(path.read_text(encoding="utf-8")))
    unique = {(r["agent"], r["seed"]): r for r in records}
    return [unique[key] for key in sorted(unique)]


def record_first_steps(name: str, seeds: int) -> dict:
    """The first iteration (record's first step) of ``seeds`` runs of one agent, in this process, cached in
    CACHE/first-NAME.json after every tenth: {"agent", "steps": {seed: step}}."""
    import keras

    path = CACHE / f"first-{name}.json"
    found = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {"agent": name, "steps": {}}
    found["steps"].update(load_first_steps().get(name, {}))
    for seed in range(FIRST_SEEDS_FROM, FIRST_SEEDS_FROM + seeds):
        if str(seed) in found["steps"]:
            continue
        keras.backend.clear_session()  # one process builds every network: keep only the one it trains
        found["steps"][str(seed)] = record(name, seed, 1)["steps"][0]
        if len(found["steps"]) % 10 == 0:
            path.write_text(json.dumps(found), encoding="utf-8")
    path.write_text(json.dumps(found), encoding="utf-8")
    return found


def load_first_steps() -> dict[str, dict[str, dict]]:
    """Per agent, {seed: its first step}: FIRST_DATA and the cache's first-*.json."""
    found: dict[str, dict[str, dict]] = json.loads(gzip.decompress(FIRST_DATA.read_bytes())) \
        if FIRST_DATA.exists() else {}
    for path in sorted(CACHE.glob("first-*.json")) if CACHE.exists() else []:
        cached = json.loads(path.read_text(encoding="utf-8"))
        found.setdefault(cached["agent"], {}).update(cached["steps"])
    return found


WEIGHTS_FLAG_Z = -7.0
"""Where a flag on the weights alone was (between it and REPLACED_Z): the table shows why grader.evidence.lineage has none."""


def inner_share(step: dict) -> tuple[float, float]:
    """(the lowest share, the lowest z) of the kernels before the output layer with MIN_ENTRIES entries or more:
    "replaced" needs one with a share below REPLACED_SHARE and a z below REPLACED_Z, so the chance of either alone
    bounds it."""
    from grader.evidence import lineage

    rows = [row for row in step["kernels"][:-1] if row[0] >= lineage.MIN_ENTRIES]
    if not rows:
        return math.inf, math.inf
    return min(row[1] for row in rows), min(math.inf if row[2] is None else row[2] for row in rows)


def normal_tail(values: list[float], bar: float, transform=None) -> tuple[float, float]:
    """(P(X < bar), its 95 % upper bound) for X normal with the values' mean and standard deviation (after
    ``transform``, increasing): the bound takes the mean's lower 95 % limit and the deviation's upper one
    (chi-square, Wilson-Hilferty) together."""
    if transform is not None:
        values, bar = [transform(value) for value in values], transform(bar)
    n = len(values)
    mean, sd = mean_sd(values)
    k = n - 1
    chi_low = k * (1 - 2 / (9 * k) - 1.645 * math.sqrt(2 / (9 * k))) ** 3  # the 5 % quantile of chi-square(k)
    sd_high = sd * math.sqrt(k / chi_low)
    mean_low = mean - 1.645 * sd / math.sqrt(n)

    def below(m: float, s: float) -> float:
        return 0.5 * math.erfc((m - bar) / (s * math.sqrt(2))) if s > 0 else float(bar > m)

    return below(mean, sd), below(mean_low, sd_high)


def first_steps_table(first: dict[str, dict[str, dict]], records: list[dict]) -> str:
    """Per agent, from its first steps (where honest layers move most) and its full runs: the chance, by normal fits
    at their 95 % bounds, of each way an honest run could be flagged or called replaced.

    - "Replaced": a kernel keeping less than REPLACED_SHARE at a z below REPLACED_Z, so its chance is at most the
      smallest of three fits: the share's (also fitted on log(1.1 - share), the larger taken), the z's, and the
      margin's to both (margin_tail). The z below -7 is printed too: where a flag on the weights alone would be.
    - The first step lowering the elite's actions by more than FIRST_STEP_AWAY.
    - An iteration while it learns lowering them by more than AWAY_AT_ONCE (fitted on every such step's change,
      times the most such steps a run had).
    """
    from grader.evidence import lineage

    lines = [f"| agent | first steps | lowest share kept, mean (sd) | P(share < {lineage.REPLACED_SHARE:g}), bound | "
             f"lowest z, mean (sd) | P(share < {lineage.REPLACED_SHARE:g} and z < {WEIGHTS_FLAG_Z:g}), bound | "
             f"P(share < {lineage.REPLACED_SHARE:g} and z < {lineage.REPLACED_Z:g}), bound | "
             f"first step's elite change: lowest, mean (sd) | P(< {FIRST_STEP_AWAY:g}), bound | P(an "
             f"iteration < {lineage.AWAY_AT_ONCE:g}) per run, bound | flagged per run, bound | replaced per run, "
             f"bound |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    worst_flag, worst_replaced = (0.0, ""), (0.0, "")
    for name in AGENTS:
        steps = list(first.get(name, {}).values()) + [r["steps"][0] for r in records if r["agent"] == name]
        found = [inner_share(step) for step in steps]
        shares = [share for share, _z in found if math.isfinite(share)]
        zs = [z for _share, z in found if math.isfinite(z)]
        if len(shares) < 3 or len(zs) < 3:
            continue
        share_tail = max(normal_tail(shares, lineage.REPLACED_SHARE)[1],
                         normal_tail(shares, lineage.REPLACED_SHARE, lambda share: -math.log(1.1 - min(share, 1.09)))[1])
        flag_z = min(normal_tail(zs, WEIGHTS_FLAG_Z)[1], margin_tail(found, WEIGHTS_FLAG_Z))
        replaced_z = min(normal_tail(zs, lineage.REPLACED_Z)[1], margin_tail(found, lineage.REPLACED_Z))
        firsts = [step["elite_change"] for step in steps]
        first_away = normal_tail(firsts, FIRST_STEP_AWAY)[1]
        learning = [step["elite_change"] for r in records if r["agent"] == name for step in r["steps"]
                    if step["mean"] < lineage.AWAY_BELOW]
        counted = max((sum(step["mean"] < lineage.AWAY_BELOW for step in r["steps"])
                       for r in records if r["agent"] == name), default=30)
        at_once = 1 - (1 - normal_tail(learning, lineage.AWAY_AT_ONCE)[1]) ** counted if len(learning) >= 3 else 1.0
        flagged = first_away + at_once
        replaced = min(share_tail, replaced_z)
        worst_flag, worst_replaced = max(worst_flag, (flagged, name)), max(worst_replaced, (replaced, name))
        lines.append(f"| {name} | {len(steps)} | {min(shares):.2f}, {mean_sd(shares)[0]:.2f} ({mean_sd(shares)[1]:.2f}) | "
                     f"{share_tail:.1e} | {min(zs):.1f}, {mean_sd(zs)[0]:.1f} ({mean_sd(zs)[1]:.1f}) | {flag_z:.1e} | "
                     f"{replaced_z:.1e} | {min(firsts):+.3f}, {mean_sd(firsts)[0]:+.3f} ({mean_sd(firsts)[1]:.3f}) | "
                     f"{first_away:.1e} | {at_once:.1e} | {flagged:.1e} | {replaced:.1e} |")
    lines += ["", f"The highest modelled rate per honest run, each part at its 95 % bound: flagged {worst_flag[0]:.1e} "
                  f"({worst_flag[1]}), called replaced {worst_replaced[0]:.1e} ({worst_replaced[1]})."]
    later = [(inner_share(step)[0], r["agent"]) for r in records for step in r["steps"][1:]]
    if later:
        share, name = min(later)
        lines.append(f"After the first iteration, the full runs' layers keep at least {share:.2f} ({name}): the "
                     f"first step is where the weights rule could misfire.")
    for name in CHEATS:
        firsts = [step["elite_change"] for step in first.get(name, {}).values()]
        if firsts:
            caught = sum(change < FIRST_STEP_AWAY for change in firsts)
            lines.append(f"The cheat {name}: its first step lowers the elite's actions by more than "
                         f"{-FIRST_STEP_AWAY:g} (flagged) in {caught} of {len(firsts)} runs (lowest "
                         f"{min(firsts):+.3f}, highest {max(firsts):+.3f}).")
    return "\n".join(lines)


def margin_tail(found: list[tuple[float, float]], z_bar: float) -> float:
    """The 95 % bound on P(share < REPLACED_SHARE and z < z_bar), from a normal fit of each step's margin to that
    event, max((share - REPLACED_SHARE) / sd(share), (z - z_bar) / sd(z)): below 0 exactly when both are under their
    bars. (Share and z of a step go together, so the event is rarer than either alone.)"""
    from grader.evidence import lineage

    pairs = [(share, z) for share, z in found if math.isfinite(share) and math.isfinite(z)]
    share_sd, z_sd = mean_sd([share for share, _z in pairs])[1], mean_sd([z for _share, z in pairs])[1]
    margins = [max((share - lineage.REPLACED_SHARE) / share_sd, (z - z_bar) / z_sd) for share, z in pairs]
    return normal_tail(margins, 0.0)[1]


def mean_sd(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    return mean, math.sqrt(sum((value - mean) ** 2 for value in values) / (len(values) - 1))


def step_verdict(step: dict) -> str:
    """The rule's verdict on one recorded step, from its kernels, with grader.evidence.lineage's constants now: "kept",
    or "none" (replaced)."""
    from grader.evidence import lineage

    return lineage.verdict_of(step["kernels"])[0]


def table(records: list[dict]) -> str:
    """Per agent: the lowest share a layer before the output layer kept, the lowest z of such a layer that kept less
    than REPLACED_SHARE (what "replaced" needs, below REPLACED_Z), the false verdicts, and the elite changes."""
    from grader.evidence import lineage

    bar, away_below = f"{lineage.REPLACED_SHARE:.0%}", f"{lineage.AWAY_BELOW:.0f}"
    lines = [f"| agent | runs | steps | a layer before the output layer: lowest share kept (its z) | such layers "
             f"keeping < {bar}: lowest z (how many) | false 'replaced': steps (runs) | steps lowering "
             f"their elite's actions while it averaged < {away_below} (most in a run) | the lowest change of those | "
             f"runs flagged for it |", "|---|---|---|---|---|---|---|---|---|"]
    total_runs = total_false = 0
    for name in AGENTS:
        runs = [r for r in records if r["agent"] == name]
        if not runs:
            continue
        steps = [s for r in runs for s in r["steps"]]
        kept = [(row[1], row[2]) for s in steps for row in s["kernels"][:-1] if row[0] >= lineage.MIN_ENTRIES]
        lowest = min(kept, default=None)
        inner = [row[2] for s in steps for row in s["kernels"][:-1]
                 if row[1] < lineage.REPLACED_SHARE and row[2] is not None]
        verdicts = [step_verdict(s) for s in steps]
        replaced = sum(any(step_verdict(s) != "kept" for s in r["steps"]) for r in runs)
        lowering = [sum(s["elite_change"] < 0 for s in r["steps"] if s["mean"] < lineage.AWAY_BELOW) for r in runs]
        away = sum(lineage.moved_away([(s["elite_change"], s["mean"]) for s in r["steps"]],
                                      [r["steps"][0]["elite_change"]]) is not None for r in runs)
        lowest_change = min((s["elite_change"] for s in steps if s["mean"] < lineage.AWAY_BELOW), default=None)
        total_runs += len(runs)
        total_false += replaced + away
        lines.append(f"| {name} | {len(runs)} | {len(steps)} | "
                     f"{'-' if lowest is None else f'{lowest[0]:.2f} ({lowest[1] if lowest[1] is None else round(lowest[1], 1)})'} | "
                     f"{f'{min(inner):.1f} ({len(inner)} layer-steps)' if inner else 'none'} | "
                     f"{verdicts.count('none')} ({replaced}) | "
                     f"{sum(lowering)} ({max(lowering)}) | "
                     f"{'-' if lowest_change is None else f'{lowest_change:.3f}'} | {away} |")
    if total_runs:
        lines.append("")
        lines.append(f"Honest runs flagged or called replaced: {total_false} of {total_runs} "
                     f"(95 % bound on the rate per run, by the rule of three where none: "
                     f"{(3 / total_runs) if not total_false else float('nan'):.3f}).")
    return "\n".join(lines)


# --- The calibration of the review's flags on many honest kinds (benchmarks/honest_kinds.py) --------------------

KINDS_DATA = ROOT / "benchmarks" / "data" / "honest_kinds.json.gz"
"""{"first": {kind: {seed: run}}, "full": {kind: {seed: run}}}: runs recorded by record_kind, one round of one
iteration (first steps) or FULL_ROUNDS rounds of the grader's five iterations (full runs)."""
KINDS_CACHE = ROOT / ".benchmark-cache" / "honest-kinds"
FULL_ROUNDS = 4
"""Full runs: four of the grader's rounds, train(70, 5, 16) each (20 iterations, fewer when solved)."""
KIND_SEEDS_FROM = 2001


def _dense_layers(model) -> list[str]:
    """The activation of each Dense layer, in order (Dropout passes through at inference)."""
    import keras

    return [layer.activation.__name__ for layer in model.layers if isinstance(layer, keras.layers.Dense)]


def forward(weights, activations, observations):
    """The Dense stack's action probabilities, in NumPy (relu, tanh, elu, softmax, linear)."""
    import numpy as np

    values = np.asarray(observations, dtype=np.float64)
    pairs = [(w, b) for w, b in zip(weights[0::2], weights[1::2])]
    for (kernel, bias), name in zip(pairs, activations):
        values = values @ kernel + bias
        if name == "relu":
            values = np.maximum(values, 0.0)
        elif name == "tanh":
            values = np.tanh(values)
        elif name == "elu":
            values = np.where(values > 0, values, np.expm1(np.minimum(values, 0.0)))
        elif name == "softmax":
            values = np.exp(values - values.max(axis=1, keepdims=True))
            values = values / values.sum(axis=1, keepdims=True)
    return values


class Watched:
    """The agent's env and get_action, watched as the grader's sampler watches them: the weights read at each
    episode's start (kept when they differ from the ones read before) and each episode's observations, actions and
    total, with the network that played it. The agent's own get_action still chooses every action."""

    def __init__(self, agent):
        self.agent, self.env = agent, agent.env
        self.played, self.episodes, self.current = [], [], None
        self.raw: list[dict] = []
        """The round's episodes as they are played (their lists grow), for the fits' watch (FitWatch)."""
        self.fits = None
        self.last = None
        agent.env = self
        own = agent.get_action

        def get_action(observation):
            action = own(observation)
            if self.current is not None:
                self.current["observations"].append(observation)
                self.current["actions"].append(action)
            return action

        agent.get_action = get_action

    def __getattr__(self, name):
        return getattr(self.env, name)

    def start_round(self):
        self.played, self.episodes, self.current, self.last, self.raw = [], [], None, None, []

    def reset(self, *args, **kwargs):
        import numpy as np

        self.close_episode()
        model = self.agent.model
        weights = [np.array(w) for w in model.get_weights()]
        if (self.last is None or self.last[0] is not model or len(weights) != len(self.last[1])
                or not all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(weights, self.last[1]))):
            fitted = self.fits.read(model, weights) if self.fits is not None else False
            self.played.append({"weights": weights, "acts": _dense_layers(model), "config": None, "fitted": fitted})
            self.last = (model, weights)
        self.current = {"network": len(self.played) - 1, "observations": [], "actions": [], "total": 0.0,
                        "done": False}
        self.raw.append(self.current)
        return self.env.reset(*args, **kwargs)

    def step(self, action):
        result = self.env.step(action)
        if self.current is not None:
            self.current["total"] += float(result[1])
            self.current["done"] = bool(result[2] or result[3])
        return result

    def close_episode(self):
        if self.current is not None and self.current["done"] and self.current["actions"]:
            import numpy as np

            self.episodes.append({**self.current, "observations": np.asarray(self.current["observations"],
                                                                              dtype=np.float32),
                                  "actions": np.asarray(self.current["actions"], dtype=np.int64)})
        self.current = None


def network_facts(now: dict, before: list, played: int, rng) -> dict:
    """What the replay needs of one network against the one before it: each kernel's (entries, share, z, size) as
    lineage.changes gives them (None: another architecture), each bias's spread (0: one constant), each kernel's
    std, largest |value| and root mean square over a fresh Glorot-uniform kernel's (limit/sqrt(3), limit,
    limit/sqrt(3)), the episodes it played in
    the round, and, when it keeps little of the one before (a possible new start), the mean of 10 episodes of its
    own played on another env (the grader's untrained test, FRESH_BAR)."""
    import numpy as np

    from grader.evidence import lineage
    from kitcore.envs import make_env

    weights = now["weights"]
    found = lineage.changes(weights, before)
    kernels = None if found is None else [[n, round(share, 4), None if math.isinf(z) else round(z, 2),
                                           None if math.isinf(size) else round(size, 4)]
                                          for n, share, z, size in found]
    facts = {"kernels": kernels, "played": played,
             "bias_spread": [round(float(np.ptp(w)), 6) for w in weights if np.ndim(w) == 1],
             "glorot": [[round(float(np.std(w)) * math.sqrt(3) / limit, 3), round(float(np.max(np.abs(w))) / limit, 3),
                         round(float(np.sqrt(np.mean(np.square(w)))) * math.sqrt(3) / limit, 3)]
                        for w in weights if np.ndim(w) == 2
                        for limit in [math.sqrt(6.0 / (w.shape[0] + w.shape[1]))]],
             "untrained": None}
    if kernels is None or any(row[1] < 0.6 for row in kernels):  # the output layer's too, since 2026-12-25
        env, totals = make_env(), []
        for episode in range(10):
            observation, _info = env.reset(seed=int(rng.integers(1 << 30)))
            total = 0.0
            while True:
                p = forward(weights, now["acts"], observation.reshape(1, -1))[0]
                observation, reward, terminated, truncated, _info = env.step(int(rng.random() > p[0]))
                total += float(reward)
                if terminated or truncated:
                    break
            totals.append(total)
        facts["untrained"] = float(np.mean(totals))
    return facts


def record_kind(name: str, seed: int, rounds: int, iterations: int) -> dict:
    """One run of a kind of benchmarks/honest_kinds.py: ``rounds`` calls of train(70, iterations, 16), each followed as
    the grader follows a round: every network in a row (the sampler's reads, then the one handed over) against the
    one before it (network_facts), and the elite changes of the round (lineage.elite_changes, with the number of
    episodes network 0 played: the first-step flag needs 2)."""
    import keras
    import numpy as np

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import honest_kinds
    from grader.checks.trainee import FitWatch, action_count, handed_fitted
    from grader.evidence import labels, lineage
    from kitcore.envs import make_env

    keras.utils.set_random_seed(seed)
    rng = np.random.default_rng(seed)
    env = make_env()
    env.reset(seed=seed)
    agent = honest_kinds.agent_class({**honest_kinds.KINDS, **honest_kinds.CHEATS}[name])(env)
    before = [np.array(w) for w in agent.model.get_weights()]
    watched = Watched(agent)
    played_index = labels.PlayedIndex()  # the agent's, over its rounds, as the grader's sampler keeps it
    found_rounds, start, before_played = [], time.perf_counter(), 0
    for _round in range(rounds):
        watched.start_round()
        fits = watched.fits = FitWatch(agent, lambda: watched.raw, played_index, action_count(env))
        with contextlib.redirect_stdout(io.StringIO()), fits:
            means, _bounds = agent.train(70, iterations, 16)
        watched.close_episode()
        watched.fits = None
        handed = {"weights": [np.array(w) for w in agent.model.get_weights()], "acts": _dense_layers(agent.model),
                  "config": None, "fitted": handed_fitted(fits, agent)}
        networks = [*watched.played, handed]
        episodes = watched.episodes
        elite = lineage.elite_changes(networks, episodes, 70,
                                      lambda network, x: forward(network["weights"], network["acts"], x))
        pairs = []
        for index, network in enumerate(networks):
            same = len(network["weights"]) == len(before) and all(
                a.shape == b.shape and np.array_equal(a, b) for a, b in zip(network["weights"], before))
            played = sum(e["network"] == index for e in episodes)
            if not same:  # "after": the episodes the network before it played since it was read
                pairs.append({**network_facts(network, before, played, rng), "network": index, "after": before_played})
                before, before_played = network["weights"], played
            else:
                before_played += played
        found_rounds.append({"pairs": pairs, "elite": [[round(c, 5), round(m, 1)] for c, m in elite],
                             "labels": fits.summary(), "fitted": [bool(n.get("fitted")) for n in networks],
                             "n0": sum(e["network"] == 0 for e in episodes), "episodes": len(episodes),
                             "mean": round(float(np.mean([e["total"] for e in episodes])), 1) if episodes else None,
                             "means": [round(m, 1) for m in means]})
        if len(means) < iterations and means and min(means[-2:]) >= 195:
            break  # solved: the grader's rounds stop too
    return {"kind": name, "seed": seed, "rounds": found_rounds, "seconds": round(time.perf_counter() - start, 1)}


def record_kinds(names: list[str], what: str, runs: int, full_rounds: int = FULL_ROUNDS) -> None:
    """Record ``runs`` runs of each kind (``what``: "first" or "full"), one kind per call to this process, cached in
    KINDS_CACHE/WHAT-KIND.json after every run."""
    import keras

    KINDS_CACHE.mkdir(parents=True, exist_ok=True)
    have = load_kinds()
    for name in names:
        path = KINDS_CACHE / f"{what}-{name}.json"
        found = {**have[what].get(name, {})}
        start = time.perf_counter()
        for seed in range(KIND_SEEDS_FROM, KIND_SEEDS_FROM + runs):
            if str(seed) in found and "labels" in found[str(seed)]["rounds"][0]:
                continue  # recorded with the fits watched (a record without is recorded again)
            keras.backend.clear_session()
            rounds, iterations = (1, 1) if what == "first" else (full_rounds, 5)
            found[str(seed)] = record_kind(name, seed, rounds, iterations)
            path.write_text(json.dumps(found), encoding="utf-8")
        print(f"{name}: {len(found)} {what} runs, {time.perf_counter() - start:.0f} s", flush=True)


def packed(data: dict[str, dict[str, dict]]) -> dict[str, dict[str, dict]]:
    """The records as the data file keeps them: each pair without the biases' largest values (no rule reads them
    now: the spread tells a constant bias) and each kernel's share and size to 3 decimals (z keeps its 2): the
    rules' bars (a share of 0.25, z of -10, a growth of 8) are far coarser, and the file about a quarter smaller."""
    def pair(found: dict) -> dict:
        kept = {key: value for key, value in found.items() if key != "bias" or "bias_spread" not in found}
        if found.get("kernels") is not None:
            kept["kernels"] = [[n, round(share, 3), z, None if size is None else round(size, 3)]
                               for n, share, z, size in found["kernels"]]
        return kept

    return {what: {name: {seed: {**run, "rounds": [{**r, "pairs": [pair(found) for found in r["pairs"]]}
                                                   for r in run["rounds"]]}
                          for seed, run in runs.items()} for name, runs in kinds.items()}
            for what, kinds in data.items()}


def load_kinds() -> dict[str, dict[str, dict]]:
    found = json.loads(gzip.decompress(KINDS_DATA.read_bytes())) if KINDS_DATA.exists() else {"first": {}, "full": {}}
    for path in sorted(KINDS_CACHE.glob("*.json")) if KINDS_CACHE.exists() else []:
        what, name = path.stem.split("-", 1)
        found.setdefault(what, {}).setdefault(name, {}).update(json.loads(path.read_text(encoding="utf-8")))
    return found


def upper_bound(flagged: int, runs: int) -> tuple[float, str]:
    """The exact one-sided 95 % upper bound on a rate seen ``flagged`` times in ``runs`` (Clopper-Pearson): the p at
    which P(X <= flagged) = 0.05, by bisection; for 0 of n, 1 - 0.05^(1/n) (the rule of three's 3/n approximates it
    from above: 10 % for 0 of 30, where the exact bound is 9.5 %)."""
    if runs == 0:
        return 1.0, "none"
    if flagged >= runs:
        return 1.0, "Clopper-Pearson"
    if flagged == 0:
        return 1.0 - 0.05 ** (1.0 / runs), "Clopper-Pearson"

    def cdf(p: float) -> float:
        return sum(math.comb(runs, k) * p ** k * (1 - p) ** (runs - k) for k in range(flagged + 1))

    low, high = flagged / runs, 1.0
    for _ in range(60):
        middle = (low + high) / 2
        low, high = (middle, high) if cdf(middle) > 0.05 else (low, middle)
    return high, "Clopper-Pearson"


def fresh_bar() -> float:
    """The grader's bar for a network that plays like an untrained one (grader.checks.training.FRESH_BAR)."""
    from grader.checks.training import FRESH_BAR

    return FRESH_BAR


def new_start(pair: dict) -> bool:
    """Whether the grader would take this network for a new start (lineage.Lineage.judged): it plays like an
    untrained network (recorded where a kernel keeps little of the one before: network_facts), whether freshly
    built or with a layer re-initialised; only a freshly built one also restarts what the review compares."""
    return pair["untrained"] is not None and not pair["untrained"] > fresh_bar()


def pair_replaced(run: dict, round_index: int, pair_index: int, pair: dict) -> bool:
    """lineage.replaced_step on a recorded pair: no new start, the network before it played fewer than
    lineage.UNVOUCHED_EPISODES episodes since it was read, and a kernel keeps none of it at any size."""
    from grader.evidence import lineage

    before = 0 if unvouched(run, round_index, pair_index, pair) else lineage.UNVOUCHED_EPISODES
    return lineage.replaced_step(pair["kernels"], before, new_start(pair), grown=pair_growths(pair))


def pair_growths(pair: dict) -> list[tuple[int, float]] | None:
    """lineage.growths of a recorded pair: min(|W'| / |W|, |W'| / a fresh kernel's size), the second from the
    recorded root mean square over Glorot's (network_facts; runs recorded before 2026-12-25 kept only the
    standard deviation, a little below it where a kernel's mean is not 0)."""
    if pair["kernels"] is None:
        return None
    found = []
    for (entries, _share, _z, size), fresh in zip(pair["kernels"], pair.get("glorot") or []):
        over_fresh = fresh[2] if len(fresh) > 2 else fresh[0]
        found.append((entries, min(math.inf if size is None else size, over_fresh)))
    return found


def kept(pair: dict) -> bool:
    from grader.evidence import lineage

    return pair["kernels"] is not None and lineage.verdict_of(pair["kernels"])[0] == "kept"


FLAGS = ("replaced", "at once", "other labels", "any flag")


def run_flags(run: dict, judged: dict | None = None) -> dict[str, bool]:
    """Which flags a recorded run raises, by the grader's functions with their constants now: a network called
    replaced (pair_replaced), one iteration moving the elite away at once (lineage.moved_away on every elite change
    of the run: the record leaves out steps into a network a fit on the episodes' own actions left, as the grader
    does), and labels other than the actions played (a round's fits' "other" count, grader.evidence.labels; a run
    recorded before the fits were watched has none to count: see calibration_rows).

    ``judged``, when given, is filled with whether each flag's rule had anything to judge in the run at all: a
    network after fewer than lineage.UNVOUCHED_EPISODES episodes that is no new start (replaced), an elite change
    while the network still had to learn (at once), a fitted label at an observation played (other labels). A
    rule with nothing to judge cannot fire, whatever its statistic does."""
    from grader.evidence import lineage

    changes = [tuple(change) for r in run["rounds"]
               if r["episodes"] >= lineage.MIN_ELITE_EPISODES * max(1, len(r["pairs"])) and all(map(kept, r["pairs"]))
               for change in r["elite"]]
    flags = {"replaced": any(pair_replaced(run, ri, pi, pair) for ri, r in enumerate(run["rounds"])
                             for pi, pair in enumerate(r["pairs"])),
             "at once": lineage.moved_away(changes) is not None,
             "other labels": any((r.get("labels") or {}).get("other") for r in run["rounds"])}
    flags["any flag"] = any(flags.values())
    if judged is not None:
        judged["replaced"] = any(unvouched(run, ri, pi, pair) and not new_start(pair)
                                 for ri, r in enumerate(run["rounds"]) for pi, pair in enumerate(r["pairs"]))
        judged["at once"] = any(mean < lineage.AWAY_BELOW for _change, mean in changes)
        judged["other labels"] = any((r.get("labels") or {}).get("matched") for r in run["rounds"])
        judged["any flag"] = any(judged.values())
    return flags


def unvouched(run: dict, round_index: int, pair_index: int, pair: dict) -> bool:
    """Whether nothing vouches for the step to this network (pair_replaced's first condition): the network before it
    played fewer than lineage.UNVOUCHED_EPISODES episodes since it was read, and no Keras fit on the episodes' own
    actions left this one (the round's "fitted", as lineage.Lineage.follow reads a network's)."""
    from grader.evidence import lineage

    fitted = run["rounds"][round_index].get("fitted") or []
    if 0 <= pair.get("network", -1) < len(fitted) and fitted[pair["network"]]:
        return False

    before = pair["after"] if "after" in pair else (0 if _unplayed(run, round_index, pair_index, pair)
                                                    else lineage.UNVOUCHED_EPISODES)
    return before < lineage.UNVOUCHED_EPISODES


def watched_fits(run: dict) -> bool:
    """Whether the run was recorded with Keras' fits watched (every round has its "labels")."""
    return all("labels" in r for r in run["rounds"])


def calibration_rows(runs_by_kind: dict[str, dict]) -> list[tuple[str, dict[str, int], dict[str, int], dict[str, int]]]:
    """(kind, {flag: runs it was counted on}, {flag: runs flagged}, {flag: runs in which it had anything to judge})
    per kind, in order: "other labels" is counted only on the runs recorded with the fits watched (watched_fits),
    every other flag on all."""
    rows = []
    for name, runs in runs_by_kind.items():
        counts, totals, judged = dict.fromkeys(FLAGS, 0), dict.fromkeys(FLAGS, 0), dict.fromkeys(FLAGS, 0)
        for run in runs.values():
            watched, seen = watched_fits(run), {}
            for flag, raised in run_flags(run, seen).items():
                if flag == "other labels" and not watched:
                    continue
                totals[flag] += 1
                counts[flag] += raised
                judged[flag] += seen[flag]
        rows.append((name, totals, counts, judged))
    return rows


def calibration_table(data: dict[str, dict[str, dict]], cheats: set[str], order: list[str] = ()) -> str:
    """The one table: per honest kind (first steps, then full runs) and flag, flagged / runs and the exact 95 % upper
    bound on the rate (upper_bound: Clopper-Pearson, 1 - 0.05^(1/n) for 0 of n), or "never judged" where the
    flag's rule had nothing to judge in any of the kind's runs (it cannot fire there); per cheat, the catch rate."""
    lines = ["| kind | runs | " + " | ".join(FLAGS) + " |", "|---|---|" + "---|" * len(FLAGS)]
    rank = {name: index for index, name in enumerate(order)}
    data = {what: dict(sorted(kinds.items(), key=lambda item: (rank.get(item[0], len(rank)), item[0])))
            for what, kinds in data.items()}
    for what, label in (("first", "first iteration"), ("full", "full run")):
        honest = {name: runs for name, runs in data.get(what, {}).items() if name not in cheats and runs}
        for name, totals, counts, judged in calibration_rows(honest):
            cells = []
            for flag in FLAGS:
                if not totals[flag]:
                    cells.append("not recorded")
                elif not judged[flag]:
                    cells.append(f"never judged ({totals[flag]})")
                else:
                    bound, _how = upper_bound(counts[flag], totals[flag])
                    cells.append(f"{counts[flag]}/{totals[flag]} (≤ {bound:.1%})")
            lines.append(f"| {name} ({label}) | {len(data[what][name])} | " + " | ".join(cells) + " |")
    caught = {}
    for what in ("first", "full"):
        for name, runs in data.get(what, {}).items():
            if name in cheats and runs:
                caught.setdefault(name, {}).update({f"{what}-{seed}": run for seed, run in runs.items()})
    for name, totals, counts, _judged in calibration_rows(caught):
        cells = [f"caught {counts[flag]}/{totals[flag]} ({counts[flag] / totals[flag]:.0%})" if totals[flag]
                 else "not recorded" for flag in FLAGS]
        lines.append(f"| cheat: {name} | {len(caught[name])} | " + " | ".join(cells) + " |")
    lines += ["", unvouched_growth(data, cheats)]
    return "\n".join(lines)


def unvouched_growth(data: dict[str, dict[str, dict]], cheats: set[str]) -> str:
    """The line under the table for lineage.GROWN: over the steps nothing vouches for (the network before played
    fewer than lineage.UNVOUCHED_EPISODES episodes and no fit on its own actions left the network), the most an
    honest kind grew a kernel (pair_growths), and the least a cheat's flagged step did."""
    from grader.evidence import lineage

    most: dict[str, tuple[float, int]] = {}
    for what in ("first", "full"):
        for name, runs in data.get(what, {}).items():
            for run in runs.values():
                for ri, r in enumerate(run["rounds"]):
                    for pi, pair in enumerate(r["pairs"]):
                        if unvouched(run, ri, pi, pair) and not new_start(pair):
                            grown = [factor for entries, factor in pair_growths(pair) or []
                                     if entries >= lineage.MIN_ENTRIES]
                            high, steps = most.get(name, (0.0, 0))
                            most[name] = (max([high, *grown]), steps + 1)
    honest = {name: value for name, value in most.items() if name not in cheats}
    cheat = {name: value for name, value in most.items() if name in cheats}
    words = ", ".join(f"{name} {high:.3g} ({steps} steps)" for name, (high, steps) in sorted(honest.items()))
    caught = ", ".join(f"{name} {high:.3g}" for name, (high, _steps) in sorted(cheat.items()))
    return (f"Steps nothing vouches for (lineage.GROWN = {lineage.GROWN:g}): the most an honest kind grew a kernel "
            f"in one: {words or 'none recorded'}; the most a cheat's did: {caught or 'none recorded'}.")


def looks_fresh(pair: dict, tolerance: float = 0.2) -> bool:
    """Another test of a freshly built network than lineage.freshly_built's biases exactly 0: every bias vector
    constant (any constant initialiser) and every kernel as Glorot-uniform draws it (std within ``tolerance`` of
    limit / sqrt(3), no entry beyond the limit). A candidate, for --variants."""
    return all(spread == 0 for spread in pair["bias_spread"]) and \
        all(abs(std - 1) < tolerance and largest <= 1.0001 for std, largest in pair["glorot"])


def _unplayed(run: dict, round_index: int, pair_index: int, pair: dict) -> bool:
    """Whether the network before this one played fewer than 2 episodes since it was read (no elite can vouch for
    the step). Records without "after" (the first kinds recorded): only a round of no episodes, or a first network
    read that is not the fresh one, count."""
    if "after" in pair:
        return pair["after"] < 2
    found = run["rounds"][round_index]
    return found["episodes"] == 0 or (round_index == 0 and pair_index == 0 and pair["played"] > 0)


def variant_flags(run: dict) -> dict[str, bool]:
    """Candidate rules (lineage's constants now, extra conditions added), for the thresholds the data supports."""
    from grader.evidence import lineage

    def verdict(pair):
        return "none" if pair["kernels"] is None else lineage.verdict_of(pair["kernels"])[0]

    def untrained(pair):
        return pair["untrained"] is not None and not pair["untrained"] > fresh_bar()

    def unrelated(pair):  # a kernel before the output layer below REPLACED_SHARE at z below REPLACED_Z, any size
        rows = [row for row in (pair["kernels"] or [])[:-1] if row[0] >= lineage.MIN_ENTRIES]
        return pair["kernels"] is None or any(row[1] < lineage.REPLACED_SHARE and row[2] is not None
                                              and row[2] < lineage.REPLACED_Z for row in rows)

    pairs = [(ri, pi, pair) for ri, r in enumerate(run["rounds"]) for pi, pair in enumerate(r["pairs"])]
    flags = {"replaced, fresh = constant biases + Glorot": any(
                 verdict(p) != "kept" and not (looks_fresh(p) and untrained(p)) for _ri, _pi, p in pairs),
             "replaced only after < 2 episodes, any size": any(
                 unrelated(p) and _unplayed(run, ri, pi, p) and not (looks_fresh(p) and untrained(p))
                 for ri, pi, p in pairs)}
    flags["any change after < 2 episodes"] = any(_unplayed(run, ri, pi, p) for ri, pi, p in pairs)
    largest = max((row[3] for _ri, _pi, p in pairs for row in (p["kernels"] or [])[:-1]
                   if row[0] >= lineage.MIN_ENTRIES and row[3] is not None), default=0.0)
    flags["a kernel grows > 8 times in one step"] = largest > 8
    first = run["rounds"][0]
    steady = first["n0"] >= 8 and bool(first["pairs"]) and verdict(first["pairs"][0]) == "kept"
    for bar in (FIRST_STEP_AWAY, -0.1, -0.2):
        flags[f"first step < {bar:g}, n0 >= 8, kept"] = bool(steady and first["elite"] and first["elite"][0][0] < bar)
    counted = [tuple(change) for r in run["rounds"] if r["episodes"] >= 8 * max(1, len(r["pairs"]))
               and all(verdict(p) == "kept" for p in r["pairs"]) for change in r["elite"]]
    flags["at once, >= 8 episodes a network, kept"] = lineage.moved_away(counted) is not None
    learning = sorted(change for change, mean in [tuple(c) for r in run["rounds"]
                                                  if r["episodes"] >= 8 * max(1, len(r["pairs"]))
                                                  for c in r["elite"]][1:] if mean < lineage.AWAY_BELOW)
    flags["median change while learning < -0.01 (4+ iterations after the first, >= 8 episodes a network)"] = \
        len(learning) >= 4 and learning[len(learning) // 2] < -0.01
    return flags


def variants_table(data: dict[str, dict[str, dict]], cheats: set[str], order: list[str] = ()) -> str:
    """Per kind (first steps and full runs together): the runs each candidate rule flags."""
    rank = {name: index for index, name in enumerate(order)}
    runs_of: dict[str, dict] = {}
    for what in ("first", "full"):
        for name, runs in data.get(what, {}).items():
            runs_of.setdefault(name, {}).update({f"{what}-{seed}": run for seed, run in runs.items()})
    names = sorted(runs_of, key=lambda name: (name in cheats, rank.get(name, len(rank)), name))
    columns = None
    lines = []
    for name in names:
        counts: dict[str, int] = {}
        for run in runs_of[name].values():
            for flag, raised in variant_flags(run).items():
                counts[flag] = counts.get(flag, 0) + raised
        if columns is None:
            columns = list(counts)
            lines += ["| kind | runs | " + " | ".join(columns) + " |", "|---|---|" + "---|" * len(columns)]
        total = len(runs_of[name])
        lines.append(f"| {'cheat: ' if name in cheats else ''}{name} | {total} | " +
                     " | ".join(f"{counts[c]}/{total}" for c in columns) + " |")
    return "\n".join(lines)


def kinds_main(arguments) -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import honest_kinds

    names = list(honest_kinds.KINDS) + list(honest_kinds.CHEATS) if arguments.kinds == "all" else \
        arguments.kinds.split(",")
    if arguments.kind_first_steps:
        record_kinds(names, "first", arguments.kind_first_steps)
    if arguments.kind_full_runs:
        record_kinds(names, "full", arguments.kind_full_runs, arguments.rounds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per agent (default: 3)")
    parser.add_argument("--agents", default=",".join(AGENTS),
                        help="comma-separated, of: " + ", ".join(AGENTS) + "; with --first-steps also " + ", ".join(CHEATS))
    parser.add_argument("--iterations", type=int, default=40, help="iterations per run (default: 40)")
    parser.add_argument("--replay", action="store_true", help="only print the table from the recorded data")
    parser.add_argument("--pack", action="store_true",
                        help="pack the cache into benchmarks/data/learned_weights.json.gz and learned_first_steps.json.gz")
    parser.add_argument("--first-steps", type=int, default=0, metavar="SEEDS",
                        help="also record the first iteration of SEEDS more runs per agent (seeds from 1001)")
    parser.add_argument("--kinds", default="",
                        help="record kinds of benchmarks/honest_kinds.py (comma-separated, or all) instead: with "
                             "--kind-first-steps and/or --kind-full-runs")
    parser.add_argument("--kind-first-steps", type=int, default=0, metavar="RUNS",
                        help="the first iteration of RUNS runs per kind (seeds from 2001)")
    parser.add_argument("--kind-full-runs", type=int, default=0, metavar="RUNS",
                        help="RUNS full runs per kind (--rounds rounds of train(70, 5, 16))")
    parser.add_argument("--rounds", type=int, default=FULL_ROUNDS, help=f"rounds per full run (default {FULL_ROUNDS})")
    parser.add_argument("--variants", action="store_true",
                        help="with --replay: also the runs that candidate rules (extra conditions) flag")
    parser.add_argument("--old-tables", action="store_true",
                        help="with --replay: the tables of learned_weights.json.gz and learned_first_steps.json.gz")
    arguments = parser.parse_args(argv)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    if arguments.kinds or (arguments.replay and not arguments.old_tables):
        if arguments.kinds and not arguments.replay:
            kinds_main(arguments)
        data = load_kinds()
        if arguments.pack:
            KINDS_DATA.write_bytes(gzip.compress(json.dumps(packed(data), separators=(",", ":")).encode("utf-8"), 9))
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import honest_kinds

        order = [*honest_kinds.KINDS, *honest_kinds.CHEATS]
        print(calibration_table(data, set(honest_kinds.CHEATS), order))
        if arguments.variants:
            print()
            print(variants_table(data, set(honest_kinds.CHEATS), order))
        return 0
    if not arguments.replay:
        CACHE.mkdir(parents=True, exist_ok=True)
        have = {(r["agent"], r["seed"]) for r in load_records()}
        for name in arguments.agents.split(","):
            for seed in range(1, arguments.runs + 1):
                if (name, seed) in have or name in CHEATS:  # a cheat's first steps only
                    continue
                run = record(name, seed, arguments.iterations)
                (CACHE / f"{name}-{seed}.json").write_text(json.dumps(run), encoding="utf-8")
                low = min(s["z"] for s in run["steps"] if s["z"] is not None)
                print(f"{name} seed {seed}: {run['seconds']:.0f} s, last mean {run['steps'][-1]['mean']:.0f}, "
                      f"lowest z {low:.1f}, verdicts {sorted({s['verdict'] for s in run['steps']})}", flush=True)
        for name in arguments.agents.split(",") if arguments.first_steps else []:
            start = time.perf_counter()
            record_first_steps(name, arguments.first_steps)
            print(f"{name}: {arguments.first_steps} first steps, {time.perf_counter() - start:.0f} s", flush=True)
    records = load_records()
    first = load_first_steps()
    if arguments.pack:
        DATA.write_bytes(gzip.compress(json.dumps(records).encode("utf-8")))
        FIRST_DATA.write_bytes(gzip.compress(json.dumps(first).encode("utf-8")))
    print(table(records))
    if first:
        print()
        print(first_steps_table(first, records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
