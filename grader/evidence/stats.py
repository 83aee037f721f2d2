"""The statistics behind the grader's tolerances."""

from __future__ import annotations

import dataclasses
import math


def hoeffding_tolerance(draws: int, false_fail: float) -> float:
    """The deviation t with P(|frequency - p| >= t) <= false_fail for ``draws`` independent draws.

    Hoeffding's inequality: P(|mean - p| >= t) <= 2 exp(-2 n t^2), for any p.
    It needs no normal approximation, so it holds for small p and small n.
    """
    return math.sqrt(math.log(2.0 / false_fail) / (2.0 * draws))


def normal_quantile(p: float) -> float:
    """z with P(Z <= z) = p for a standard normal Z (NormalDist of the standard library)."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(p)


def mean_interval(returns) -> tuple[float, float]:
    """(mean, half-width of its 95 % confidence interval) of the returns (normal approximation, sample deviation)."""
    values = [float(value) for value in returns]
    count = len(values)
    mean = sum(values) / count
    if count < 2:
        return mean, float("inf")
    variance = sum((value - mean) ** 2 for value in values) / (count - 1)
    return mean, 1.96 * math.sqrt(variance / count)


@dataclasses.dataclass(frozen=True)
class MeanTest:
    """A sequential test on the true mean of a policy's episode returns, bounded in [0, top].

    Episodes are played in ``stages`` (totals so far); after each stage:

    - pass when the mean so far is at least ``bar`` and rules out a true mean of ``low`` or less;
    - fail when it is below ``bar`` and rules out a true mean of ``high`` or more;
    - at the last stage, the mean decides: pass when it is at least ``bar``.

    "Rules out" uses the largest variance a return in [0, top] can have at that true mean (low·(top - low)),
    never the sample's, so a sample without a failed episode says nothing it cannot: a policy whose true mean
    is ``low`` passes with probability at most ``pass_error``, one whose true mean is ``high`` fails with
    probability at most ``fail_error`` (each error split evenly over the stages, normal approximation of the
    mean; benchmarks/checkup_rules.py --full-rule measures both on recorded policies). Between ``low`` and
    ``high``, the decision follows the estimate.
    """

    low: float
    high: float
    bar: float
    pass_error: float
    fail_error: float
    stages: tuple[int, ...]
    first_fail: int = 0
    """The fewest episodes that may fail early: a return of 0 or 200 is far from normal at a true mean of 197
    (one fall in 70), and 100 episodes overstate the falls often enough to break fail_error."""
    top: float = 200.0

    def decide(self, returns) -> bool | None:
        """True (pass), False (fail) or None (play the next stage) for the returns played so far."""
        count = len(returns)
        mean = math.fsum(returns) / count
        looks = len(self.stages)
        if mean >= self.bar:
            spread = math.sqrt(self.low * (self.top - self.low) / count)
            if (mean - self.low) / spread >= normal_quantile(1 - self.pass_error / looks):
                return True
        elif count >= self.first_fail:
            spread = math.sqrt(self.high * (self.top - self.high) / count)
            if (self.high - mean) / spread >= normal_quantile(1 - self.fail_error / looks):
                return False
        if count >= self.stages[-1]:
            return mean >= self.bar
        return None

    def next_stage(self, played: int) -> int:
        """How many episodes the next stage adds to the ``played`` ones."""
        return next(stage for stage in self.stages if stage > played) - played
