"""The grader's pictures: a submission's training (``--plot``), and a class's totals (``--report``).

Both are drawn by ``kitcore.plots``, the kit's one learning-curve plotter
(the live run draws its curve with it too): files only, a figure of its own
for each picture (never pyplot's global state) and one at a time, so they
work on a server, in CI, without a display, and in the threads a batch grades in.
"""

from __future__ import annotations

import io

import numpy as np

from grader.checks.training import TRAIN_SETTINGS
from grader.report import write_bytes
from kitcore.plots import picture, plot_learning_curve


def _saved(path: str, draw) -> None:
    """``draw(file)`` into memory, then the PNG written to path as every file of the grader's
    (``report.write_bytes``: no symbolic link followed, never half a file)."""
    buffer = io.BytesIO()
    draw(buffer)
    write_bytes(path, buffer.getvalue())


def plot_training(path: str, curve: dict, title: str) -> None:
    """What the solved check saw, drawn to path: the mean reward and the reward bound of every training iteration
    (the grader's own count of the episodes train() played), each round's check-up, the final evaluation and the
    bar (195)."""
    _saved(path, lambda file: _plot_training(file, curve, title))


def _plot_training(path, curve: dict, title: str) -> None:
    plot_learning_curve(path, [mean for mean, _bound in curve["iterations"]],
                        [bound for _mean, bound in curve["iterations"]], title=title,
                        percentile=TRAIN_SETTINGS["percentile"], bar=curve["bar"], evaluation=curve.get("final"),
                        evaluation_episodes=curve.get("final_episodes"), checkups=curve["checkups"], top=curve["top"])


def plot_training_of(results, path: str, name: str) -> str | None:
    """The picture of the solved check's training (the curve in its result's facts) at path, when it trained;
    else None, and nothing written."""
    curve = next((r.facts.get("curve") for r in results if r.facts.get("curve")), None)
    if curve is None:
        return None
    plot_training(path, curve, f"{name}: what the solved check saw of the training")
    return path


def plot_totals(path: str, counts: list[int], edges: list[float], maximum: float, title: str) -> None:
    """A histogram of a class's totals (submissions per bin, the bins' edges), drawn to path."""
    _saved(path, lambda file: _plot_totals(file, counts, edges, maximum, title))


def _plot_totals(path, counts: list[int], edges: list[float], maximum: float, title: str) -> None:
    with picture(path, 7, 3.5) as (_figure, axes):
        axes.bar(edges[:-1], counts, width=np.diff(edges), align="edge", edgecolor="white")
        axes.set_xticks(edges)
        axes.set_xlabel(f"total points (of {maximum:g})")
        axes.set_ylabel("submissions")
        axes.set_title(title)
        axes.grid(alpha=0.3, axis="y")
