"""argparse types the grader's and the lecture's command lines share: a positive number, of a kind.

Each command keeps the words its users see: ``what`` is what the refusal says the value must be, and the
switches below keep each caller's way with the text that is no number at all (its own words, or argparse's
"invalid NAME value") and with infinity.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable


def positive(kind: type = float, what: str = "a positive number", *, finite: bool = True, name: str | None = None,
             refuse_unreadable: bool = False, echo: bool = True) -> Callable[[str], int | float]:
    """An argparse type that reads a positive ``kind`` (int or float) and refuses the rest in one line,
    ``must be WHAT, got TEXT`` (without ``, got TEXT`` when ``echo`` is false).

    ``finite``: infinity is refused too (NaN always is). ``refuse_unreadable``: text that ``kind`` cannot read
    gets the same refusal; otherwise its ValueError reaches argparse, which says "invalid NAME value: 'TEXT'",
    NAME being ``name`` (by default ``positive_int`` or ``positive_float``)."""

    def read(text: str):
        try:
            value = kind(text)
        except ValueError:
            if not refuse_unreadable:
                raise
            value = math.nan
        if not (value > 0 and (math.isfinite(value) or not finite)):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text}" if echo else f"must be {what}")
        return value

    read.__name__ = read.__qualname__ = name or f"positive_{kind.__name__}"
    return read
