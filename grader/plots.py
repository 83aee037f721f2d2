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
    from matplotlib.ticker import MaxNLocator

    with picture(path, 7, 3.5) as (_figure, axes):
        axes.bar(edges[:-1], counts, width=np.diff(edges), align="edge", edgecolor="white")
        axes.set_xticks(edges)
        axes.yaxis.set_major_locator(MaxNLocator(integer=True))  # submissions are counted whole: no 0.2 of one
        axes.set_xlabel(f"total points (of {maximum:g})")
        axes.set_ylabel("submissions")
        axes.set_title(title)
        axes.grid(alpha=0.3, axis="y")


def plot_designs(path: str, panels: dict[str, list[tuple[float, float | None]]], scales: dict[str, str]) -> None:
    """The class's designs: the iterations to the first passing check-up against each design choice (one panel
    per choice, the same iterations axis); a submission that passed none is a cross on the "not solved" line."""
    _saved(path, lambda file: _plot_designs(file, panels, scales))


def _plot_designs(path, panels: dict, scales: dict) -> None:
    from matplotlib.ticker import MaxNLocator

    solved = [y for found in panels.values() for _x, y in found if y is not None]
    ceiling = (max(solved) if solved else 10) * 1.2 + 1
    with picture(path, 4 * len(panels), 3.6, ncols=len(panels), sharey=True, squeeze=False) as (_figure, axes):
        for axis, (words, found) in zip(axes[0], panels.items()):
            done = [(x, y) for x, y in found if y is not None]
            missed = [x for x, y in found if y is None]
            if done:
                axis.scatter(*zip(*done), color="tab:blue", zorder=3, label="passed a check-up")
            if missed:
                axis.scatter(missed, [ceiling] * len(missed), marker="x", color="tab:red", zorder=3,
                             label="passed none")
            if found:
                axis.set_xscale(scales.get(words, "linear"), **({"linthresh": 1} if scales.get(words) == "symlog"
                                                                else {}))
            axis.set_xlabel(words)
            axis.grid(alpha=0.3)
            axis.axhline(ceiling, color="tab:red", linewidth=0.5, alpha=0.4)
        axes[0][0].set_ylabel("iterations to the first passing check-up")
        axes[0][0].yaxis.set_major_locator(MaxNLocator(integer=True))
        axes[0][0].set_ylim(0, ceiling * 1.08)
        axes[0][0].text(0.01, ceiling, "not solved", transform=axes[0][0].get_yaxis_transform(), va="bottom",
                        fontsize="small", color="tab:red")
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:
            axes[0][-1].legend(handles, labels, loc="best", fontsize="small")
