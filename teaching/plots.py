"""The pictures of a live run: the learning curve, and the sweep's comparison.

Files only (matplotlib's Agg backend), so they work with and without a display.
"""

from __future__ import annotations

import numpy as np

from grader.plots import pyplot


def plot_learning_curve(path: str, reward_means, reward_bounds, threshold, eval_mean: float | None, title: str) -> None:
    """Mean reward and reward bound per iteration, the solved line, and the evaluation."""
    plt = pyplot()
    figure, axes = plt.subplots(figsize=(8, 4.5), dpi=100)
    iterations = np.arange(1, len(reward_means) + 1)
    axes.plot(iterations, reward_means, marker="o", label="mean reward of the batch")
    axes.plot(iterations, reward_bounds, marker=".", linestyle="--", label="reward bound (percentile)")
    if threshold is not None:
        axes.axhline(threshold, color="green", linewidth=1, label=f"solved: {threshold:g}")
    if eval_mean is not None:
        axes.scatter([len(reward_means) + 1], [eval_mean], marker="*", s=200, color="red", zorder=3,
                     label=f"evaluation, 100 episodes: {eval_mean:.1f}")
    axes.set_xlabel("iteration")
    axes.set_ylabel("reward")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def plot_sweep(path: str, rows: list[dict], arguments) -> None:
    """Median seconds to solve per setting, coloured by how many seeds solved."""
    plt = pyplot()
    labels = [f"h{r['hidden']} e{r['episodes']} p{r['percentile']:g}" for r in rows]
    shares = [r["solved"] / r["runs"] for r in rows]
    figure, (time_axes, eval_axes) = plt.subplots(1, 2, figsize=(11, 0.35 * len(rows) + 1.8), dpi=100, sharey=True)
    colours = plt.cm.RdYlGn(shares)
    positions = np.arange(len(rows))
    time_axes.barh(positions, [r["seconds"] for r in rows], color=colours, edgecolor="black", linewidth=0.5,
                   hatch=[("//" if r["capped"] else "") for r in rows])
    time_axes.set_yticks(positions, labels)
    time_axes.invert_yaxis()
    time_axes.set_xlabel("median training seconds (hatched: some runs hit the cap)")
    eval_axes.barh(positions, [r["eval_mean"] for r in rows], color=colours, edgecolor="black", linewidth=0.5)
    eval_axes.axvline(195, color="green", linewidth=1)
    eval_axes.set_xlabel("median evaluation mean (100 episodes); colour: share of seeds solved")
    figure.suptitle("h = hidden units, e = episodes per iteration, p = percentile")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
