"""What a class got wrong: after a batch, the totals, the pass rate of each check, the commonest mistakes.

A lost check is grouped by the mistake it names, by message id (its hint,
the same for every student who made that mistake, else its first problem),
and shown in the words the group's values share. A group counts
submissions, not checks: one student whose old-gym ``step()`` costs four
checks is one student who needs the five-value ``step()`` re-taught.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import statistics

import numpy as np

from grader import registry
from grader.engine import REVIEW_FAILED
from grader.evidence import review
from grader.markup import markdown_cell, markdown_code
from grader.report import plain, write_json, write_text


SHOWN_NAMES = 5
"""Submissions named per mistake."""
SHOWN_MISTAKES = 10
"""Mistakes in the terminal's summary (the Markdown report lists them all)."""


def mistake(result) -> dict:
    """The mistake a lost check names, by message id: its hint (the same for every student who made that
    mistake, whichever check it cost), else its first problem. {"id", "values"}: what the class report groups
    by (the id) and shows (the words the group's values share)."""
    said = result.first("hint") or result.first("problem")
    if said is None:
        return {"id": "", "values": {}}
    return {"id": said.id, "values": {name: plain(value) for name, value in said.values.items()}}


def mistake_from_data(said: list[dict]) -> dict:
    """The same, from a results.json's record of what a check said (``report.said_data``)."""
    kinds = [(item, registry.find_message(item.get("id", ""))) for item in said]
    for wanted in ("hint", "problem"):
        for item, message in kinds:
            if message is not None and message.kind == wanted:
                return {"id": item["id"], "values": item.get("values", {})}
    return {"id": "", "values": {}}


def described(key: str, members: list[dict]) -> str:
    """A group's mistake in words: its message with the values all its members share, '…' for the others."""
    message = registry.find_message(key)
    if message is None:
        return "no message"
    shared = dict(members[0]) if members else {}
    for values in members[1:]:
        shared = {name: value for name, value in shared.items() if values.get(name) == value}
    return _short(" ".join(message.partly(shared).split()))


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
        for check_id, found in row.get("mistakes", {}).items():
            group = groups.setdefault(found["id"], {"id": found["id"], "names": [], "values": [],
                                                    "checks": collections.Counter()})
            group["checks"][check_id] += 1
            group["values"].append(found["values"])
            if row["name"] not in group["names"]:
                group["names"].append(row["name"])
    for group in groups.values():
        group["mistake"] = described(group["id"], group["values"])
    mistakes = sorted(groups.values(), key=lambda g: (-len(g["names"]), -sum(g["checks"].values()), g["mistake"]))
    # The totals in bins of a tenth of the maximum, for the Markdown table and the histogram alike.
    counts, edges = np.histogram(np.clip(totals, 0, maximum), bins=np.linspace(0, maximum or 1.0, 11))
    return {"count": len(rows), "totals": totals, "maximum": maximum, "rates": rates, "mistakes": mistakes,
            "full": sum(1 for total in totals if total >= maximum), "bins": (counts.tolist(), edges.tolist())}


def review_list(rows: list[dict], with_code: bool = True) -> dict:
    """For course staff, never points: each submission's flags with their evidence, and the pairs of submissions
    whose code (the template's lines left out) or whose training looks alike (grader.evidence.review). ``with_code``:
    compare the code (copydetect: benchmarks/review_cost.py times it for 200 submissions; the Markdown report's
    list)."""
    flagged = [{"name": row["name"], "flags": row["review"]["flags"], "training": row["review"].get("training")}
               for row in rows if row.get("review", {}).get("flags")]
    networks = {row["name"]: row.get("review", {}).get("network") for row in rows}
    paths = {row["name"]: row["path"] for row in rows if row.get("path")}
    roots = {row["name"]: row["root"] for row in rows if row.get("root")}
    return {"flagged": flagged, "networks": review.network_pairs(networks),
            "code": similar_code(paths, roots) if with_code else None}


def similar_code(paths: dict[str, str], roots: dict[str, str] | None = None) -> list[dict]:
    """review.code_pairs of the class; where it raises, each file is fingerprinted alone and those it raises
    on are left out of the comparison (one file harms nothing)."""
    try:
        return review.code_pairs(paths, review.TEMPLATE, roots=roots)
    except Exception:  # noqa: BLE001 - find the file that makes it raise, compare the others
        readable = {}
        for name, path in paths.items():
            try:
                review.code_pairs({name: path}, None)
            except Exception:  # noqa: BLE001
                continue
            readable[name] = path
        return review.code_pairs(readable, review.TEMPLATE, roots=roots) if len(readable) < len(paths) else []


