"""The sweep's picture: every setting's median time to solve and evaluation, side by side.

The live run's learning curve is the kit's one learning-curve plotter,
``kitcore.plots.plot_learning_curve`` (the grader draws its training picture
with it too). Like it, this is a figure of its own drawn under
``kitcore.plots.DRAWING``, never pyplot's global state: files only, with and
without a display.
"""

from __future__ import annotations

import numpy as np

from kitcore.plots import picture


def plot_sweep(path: str, rows: list[dict], *, bar: float | None, evaluation_episodes: int) -> None:
    """Median seconds to solve per setting, coloured by how many seeds solved, beside the median evaluation and
    the bar it is judged against (none for an env without a threshold)."""
    import matplotlib

    labels = [f"h{r['hidden_units']} e{r['episodes']} p{r['percentile']:g}" for r in rows]
    colours = matplotlib.colormaps["RdYlGn"]([r["solved"] / r["runs"] for r in rows])
    positions = np.arange(len(rows))
    with picture(path, 11, 0.35 * len(rows) + 1.8, ncols=2, sharey=True) as (figure, (time_axes, eval_axes)):
        time_axes.barh(positions, [r["seconds"] for r in rows], color=colours, edgecolor="black", linewidth=0.5,
                       hatch=[("//" if r["capped"] else "") for r in rows])
        time_axes.set_yticks(positions, labels)
        time_axes.invert_yaxis()
        time_axes.set_xlabel("median training seconds (hatched: some runs hit the cap)")
        eval_axes.barh(positions, [r["eval_mean"] for r in rows], color=colours, edgecolor="black", linewidth=0.5)
        if bar is not None:
            eval_axes.axvline(bar, color="green", linewidth=1)
        eval_axes.set_xlabel(f"median evaluation mean ({evaluation_episodes} episodes); colour: share of seeds solved")
        figure.suptitle("h = hidden units, e = episodes per iteration, p = percentile")
