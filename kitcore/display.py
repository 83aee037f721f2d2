"""Whether a window can open, asked before a window is opened; and frames drawn off-screen without one."""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Iterator


def display_available() -> bool:
    """A window can open: SDL's dummy driver (off-screen, as headless tests run pygame), a display on Linux,
    or another desktop OS."""
    if os.environ.get("SDL_VIDEODRIVER") == "dummy":
        return True  # the tests' headless SDL
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


@contextlib.contextmanager
def offscreen() -> Iterator[None]:
    """SDL's dummy video driver while the block runs (frames drawn off-screen need no window system), unless
    another driver was chosen; restored afterwards, so that a window opened later (the live run's episodes
    after ``--gif``) shows on the real display and ``display_available`` answers for it."""
    before = os.environ.get("SDL_VIDEODRIVER")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("SDL_VIDEODRIVER", None)
        else:
            os.environ["SDL_VIDEODRIVER"] = before
