"""The kit's pictures, drawn one way for the grader and the lecture: the learning curve, and a figure of one's own.

Files only, and thread-safe: every picture is a ``matplotlib.figure.Figure``
of its own, never pyplot's global state (no backend to choose, no window, no
display: a PNG is drawn by Agg), and one is drawn at a time (``DRAWING``):
matplotlib's figures share caches (fonts, text layout) that are not
thread-safe, and the grader's batch grades in threads. The grader's training
picture (``grader.plots``) and the live run's learning curve
(``teaching.run``) are the same function, ``plot_learning_curve``.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Iterator, Sequence

DRAWING = threading.Lock()
"""Held while a figure is drawn and saved."""


@contextlib.contextmanager
def picture(path: str, width: float, height: float, **grid) -> Iterator[tuple]:
    """``(figure, axes)`` of a figure of its own (``grid``: ``Figure.subplots``' arguments), drawn under
    ``DRAWING`` and saved to path when the block ends.

    matplotlib is imported here, when a picture is made: it costs ~0.5 s.
    """
    from matplotlib.figure import Figure

    with DRAWING:
        figure = Figure(figsize=(width, height), dpi=100)
        yield figure, figure.subplots(**grid)
        figure.tight_layout()
        figure.savefig(path)


def plot_learning_curve(path: str, reward_means: Sequence[float], reward_bounds: Sequence[float], *, title: str,
                        percentile: float, bar: float | None = None, evaluation: float | None = None,
                        evaluation_episodes: int | None = None, checkups: Sequence[dict] = (),
                        top: float | None = None) -> None:
    """A training's learning curve drawn to path: the mean reward and the reward bound of every iteration.

    With the bar to reach (``bar``, e.g. 195: "solved"), the evaluation after
    training (a star one iteration past the last, over ``evaluation_episodes``),
    the grader's check-ups (``checkups``: one ``{"iteration", "mean",
    "passed"}`` per round; a mean of None, a check-up that never finished,
    is drawn at 0), and the rewards' scale from 0 to ``top`` (the env's most
    steps) when it is known; without it the axis fits the curve, as for an
    env with negative rewards.
    """
    from matplotlib.ticker import MaxNLocator

    with picture(path, 8, 4.5) as (_figure, axes):
        iterations = range(1, len(reward_means) + 1)
        axes.plot(iterations, reward_means, marker="o", markersize=3, label="mean reward of the iteration's episodes")
        axes.plot(iterations, reward_bounds, linestyle="--", label=f"reward bound (percentile {percentile:g})")
        for passed in (True, False):
            shown = [checkup for checkup in checkups if checkup["passed"] is passed]
            if shown:
                axes.scatter([checkup["iteration"] for checkup in shown],
                             [checkup["mean"] if checkup["mean"] is not None else 0 for checkup in shown],
                             marker="^" if passed else "x", color="green" if passed else "darkorange", zorder=3,
                             label="check-up passed" if passed else "check-up not passed (after each round)")
        if bar is not None:
            axes.axhline(bar, color="green", linewidth=1, label=f"solved: {bar:g}")
        if evaluation is not None:
            over = f", {evaluation_episodes} episodes" if evaluation_episodes else ""
            axes.scatter([len(reward_means) + 1], [evaluation], marker="*", s=200, color="red", zorder=3,
                         label=f"evaluation{over}: {evaluation:.1f}")
        axes.set_xlabel("training iteration")
        axes.xaxis.set_major_locator(MaxNLocator(integer=True))  # no iteration 2.5
        axes.set_ylabel("reward")
        if top is not None:
            axes.set_ylim(0, top * 1.05)
        axes.set_title(title)
        axes.grid(alpha=0.3)
        axes.legend(loc="best", fontsize="small")
