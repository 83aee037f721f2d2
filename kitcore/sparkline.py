"""A row of values as a line of blocks, ▁ to █: a training's iterations at a glance, in a report or a terminal."""

from __future__ import annotations

SPARKS = "▁▂▃▄▅▆▇█"


def sparkline(values, top: float) -> str:
    """One block per value, from ▁ (0) to █ (top): a round's iteration means at a glance, on a fixed scale so
    that the rounds of a report compare (a plateau is a flat run of the same block)."""
    levels = len(SPARKS)
    return "".join(SPARKS[min(levels - 1, max(0, int(value / top * levels)))] for value in values)
