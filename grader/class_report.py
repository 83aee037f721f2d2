"""What a class got wrong: after a batch, the totals, the pass rate of each check, the commonest mistakes.

A lost check is grouped by the mistake it names: the words of its hint
(``Hint: ...``, the same for every student who made that mistake), else its
first line with the numbers and quoted values taken out. A group counts
submissions, not checks: one student whose old-gym ``step()`` costs four
checks is one student who needs the five-value ``step()`` re-taught.
"""

from __future__ import annotations

import collections
import os
import re
import statistics

import numpy as np


SHOWN_NAMES = 5
"""Submissions named per mistake."""
SHOWN_MISTAKES = 10
"""Mistakes in the terminal's summary (the Markdown report lists them all)."""


def mistake(lines: list[str]) -> str:
    """The mistake a lost check's message names, in words that are the same for every student who made it.

    Its hint (a ``Hint: ...`` line, or one inside the first line), else the
    sentences of its first line that hold no detail of this student's (no
    number, no quoted value), else its first sentence with the numbers and
    quoted values taken out.
    """
    hint = next((line for line in lines if line.startswith("Hint: ")), None)
    first = next((line for line in lines if line.strip() and not line.startswith("Note: ")), "no message")
    first = " ".join(first.split("\n")[0].split())
    if hint is None and " Hint: " in first:
        hint = first[first.index(" Hint: ") + 1:]
    if hint is not None:
        return _short(" ".join(hint[len("Hint: "):].split()))
    sentences = re.split(r"(?<=[.?!])\s+", first)
    if _detail_free(sentences[0]):
        return _short(first)
    general = [sentence for sentence in sentences[1:] if _detail_free(sentence)]
    if general:
        return _short(" ".join(general))
    text = re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", sentences[0])
    text = re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", text)
    return _short(re.sub(r"#(, #)+", "#, …", text))


def _detail_free(sentence: str) -> bool:
    """No number and no quoted value: words any student's message of this kind shares."""
    return not re.search(r"\d|'[^']*'|\"", sentence.replace("'s ", " "))


def _short(text: str) -> str:
    return text if len(text) <= 200 else text[:text.rfind(" ", 0, 197)] + " …"


def summarise(rows: list[dict], checks) -> dict:
    """The class at a glance: totals, each check's pass rate, and the mistakes by how many submissions made them."""
    totals = [row["total"] for row in rows]
    maximum = sum(check.points for check in checks)
    rates = []
    for check in checks:
        graded = [row for row in rows if check.id in row["points"]]
        passed = sum(1 for row in graded if row["points"][check.id] >= check.points)
        rates.append({"id": check.id, "points": check.points, "passed": passed, "graded": len(graded),
                      "share": passed / len(graded) if graded else 0.0})
    groups: dict[str, dict] = {}
    for row in rows:
        for check_id, key in row.get("mistakes", {}).items():
            group = groups.setdefault(key, {"mistake": key, "names": [], "checks": collections.Counter()})
            group["checks"][check_id] += 1
            if row["name"] not in group["names"]:
                group["names"].append(row["name"])
    mistakes = sorted(groups.values(), key=lambda g: (-len(g["names"]), -sum(g["checks"].values()), g["mistake"]))
    # The totals in bins of a tenth of the maximum, for the Markdown table and the histogram alike.
    counts, edges = np.histogram(np.clip(totals, 0, maximum), bins=np.linspace(0, maximum or 1.0, 11))
    return {"count": len(rows), "totals": totals, "maximum": maximum, "rates": rates, "mistakes": mistakes,
            "full": sum(1 for total in totals if total >= maximum), "bins": (counts.tolist(), edges.tolist())}


def _statistics(summary: dict) -> str:
    totals = summary["totals"]
    if not totals:
        return "no submissions graded"
    return (f"{summary['count']} submissions: mean {statistics.mean(totals):.1f}, median "
            f"{statistics.median(totals):g}, min {min(totals):g}, max {max(totals):g} of {summary['maximum']:g}; "
            f"full marks: {summary['full']}")


def _who(group: dict) -> str:
    names = group["names"][:SHOWN_NAMES]
    more = len(group["names"]) - len(names)
    return ", ".join(names) + (f" and {more} more" if more else "")


def _checks(group: dict) -> str:
    return ", ".join(check_id for check_id, _count in group["checks"].most_common())


def terminal(summary: dict) -> str:
    """The class report under the batch's table: totals, pass rates, the commonest mistakes."""
    lines = ["What the class got wrong", _statistics(summary), "",
             f"{'check':<18}{'passed':>9}{'rate':>7}"]
    for rate in summary["rates"]:
        lines.append(f"{rate['id']:<18}{rate['passed']:>4}/{rate['graded']:<4}{rate['share']:>7.0%}")
    if summary["mistakes"]:
        lines.append("")
        lines.append("Commonest mistakes (submissions: the mistake [checks it cost] who):")
    for group in summary["mistakes"][:SHOWN_MISTAKES]:
        lines.append(f"{len(group['names']):>4}: {group['mistake']} [{_checks(group)}] {_who(group)}")
    hidden = len(summary["mistakes"]) - SHOWN_MISTAKES
    if hidden > 0:
        lines.append(f"      ... and {hidden} more in the --report PATH.md")
    return "\n".join(lines)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(summary: dict, histogram: str | None) -> str:
    """The class report as Markdown (GitHub and any editor): totals and their histogram, pass rates, mistakes."""
    lines = ["# Class report", "", _statistics(summary) + ".", ""]
    if histogram:
        lines += [f"![The distribution of totals]({histogram})", ""]
    lines += ["| total | submissions |", "|---|---|"]
    counts, edges = summary["bins"]
    for index, count in enumerate(counts):
        last = index == len(counts) - 1
        lines.append(f"| {edges[index]:g} to {'' if last else 'under '}{edges[index + 1]:g} | {count} |")
    lines += ["", "## Pass rate of each check", "", "| check | points | passed | pass rate |", "|---|---|---|---|"]
    for rate in summary["rates"]:
        lines.append(f"| `{rate['id']}` | {rate['points']:g} | {rate['passed']} of {rate['graded']} | "
                     f"{rate['share']:.0%} |")
    lines += ["", "## The commonest mistakes", "",
              "Grouped by the mistake the grader's message names (its hint, or its first line without numbers); "
              "a submission counts once per mistake, whichever checks it cost.", ""]
    if not summary["mistakes"]:
        lines.append("None: every submission earned every point.")
    else:
        lines += ["| submissions | the mistake | checks it cost | who |", "|---|---|---|---|"]
        for group in summary["mistakes"]:
            lines.append(f"| {len(group['names'])} | {_cell(group['mistake'])} | {_checks(group)} | "
                         f"{_cell(_who(group))} |")
    return "\n".join(lines) + "\n"


def write(path: str, summary: dict) -> str:
    """The Markdown report at path and its histogram beside it (PATH-totals.png); returns the histogram's path."""
    from grader.plots import plot_totals

    stem = os.path.splitext(path)[0]
    histogram = stem + "-totals.png"
    plot_totals(histogram, *summary["bins"], summary["maximum"], f"Totals of {summary['count']} submissions")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(markdown(summary, os.path.basename(histogram)))
    return histogram