REVIEW_TEXT = (
    "For course staff, not for students, and no accusation: a reason to read a submission, never points: no flag "
    "costs a point (only the grader's own code rewritten inside the child does, on the train check, which says "
    "so). Network flags come from what the grader's process measured of the networks train() handed over; "
    "source signs are calls in the file (weights set or loaded, files read, a library patched, the stack or the "
    "grader's names looked at), which honest code can also have. Similar code is copydetect's share of each "
    "file's tokens found in the other, the template's own code left out: starter code a class shares, or a "
    "solution from the same tutorial, also looks alike. Near-identical networks changed the same fresh network "
    "the same way in training: with one seed for the class, two files that compute the same thing train the same "
    "network. What it cannot show: a student whose code controls its own process can forge what that process "
    "reports (a record of networks that each keep the one before); weights written in right after a step its own "
    "episodes or a fit on their actions vouch for look like a large honest step (their set_weights or assign is a "
    "source sign); and a hand-written teacher's labels are seen only when Keras' fit or train_on_batch fits them "
    "(flagged: labels other than the actions played), not through a GradientTape loop of its own; read the code "
    "for those.")
"""What the review list can and cannot show, at its head."""


def review_markdown(found: dict) -> list[str]:
    """The class report's review list (Markdown lines)."""
    lines = ["", "## Review list", "", REVIEW_TEXT, ""]
    if found["flagged"]:
        lines += ["| submission | flags |", "|---|---|"]
        for entry in found["flagged"]:
            flags = "<br>".join(flag_markdown(flag) for flag in entry["flags"])
            if entry.get("training"):
                flags += "<br>" + markdown_cell(f"training: {entry['training']}")
            lines.append(f"| {markdown_cell(entry['name'])} | {flags} |")
    else:
        lines.append("No submission was flagged.")
    lines += ["", "Code unusually similar (share of each file's tokens found in the other, template excluded):", ""]
    if found["code"] is None:
        lines.append("Not compared.")
    elif found["code"]:
        lines += ["| submissions | similarity |", "|---|---|"]
        lines += [f"| {_pair(pair)} | {pair['similarity'][0]:.0%} / {pair['similarity'][1]:.0%} |"
                  for pair in found["code"]]
    else:
        lines.append(f"None above {review.SIMILAR_CODE:.0%}.")
    lines += ["", "Trained networks near-identical (correlation of what training changed):", ""]
    if found["networks"]:
        lines += ["| submissions | correlation |", "|---|---|"]
        lines += [f"| {_pair(pair)} | {pair['correlation']:.3f} |" for pair in found["networks"]]
    else:
        lines.append(f"None above {review.NEAR_IDENTICAL:g}.")
    return lines


def flag_markdown(flag: dict) -> str:
    """A flag in words for the review list's Markdown: every word of the submission's (its quoted line, what a
    check recorded) as data, the quoted line a code span nothing in it can close."""
    if not isinstance(flag, dict):
        return markdown_cell(flag)
    if flag.get("kind") == REVIEW_FAILED:
        return markdown_cell(f"the review of this file failed ({flag.get('why')}): read the file yourself")
    if flag.get("kind") == "source":
        cell = f"cell {flag['cell']} " if flag.get("cell") is not None else ""  # a notebook's, as Jupyter numbers it
        where = f"{cell}line {flag.get('line')} {flag.get('sign')}"
        return f"{markdown_cell(where)}: {markdown_code(flag.get('text', ''), table=True)}"
    try:
        return markdown_cell(review.describe_flag(flag))
    except Exception:  # noqa: BLE001 - a flag read back from a results.json that is not the grader's: shown as it is
        return markdown_cell(flag)


def _pair(pair: dict) -> str:
    return " and ".join(markdown_cell(name) for name in pair["names"])


def counted(count: int, one: str, many: str) -> str:
    """``1 submission``, ``2 submissions``: a count with its noun, singular or plural."""
    return f"{count} {one if count == 1 else many}"


