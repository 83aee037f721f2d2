"""What the class got wrong: the grouping by mistake, the counts, the Markdown; the sparklines."""

from __future__ import annotations

import io

from grader import class_report, registry
from grader.report import SPARKS, printable_everywhere, sparkline

CHECKS = {check.id: check for check in registry.CHECKS}


def row(name: str, lost: dict[str, list[str]]) -> dict:
    """A batch row: every check at full points but the ones in lost (check id: its message lines)."""
    points = {check.id: (0.0 if check.id in lost else check.points) for check in registry.CHECKS}
    return {"name": name, "total": sum(points.values()), "max": 100.0, "points": points,
            "mistakes": {check_id: class_report.mistake(lines) for check_id, lines in lost.items()}}


OLD_STEP = ["get_samples(5) raised ValueError: too many values to unpack (expected 4)",
            "Hint: old gym API: gymnasium's env.step() returns 5 values: observation, reward, terminated, "
            "truncated, info", "Your code, where it happened:\n  File \"a.py\", line 40"]
STRICT = ["filter_episodes on the lectorial's example: rewards 50, 80, 0, percentile 50: x_train has shape (4, 4), "
          "expected (7, 4): the 2 episodes with reward >= 50 have 7 steps. Those are the episodes strictly above "
          "the bound: keep ties, reward >= reward_bound."]


def test_a_mistake_is_named_by_its_hint_or_the_words_every_student_shares():
    assert class_report.mistake(OLD_STEP).startswith("old gym API: gymnasium's env.step() returns 5 values")
    # the same mistake with other numbers is the same group
    other = [STRICT[0].replace("(4, 4)", "(3, 4)").replace("2 episodes", "3 episodes")]
    assert class_report.mistake(STRICT) == class_report.mistake(other) == (
        "Those are the episodes strictly above the bound: keep ties, reward >= reward_bound.")
    inline = ["returned 1 rewards and 1 episodes for 5 episodes played. Hint: only the last episode is returned."]
    assert class_report.mistake(inline) == "only the last episode is returned."
    # no general words at all: the first sentence without its numbers
    assert class_report.mistake(["get_action returned 7 for 2 actions"]) == "get_action returned # for # actions"
    # the note that an agent was built without __init__ is not the mistake
    note = ["Note: Agent(env) raised TypeError: boom, so this check ran on an agent built without your __init__.",
            "not graded: the file could not be imported (see the top of the report)"]
    assert class_report.mistake(note) == "not graded: the file could not be imported (see the top of the report)"


def test_the_summary_counts_submissions_per_mistake_and_passes_per_check():
    rows = [row("alice", {"get_samples": OLD_STEP, "play": OLD_STEP, "solved": OLD_STEP}),
            row("bob", {"get_samples": OLD_STEP}),
            row("carol", {"filter_episodes": STRICT}),
            row("dave", {})]
    summary = class_report.summarise(rows, registry.CHECKS)
    assert summary["count"] == 4 and summary["full"] == 1 and summary["maximum"] == 100
    first, second = summary["mistakes"]
    assert first["names"] == ["alice", "bob"]  # alice counts once, though it cost her three checks
    assert dict(first["checks"]) == {"get_samples": 2, "play": 1, "solved": 1}
    assert second["names"] == ["carol"]
    rates = {rate["id"]: rate for rate in summary["rates"]}
    assert (rates["get_samples"]["passed"], rates["get_samples"]["graded"]) == (2, 4)
    assert (rates["init"]["passed"], rates["init"]["graded"]) == (4, 4)


def test_the_markdown_names_at_most_five_and_escapes_table_cells():
    rows = [row(f"student{i}", {"get_samples": ["the loop | never ends. Return a list."]}) for i in range(7)]
    summary = class_report.summarise(rows, registry.CHECKS)
    text = class_report.markdown(summary, "report-totals.png")
    assert "![The distribution of totals](report-totals.png)" in text
    line = next(line for line in text.splitlines() if line.startswith("| 7 |"))
    assert "student0, student1, student2, student3, student4 and 2 more" in line
    assert "| the loop \\| never ends. Return a list. |" in line  # a | of the message does not end the cell
    assert "| `get_samples` | 15 | 0 of 7 | 0% |" in text
    assert sum(int(l.split("|")[2]) for l in text.splitlines() if l.startswith("| ") and " to " in l) == 7
    terminal = class_report.terminal(summary)
    assert "   7: the loop | never ends. Return a list. [get_samples] student0" in terminal


def test_a_sparkline_has_one_block_per_iteration_on_a_fixed_scale():
    assert sparkline([0, 100, 200, 250, -5], 200) == SPARKS[0] + SPARKS[4] + SPARKS[-1] + SPARKS[-1] + SPARKS[0]
    assert sparkline([], 200) == ""


def test_a_console_that_cannot_show_the_blocks_gets_question_marks_not_an_error():
    legacy = io.TextIOWrapper(io.BytesIO(), encoding="cp1252")
    printable_everywhere(legacy)
    print(sparkline([10, 190], 200), file=legacy)
    legacy.flush()
    assert legacy.buffer.getvalue().startswith(b"??")
