"""What the class built: each submission's design beside how it learned under the grader's identical settings, the
designs grouped by what the lectorial's slides ask about, one picture and a few sentences to read out.

Each submission's design is what the grader recorded (``grader.evidence.design``,
in each results.json's ``extra_data.design``). Every group gets the same
training (rounds of ``train(percentile=70, num_iterations=5, num_episodes=16)``,
a check-up after each), so the number of iterations is not a design choice
here but what is measured: the iterations to the first check-up that passed.
What the slides ask ("increase the number of nodes and iterations") becomes:
how did the hidden units, the learning rate and the gradient steps per
iteration go with the iterations needed?

Submissions are "submission 1", "submission 2"... in the order of the table
(the fastest to solve first; then the best check-up of those that did not),
their names only with ``names`` (``--names``), so the section can go on the
projector.
"""

from __future__ import annotations

import hashlib
import os
import statistics

from grader.evidence.design import design_of
from grader.markup import markdown_cell

NOT_READ = "not read"
"""What the table says where the grader recorded nothing."""
FACTORS = (("hidden_units", "hidden units", "symlog"), ("learning_rate", "learning rate", "log"),
           ("steps_per_iteration", "gradient steps per iteration", "linear"))
"""(the design's key, its words, the picture's axis scale): what the designs are grouped by."""


def read(results) -> dict:
    """A grade's design, for results.json's ``extra_data.design`` ({} when nothing trained; never raises)."""
    return design_of(results)


def _order(entry: dict) -> tuple:
    design = entry["design"]
    solved = design.get("iterations_to_solve")
    best = design.get("best_checkup")
    name_key = hashlib.sha256(entry["name"].encode("utf-8")).hexdigest()  # stable, and tells nothing of the name
    return (solved is None, solved or 0, design.get("seconds_to_solve") or 0.0,
            -(best if best is not None else -1.0), name_key)


def labelled(rows: list[dict], names: bool = False) -> list[dict]:
    """The class's rows in the table's order, each {"label", "name", "design", "total", "max"}."""
    entries = [{"name": row["name"], "design": row.get("design") or {}, "total": row["total"], "max": row["max"]}
               for row in rows]
    entries.sort(key=_order)
    for number, entry in enumerate(entries, 1):
        entry["label"] = entry["name"] if names else f"submission {number}"
    return entries


def _number(value, unit: str = "") -> str:
    return NOT_READ if value is None else f"{value:g}{unit}"


def layers_text(design: dict) -> str:
    """'Dense 32 relu, Dense 2 softmax'."""
    layers = design.get("layers")
    if not layers:
        return NOT_READ
    return ", ".join(" ".join(str(part) for part in (layer["kind"], layer["units"], layer["activation"])
                              if part is not None) for layer in layers)


def optimizer_text(design: dict) -> str:
    optimizer = design.get("optimizer") or NOT_READ
    if design.get("schedule"):
        return f"{optimizer}, learning rate: {design['schedule']}"
    return f"{optimizer}, learning rate {_number(design.get('learning_rate'))}"


def learned_text(design: dict) -> str:
    """How it learned: the iterations and seconds to the first passing check-up, or how far it got."""
    if not design:
        return "did not train"
    if design.get("iterations_to_solve") is not None:
        seconds = design.get("seconds_to_solve")
        return (f"check-up passed after {design['iterations_to_solve']} iterations"
                + (f" ({seconds:.0f} s)" if seconds is not None else ""))
    best = design.get("best_checkup")
    return (f"no check-up passed in {design.get('iterations', 0)} iterations"
            + (f" (best {best:.0f})" if best is not None else ""))


def evaluation_text(design: dict) -> str:
    evaluation = design.get("evaluation")
    if not evaluation:
        return "not evaluated"
    half = evaluation.get("half")
    return f"{evaluation['mean']:.1f}" + (f" ± {half:.1f}" if half is not None else "")


def table(entries: list[dict]) -> list[str]:
    """The Markdown table: one row per submission, the design the grader read beside how it learned."""
    lines = ["| submission | layers (units, activation) | optimizer | loss | gradient steps per iteration | "
             "under the grader's settings | evaluation (mean ± 95 %) | points |", "|---|---|---|---|---|---|---|---|"]
    for entry in entries:
        design = entry["design"]
        cells = [entry["label"], layers_text(design), optimizer_text(design), design.get("loss") or NOT_READ,
                 _number(design.get("steps_per_iteration")), learned_text(design), evaluation_text(design),
                 f"{entry['total']:g} of {entry['max']:g}"]
        lines.append("| " + " | ".join(markdown_cell(cell) for cell in cells) + " |")
    return lines