def review_terminal(found: dict) -> str:
    """One line for the terminal: how much the review list holds."""
    code = "" if found["code"] is None else f", {counted(len(found['code']), 'pair', 'pairs')} of similar code"
    return (f"Review list (for staff, no points): {counted(len(found['flagged']), 'submission', 'submissions')} "
            f"flagged{code}, {counted(len(found['networks']), 'pair', 'pairs')} of near-identical trained networks"
            + (" (the --report PATH.md lists them)" if found["flagged"] or found["networks"] or found["code"] else ""))


def _statistics(summary: dict) -> str:
    totals = summary["totals"]
    if not totals:
        return "no submissions graded"
    return (f"{summary['count']} submissions: mean {statistics.mean(totals):.1f}, median "
            f"{statistics.median(totals):g}, min {min(totals):g}, max {max(totals):g} of {summary['maximum']:g}; "
            f"full marks: {summary['full']}")


def _who(group: dict, escape=str) -> str:
    names = group["names"][:SHOWN_NAMES]
    more = len(group["names"]) - len(names)
    return ", ".join(escape(name) for name in names) + (f" and {more} more" if more else "")


def _checks(group: dict, escape=str) -> str:
    return ", ".join(escape(check_id) for check_id, _count in group["checks"].most_common())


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


def markdown(summary: dict, histogram: str | None, found: dict | None = None) -> str:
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
        lines.append(f"| {markdown_code(rate['id'], table=True)} | {rate['points']:g} | {rate['passed']} of "
                     f"{rate['graded']} | {rate['share']:.0%} |")
    lines += ["", "## The commonest mistakes", "",
              "Grouped by the mistake the grader names (by message id: its hint, else what went wrong), in the words its members share; "
              "a submission counts once per mistake, whichever checks it cost.", ""]
    if not summary["mistakes"]:
        lines.append("None: every submission earned every point.")
    else:
        lines += ["| submissions | the mistake | checks it cost | who |", "|---|---|---|---|"]
        for group in summary["mistakes"]:
            lines.append(f"| {len(group['names'])} | {markdown_cell(group['mistake'])} | "
                         f"{_checks(group, markdown_cell)} | {_who(group, markdown_cell)} |")
    if found is not None:
        lines += review_markdown(found)
    return "\n".join(lines) + "\n"


@dataclasses.dataclass
class Extras:
    """What a batch adds to the class report and beside it, when asked (the command line's flags)."""

    names: bool = False
    """--names: "What the class built" and the leaderboard name each submission (else "submission 1"...)."""
    leaderboard: bool = False
    """--leaderboard: each results.json's ``leaderboard``, each submission's standing, PATH-leaderboard.json."""
    roster: object = None
    """--roster: the students (grader.hosting.lms.Roster), for --lms."""
    lms: str | None = None
    """--lms canvas|moodle: the LMS whose grade import the CSV is for."""
    lms_out: str | None = None
    assignment: str = "CartPole"
    """The LMS's name of the assignment (its grade column)."""


def write(path: str, summary: dict, found: dict | None = None, rows: list[dict] | None = None,
          extras: Extras | None = None) -> list[str]:
    """The Markdown report at path, its histogram beside it (PATH-totals.png) and, given the class's ``rows``,
    what the class built (PATH-designs.png; grader.hosting.designs) and, with --leaderboard, where each stands
    (PATH-leaderboard.json: the class's values, no names); returns the paths written beside the report."""
    from grader.hosting import designs, leaderboard
    from grader.plots import plot_totals

    extras = extras or Extras()
    stem = os.path.splitext(path)[0]
    histogram = stem + "-totals.png"
    plot_totals(histogram, *summary["bins"], summary["maximum"], f"Totals of {summary['count']} submissions")
    written, lines = [histogram], []
    if rows is not None:
        lines, picture = designs.section(rows, path, extras.names)
        written += [picture] if picture else []
        if extras.leaderboard:
            values = leaderboard.class_values([row.get("design") or {} for row in rows])
            lines += leaderboard.markdown(designs.labelled(rows, extras.names), values)
            write_json(stem + "-leaderboard.json", values)
            written.append(stem + "-leaderboard.json")
    text = markdown(summary, os.path.basename(histogram), found)
    write_text(path, text + ("\n".join(lines) + "\n" if lines else ""))  # no symbolic link followed
    return written
