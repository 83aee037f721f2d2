"""The numbers behind the verdicts: solved's partial points and the frequency test's tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grader.checks.solved import PARTIAL_SHARE, solved_score
from grader.checks.training import SOLVED_BAR
from grader.evidence.stats import hoeffding_tolerance


@pytest.mark.parametrize("mean, points", [
    (195.0, 25), (200.0, 25), (194.9, 17.4), (110.0, 8.7), (25.0, 0.0), (10.0, 0.0),
])
def test_solved_score(mean, points):
    assert solved_score(mean, 25) == pytest.approx(points)


def test_below_the_bar_at_most_the_partial_share():
    means = np.linspace(0, SOLVED_BAR - 1e-9, 500)
    scores = [solved_score(mean, 25) for mean in means]
    assert max(scores) <= 25 * PARTIAL_SHARE
    assert scores == sorted(scores)  # never fewer points for a better mean


def test_hoeffding_tolerance_is_the_bound_solved_for_t():
    tolerance = hoeffding_tolerance(1000, 1e-6)
    assert 2 * math.exp(-2 * 1000 * tolerance ** 2) == pytest.approx(1e-6)
    assert hoeffding_tolerance(4000, 1e-6) == pytest.approx(tolerance / 2)


def test_hoeffding_tolerance_holds_empirically():
    """Over 2000 batches of 300 fair coin flips, the bound for 1e-2 is exceeded about as rarely as it says.

    Hoeffding's bound is loose: the true rate is far below 1e-2. With 2000
    batches, more than 1 % exceeding it (over 20) would be a bug, not chance:
    at a true rate of 1e-3, P(more than 20 of 2000) < 1e-9 (binomial tail).
    """
    rng = np.random.default_rng(0)
    tolerance = hoeffding_tolerance(300, 1e-2)
    frequencies = rng.integers(0, 2, size=(2000, 300)).mean(axis=1)
    assert (np.abs(frequencies - 0.5) >= tolerance).sum() <= 20


def test_the_evaluations_test_keeps_its_stated_error_rates_on_the_worst_returns():
    """A network of true mean 197 fails at most 0.1 % of the time, one of 192 passes at most 1 %: simulated on
    the returns with the largest variance at that mean (each episode 200 or 0), the worst case of the test."""
    import numpy as np

    from grader.checks.solved import FINAL_TEST

    rng = np.random.default_rng(0)

    def passes(true_mean: float, runs: int) -> float:
        decided = []
        for _ in range(runs):
            returns = np.where(rng.random(FINAL_TEST.stages[-1]) < true_mean / 200, 200.0, 0.0)
            played = 0
            while True:
                played += FINAL_TEST.next_stage(played)
                verdict = FINAL_TEST.decide(returns[:played])
                if verdict is not None:
                    decided.append(verdict)
                    break
        return float(np.mean(decided))

    assert passes(192.0, 1000) <= 0.01 + 0.008  # 1 % and the simulation's own noise (3 standard errors)
    assert passes(197.0, 1000) >= 1 - 0.004
    assert FINAL_TEST.decide([200.0] * 100) is None  # 100 episodes without a fall cannot rule out a mean of 192
    assert FINAL_TEST.decide([200.0] * 400) is True and FINAL_TEST.decide([180.0] * 100) is None and FINAL_TEST.decide([180.0] * 800) is False
