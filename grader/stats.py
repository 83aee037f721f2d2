"""The statistics behind the grader's tolerances."""

from __future__ import annotations

import math


def hoeffding_tolerance(draws: int, false_fail: float) -> float:
    """The deviation t with P(|frequency - p| >= t) <= false_fail for ``draws`` independent draws.

    Hoeffding's inequality: P(|mean - p| >= t) <= 2 exp(-2 n t^2), for any p.
    It needs no normal approximation, so it holds for small p and small n.
    """
    return math.sqrt(math.log(2.0 / false_fail) / (2.0 * draws))