def groups(entries: list[dict], key: str) -> list[dict]:
    """The submissions whose ``key`` was read, split at the class's median value: {"low", "high", "members",
    "solved" (their iterations to solve)}; one group when all share a value, none when fewer than two were read."""
    known = [entry for entry in entries if entry["design"].get(key) is not None]
    values = sorted({entry["design"][key] for entry in known})
    if len(known) < 2:
        return []
    if len(values) == 1:
        split = [(values[0], None, known)]
    else:
        middle = statistics.median_high([entry["design"][key] for entry in known])
        middle = middle if middle != values[0] else values[1]
        split = [(values[0], middle, [e for e in known if e["design"][key] < middle]),
                 (middle, None, [e for e in known if e["design"][key] >= middle])]
    return [{"low": low, "high": high, "members": members,
             "solved": [e["design"]["iterations_to_solve"] for e in members
                        if e["design"].get("iterations_to_solve") is not None]} for low, high, members in split]


PHRASES = {"hidden units": ("{value:g} or more hidden units", "fewer"),
           "learning rate": ("a learning rate of {value:g} or more", "a lower one"),
           "gradient steps per iteration": ("{value:g} or more gradient steps per iteration", "fewer")}
"""How a sentence names the upper group of each grouping, and the lower one after it."""


def _outcome(group: dict) -> str:
    count = len(group["members"])
    if not group["solved"]:
        return f"none of the {count} passed a check-up" if count > 1 else "it passed no check-up"
    median = statistics.median(group["solved"])
    solved = len(group["solved"])
    return (f"a median of {median:g} iterations" + ("" if solved == count else f" ({solved} of {count} passed a "
                                                                                 "check-up)"))


def sentences(entries: list[dict]) -> list[str]:
    """Two or three sentences the lecturer can read out, one per grouping that splits the class."""
    said = []
    for key, words, _scale in FACTORS:
        found = groups(entries, key)
        if len(found) == 2:
            high, low = found[1], found[0]
            upper, lower = PHRASES[words]
            said.append(f"The {_count(high)} with {upper.format(value=high['low'])} needed {_outcome(high)}; the "
                        f"{len(low['members'])} with {lower}, {_outcome(low)}.")
        elif len(found) == 1 and len(found[0]["members"]) == len(entries) and len(entries) > 1:
            said.append(f"All {len(entries)} submissions share one value of {words}, {found[0]['low']:g}: "
                        f"{_outcome(found[0])}.")
    return said[:3]


def _count(group: dict) -> str:
    count = len(group["members"])
    return f"{count} submission{'s' if count != 1 else ''}"


def points(entries: list[dict]) -> dict:
    """For the picture: per factor, (value, iterations to solve or None) of each submission whose value was read."""
    return {words: [(entry["design"][key], entry["design"].get("iterations_to_solve")) for entry in entries
                    if entry["design"].get(key) is not None and entry["design"]] for key, words, _scale in FACTORS}


def section(rows: list[dict], report_path: str, names: bool = False) -> tuple[list[str], str | None]:
    """The report's "What the class built" (Markdown lines) and its picture, drawn beside the report
    (PATH-designs.png); the picture's path, None when no submission trained (nothing to draw)."""
    from grader.plots import plot_designs

    entries = labelled(rows, names)
    lines = ["", "## What the class built", "",
             "Each submission's design as the grader read it (the network's configuration and its compile "
             "settings, the optimizer's steps counted after each round), beside how it learned when the grader "
             "trained it with the same settings for everyone: rounds of train(percentile=70, num_iterations=5, "
             "num_episodes=16), a check-up after each. The iterations are what the grader counted to the first "
             "check-up that passed." + ("" if names else " Submissions are numbered in the table's order, fastest "
                                                         "first; --names names them."), ""]
    lines += table(entries)
    picture = None
    drawn = points(entries)
    if any(drawn.values()):
        picture = os.path.splitext(report_path)[0] + "-designs.png"
        plot_designs(picture, drawn, {words: scale for _key, words, scale in FACTORS})
        lines += ["", f"![Iterations to solve against the design]({os.path.basename(picture)})"]
    said = sentences(entries)
    if said:
        lines += ["", "To read out:", ""] + [f"- {markdown_cell(sentence)}" for sentence in said]
    return lines, picture
