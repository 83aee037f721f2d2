"""The arithmetic of benchmarks/checkup_rules.py's replay and benchmarks/learned_weights.py's fitted rates.

No training and no TensorFlow: the replay runs on made-up pools, the fits on made-up samples.
"""

from __future__ import annotations

import base64
import importlib.util
import math
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def checkup_rules():
    return load("checkup_rules")


@pytest.fixture(scope="module")
def learned_weights():
    return load("learned_weights")


def packed(returns) -> str:
    return base64.b64encode(zlib.compress(np.asarray(returns, dtype=np.uint8).tobytes(), 9)).decode()


def test_a_pool_of_800_splits_into_a_check_ups_half_and_an_evaluations_half(checkup_rules):
    pool = np.arange(800, dtype=float)
    checkup, evaluation, independent = checkup_rules.split_pool(pool)
    assert independent and list(checkup) == list(range(400)) and list(evaluation) == list(range(400, 800))
    old = np.arange(400, dtype=float)
    checkup, evaluation, independent = checkup_rules.split_pool(old)
    assert not independent and checkup is old and evaluation is old


def test_without_a_passed_check_up_the_replay_evaluates_the_best_check_ups_network(checkup_rules):
    # 20 iterations (4 rounds): the network reaches 197 at round 2 (iteration 10), then falls to 190; no
    # check-up is ever ready (197.5 and clear of 195.5), and the evaluation plays iteration 10's pool.
    levels = [100.0] * 5 + [197.0] * 5 + [190.0] * 10
    run = {"train_means": levels, "pools": [packed([level] * 800) for level in levels]}
    outcome = checkup_rules.replay_full(run, run, "textbook", np.random.default_rng(0))
    assert not outcome["passed_checkup"] and outcome["independent"]
    assert outcome["pool_mean"] == 197.0 and outcome["lose"] == 0.0  # the last network (190) would lose


def test_the_normal_tail_and_its_bound(learned_weights):
    rng = np.random.default_rng(1)
    values = list(rng.normal(0.0, 1.0, 2000))
    point, bound = learned_weights.normal_tail(values, -2.0)
    assert point == pytest.approx(0.02275, rel=0.15)  # Φ(-2)
    assert point < bound < 0.035
    # a transform changes the scale it is fitted on, not the event
    logged = learned_weights.normal_tail([math.exp(v) for v in values], math.exp(-2.0), math.log)
    assert logged[0] == pytest.approx(point)


def test_the_margin_is_below_0_only_where_both_share_and_z_are_under_their_bars(learned_weights):
    far = [(0.9 + 0.01 * i, -1.0 - 0.01 * i) for i in range(50)]  # every step keeps 90 % at a z near -1
    assert learned_weights.margin_tail(far, -7.0) < 1e-6
    near = far + [(0.2, -8.0)]  # one step under both bars
    assert learned_weights.margin_tail(near, -7.0) > learned_weights.margin_tail(far, -7.0)
