"""The arithmetic of benchmarks/learned_weights.py's calibration replay (--replay): the 95 % bound on a rate and the
counting of flagged runs, on tiny made-up records. No training and no TensorFlow."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def learned_weights():
    import grader.evidence.lineage  # noqa: F401  (numpy only: the replay calls it by name)

    spec = importlib.util.spec_from_file_location("learned_weights", ROOT / "benchmarks" / "learned_weights.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.fresh_bar = lambda: 150.0  # grader.checks.training.FRESH_BAR, without importing the checks (slow here)
    return module


def binomial_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k + 1))


def test_the_bound_is_the_exact_clopper_pearson_one_also_when_none_is_flagged(learned_weights):
    bound, how = learned_weights.upper_bound(0, 30)
    assert how == "Clopper-Pearson" and bound == pytest.approx(1 - 0.05 ** (1 / 30)) and bound < 3 / 30
    assert binomial_cdf(0, 30, bound) == pytest.approx(0.05)  # no run flagged has a 5 % chance at the bound
    assert learned_weights.upper_bound(0, 2)[0] == pytest.approx(1 - 0.05 ** 0.5)  # 77.6 %, where 3/n is over 1
    bound, how = learned_weights.upper_bound(1, 30)
    assert how == "Clopper-Pearson" and bound == pytest.approx(0.1487, abs=5e-4)
    assert binomial_cdf(1, 30, bound) == pytest.approx(0.05, abs=1e-6)  # the p at which seeing <= 1 is 5 %
    assert learned_weights.upper_bound(5, 5) == (1.0, "Clopper-Pearson")
    assert learned_weights.upper_bound(3, 300)[0] < learned_weights.upper_bound(3, 30)[0]


def pair(share: float, z: float, size: float = 1.0, bias: float = 0.0, untrained: float | None = None,
         after: int = 16, constant: bool = True) -> dict:
    """A recorded step: its kernels' (entries, share, z, size), the biases, the episodes the network before it played
    since it was read (``after``), whether every bias vector is one constant."""
    return {"kernels": [[512, share, z, size], [256, 0.0, -30.0, 1.0]], "bias": [bias, bias], "untrained": untrained,
            "after": after, "bias_spread": [0.0 if constant else 0.1] * 2}


def run(pairs: list[dict], elite: list[list[float]], n0: int = 16, labels: dict | None = None) -> dict:
    found = {"pairs": pairs, "elite": elite, "n0": n0, "episodes": 16 * max(1, len(pairs))}
    return {"rounds": [found if labels is None else {**found, "labels": labels}]}


def own(other: int = 0) -> dict:
    """A round's fits as the child's watch counts them (grader.checks.trainee.FitWatch)."""
    return {"calls": 4, "matched": 400, "other": other, "shifted": 0}


def test_each_flag_is_counted_per_run_with_the_rule_s_own_functions(learned_weights):
    kept = run([pair(0.9, -1.0)], [[0.02, 20.0]], labels=own())
    vouched = run([pair(0.1, -15.0, constant=False)], [[0.02, 20.0]])  # a large step after 16 episodes: no flag
    replaced = run([pair(0.1, -15.0, after=0, constant=False)], [[0.02, 20.0]])  # nothing played before it
    shrunk = run([pair(0.1, -15.0, size=0.3, after=1, constant=False)], [[0.02, 20.0]])  # any size, one episode
    new_start = run([pair(0.0, -22.0, untrained=20.0, after=0)], [[0.02, 20.0]])  # constant biases, untrained
    constant_bias = run([pair(0.0, -22.0, bias=0.01, untrained=20.0, after=0)], [[0.02, 20.0]])  # a new start too
    first_step = run([pair(0.9, -1.0)], [[-0.2, 20.0]], labels=own())  # a first step lowering its elite: no flag now
    other_labels = run([pair(0.9, -1.0)], [[-0.2, 20.0]], labels=own(other=180))  # a teacher's labels, seen
    at_once = run([pair(0.9, -1.0)], [[0.02, 20.0], [-3.0, 40.0]])  # one iteration at once, while it learns
    balanced = run([pair(0.9, -1.0)], [[0.02, 20.0], [-3.0, 190.0]])  # ... but it balanced already
    runs = {"kept": kept, "vouched": vouched, "replaced": replaced, "shrunk": shrunk, "new start": new_start,
            "constant bias": constant_bias, "first step": first_step, "other labels": other_labels,
            "at once": at_once, "balanced": balanced}
    raised = {name: {flag for flag, up in learned_weights.run_flags(r).items() if up} for name, r in runs.items()}
    assert raised == {"kept": set(), "vouched": set(), "replaced": {"replaced", "any flag"},
                      "shrunk": {"replaced", "any flag"}, "new start": set(), "constant bias": set(),
                      "first step": set(), "other labels": {"other labels", "any flag"},
                      "at once": {"at once", "any flag"}, "balanced": set()}
    (name, totals, counts, judged), = learned_weights.calibration_rows(
        {"made up": {str(i): r for i, r in enumerate(runs.values())}})
    assert name == "made up"
    # the labels' flag is counted only on the runs recorded with the fits watched (3 of the 10 here)
    assert totals == {"replaced": 10, "at once": 10, "other labels": 3, "any flag": 10}
    assert counts == {"replaced": 2, "at once": 1, "other labels": 1, "any flag": 4}
    # what each rule had to judge at all: replaced, a network after fewer than 2 episodes that is no new start (the
    # replaced and the shrunk one); at once, an elite change of kept steps while learning (kept, shrunk: a shrunk
    # kernel is kept, first step, other labels, at once, balanced); other labels, a fitted label at an observation
    # played (the 3 watched runs)
    assert judged == {"replaced": 2, "at once": 6, "other labels": 3, "any flag": 7}


def test_the_table_gives_counts_bounds_and_catch_rates(learned_weights):
    honest = {str(i): run([pair(0.9, -1.0)], [[0.02, 20.0]], labels=own()) for i in range(30)}
    honest["99"] = run([pair(0.1, -15.0, after=0, constant=False)], [[0.02, 20.0]], labels=own())
    cheat = {str(i): run([pair(0.9, -1.0)], [[0.01, 20.0]], labels=own(other=50 if i < 3 else 0)) for i in range(4)}
    unwatched = {str(i): run([pair(0.9, -1.0)], [[0.02, 20.0]]) for i in range(5)}
    fitted = {str(i): run([pair(0.9, -1.0)], [], labels=own()) for i in range(5)}
    text = learned_weights.calibration_table({"first": {"honest": honest, "cheat": cheat, "old": unwatched,
                                                        "fitted": fitted},
                                              "full": {}}, {"cheat"})
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines()[2:]}
    assert "1/31 (≤ 14.4%)" in rows["honest (first iteration)"]  # replaced
    assert "0/31 (≤ 9.2%)" in rows["honest (first iteration)"]  # other labels: 1 - 0.05^(1/31)
    assert "caught 3/4 (75%)" in rows["cheat: cheat"]
    assert "not recorded" in rows["old (first iteration)"]  # recorded before the fits were watched
    # a learner whose every step follows its 16 episodes and is a fit on its own actions: neither weight flag has
    # anything to judge, so each can only be said never judged, not bounded
    assert rows["fitted (first iteration)"].count("never judged (5)") == 2
