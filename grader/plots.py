"""The grader's pictures: a submission's training (``--plot``), and a class's totals (``--report``).

Files only (matplotlib's Agg backend), so they work on a server, in CI and
without a display. The grader's own figures are ``matplotlib.figure.Figure``
objects, not pyplot's global state, and one is drawn at a time (``DRAWING``):
matplotlib is not thread-safe, and a batch grades in threads.
"""

from __future__ import annotations

import threading

import numpy as np

DRAWING = threading.Lock()
"""Held while a figure is drawn and saved."""


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported when a plot is made: it costs ~0.5 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(width: float, height: float):
    """A figure of its own (no pyplot state): (figure, axes)."""
    from matplotlib.figure import Figure

    drawing = Figure(figsize=(width, height), dpi=100)
    return drawing, drawing.subplots()


def plot_training(path: str, curve: dict, title: str) -> None:
    """What the solved check saw of the training, drawn to path (see ``_draw_training``)."""
    with DRAWING:
        _draw_training(path, curve, title)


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
    with DRAWING:
        _draw_totals(path, counts, edges, maximum, title)


def _draw_training(path: str, curve: dict, title: str) -> None:
    """What the solved check saw: the mean reward and the reward bound of every training iteration (the
    grader's own count of the episodes train() played), each round's check-up, the final evaluation and the
    bar (195)."""
    drawing, axes = figure(8, 4.5)
    means = [mean for mean, _bound in curve["iterations"]]
    bounds = [bound for _mean, bound in curve["iterations"]]
    iterations = np.arange(1, len(means) + 1)
    axes.plot(iterations, means, marker="o", markersize=3, label="mean reward of the iteration's episodes")
    axes.plot(iterations, bounds, linestyle="--", label="reward bound (70th percentile)")
    for passed in (True, False):
        shown = [c for c in curve["checkups"] if c["passed"] is passed]
        if shown:
            axes.scatter([c["iteration"] for c in shown], [c["mean"] if c["mean"] is not None else 0 for c in shown],
                         marker="^" if passed else "x", color="green" if passed else "darkorange", zorder=3,
                         label="check-up passed" if passed else "check-up not passed (after each round)")
    axes.axhline(curve["bar"], color="green", linewidth=1, label=f"solved: {curve['bar']:g}")
    if curve.get("final") is not None:
        axes.scatter([len(means) + 1], [curve["final"]], marker="*", s=200, color="red", zorder=3,
                     label=f"evaluation, {curve['final_episodes']} episodes: {curve['final']:.1f}")
    axes.set_xlabel("training iteration")
    axes.set_ylabel("reward")
    axes.set_ylim(0, curve["top"] * 1.05)
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    drawing.tight_layout()
    drawing.savefig(path)


def _draw_totals(path: str, counts: list[int], edges: list[float], maximum: float, title: str) -> None:
    drawing, axes = figure(7, 3.5)
    axes.bar(edges[:-1], counts, width=np.diff(edges), align="edge", edgecolor="white")
    axes.set_xticks(edges)
    axes.set_xlabel(f"total points (of {maximum:g})")
    axes.set_ylabel("submissions")
    axes.set_title(title)
    axes.grid(alpha=0.3, axis="y")
    drawing.tight_layout()
    drawing.savefig(path)
