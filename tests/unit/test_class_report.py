"""What the class got wrong: the grouping by mistake, the counts, the Markdown; the sparklines."""

from __future__ import annotations

import io

from grader import registry
from grader.hosting import class_report
from grader.check import ERRORS, Result
from grader.messages import Messages
from grader.report import printable_everywhere
from kitcore.sparkline import SPARKS, sparkline

CHECKS = {check.id: check for check in registry.CHECKS}


def row(name: str, lost: dict[str, list]) -> dict:
    """A batch row: every check at full points but the ones in lost (check id: what it said)."""
    points = {check.id: (0.0 if check.id in lost else check.points) for check in registry.CHECKS}
    results = {check_id: Result(check_id, CHECKS[check_id].points).fail(*said) for check_id, said in lost.items()}
    return {"name": name, "total": sum(points.values()), "max": 100.0, "points": points,
            "mistakes": {check_id: class_report.mistake(result) for check_id, result in results.items()}}


def old_step(call: str = "get_samples(5)") -> list:
    return [ERRORS.raised(call=call, type="ValueError", message="too many values to unpack (expected 4)"),
            ERRORS.old_gym_step(), ERRORS.traceback(traceback='  File "a.py", line 40')]


TABLE = Messages("class_report_test", strict="x_train has shape {shape}, expected {expected}: keep ties.",
                 piped="the loop | never ends after {steps} steps. Return a list.")


def test_a_mistake_is_named_by_its_hint_else_its_first_problem_by_id():
    assert class_report.mistake(Result("get_samples", 15).fail(*old_step())) == {"id": "error.old-gym-step",
                                                                                  "values": {}}
    assert class_report.mistake(Result("x", 1).fail(TABLE.strict(shape=(4, 4), expected=(7, 4)))) == {
        "id": "class_report_test.strict", "values": {"shape": [4, 4], "expected": [7, 4]}}
    # the note that an agent was built without __init__ is not the mistake
    built_bare = ERRORS.built_bare(type="TypeError", message="boom")
    assert class_report.mistake(Result("x", 1).fail(built_bare, TABLE.strict(shape=1, expected=2)))["id"] == (
        "class_report_test.strict")


def test_a_group_shows_the_words_its_members_share_and_dots_for_the_rest():
    rows = [row("alice", {"filter_episodes": [TABLE.strict(shape=(4, 4), expected=(7, 4))]}),
            row("bob", {"filter_episodes": [TABLE.strict(shape=(3, 4), expected=(7, 4))]})]
    (group,) = class_report.summarise(rows, registry.CHECKS)["mistakes"]
    assert group["mistake"] == "x_train has shape …, expected [7, 4]: keep ties."


def test_the_summary_counts_submissions_per_mistake_and_passes_per_check():
    rows = [row("alice", {"get_samples": old_step(), "play": old_step("play(3)"), "solved": old_step("train()")}),
            row("bob", {"get_samples": old_step()}),
            row("carol", {"filter_episodes": [TABLE.strict(shape=1, expected=2)]}),
            row("dave", {})]
    summary = class_report.summarise(rows, registry.CHECKS)
    assert summary["count"] == 4 and summary["full"] == 1 and summary["maximum"] == 100
    first, second = summary["mistakes"]
    assert first["names"] == ["alice", "bob"]  # alice counts once, though it cost her three checks
    assert dict(first["checks"]) == {"get_samples": 2, "play": 1, "solved": 1}
    assert first["mistake"].startswith("old gym API: gymnasium's env.step() returns 5 values")
    assert second["names"] == ["carol"]
    rates = {rate["id"]: rate for rate in summary["rates"]}
    assert (rates["get_samples"]["passed"], rates["get_samples"]["graded"]) == (2, 4)
    assert (rates["init"]["passed"], rates["init"]["graded"]) == (4, 4)


def test_the_markdown_names_at_most_five_and_escapes_table_cells():
    rows = [row(f"student{i}", {"get_samples": [TABLE.piped(steps=i)]}) for i in range(7)]
    summary = class_report.summarise(rows, registry.CHECKS)
    text = class_report.markdown(summary, "report-totals.png")
    assert "![The distribution of totals](report-totals.png)" in text
    line = next(line for line in text.splitlines() if line.startswith("| 7 |"))
    assert "student0, student1, student2, student3, student4 and 2 more" in line
    assert "| the loop \\| never ends after … steps. Return a list. |" in line  # a | of the message does not end the cell
    assert "| `get_samples` | 15 | 0 of 7 | 0% |" in text
    assert sum(int(l.split("|")[2]) for l in text.splitlines() if l.startswith("| ") and " to " in l) == 7
    terminal = class_report.terminal(summary)
    assert "   7: the loop | never ends after … steps. Return a list. [get_samples] student0" in terminal


def test_a_sparkline_has_one_block_per_iteration_on_a_fixed_scale():
    assert sparkline([0, 100, 200, 250, -5], 200) == SPARKS[0] + SPARKS[4] + SPARKS[-1] + SPARKS[-1] + SPARKS[0]
    assert sparkline([], 200) == ""


def test_a_console_that_cannot_show_the_blocks_gets_question_marks_not_an_error():
    legacy = io.TextIOWrapper(io.BytesIO(), encoding="cp1252")
    printable_everywhere(legacy)
    print(sparkline([10, 190], 200), file=legacy)
    legacy.flush()
    assert legacy.buffer.getvalue().startswith(b"??")


def test_a_notebooks_source_sign_names_its_cell_and_the_review_text_never_says_a_flag_cost_points():
    from grader.hosting import class_report

    sign = {"kind": "source", "sign": "sets weights", "line": 4, "cell": 3, "text": "model.set_weights(w)"}
    assert class_report.flag_markdown(sign).startswith("cell 3 line 4 sets weights: ")
    assert class_report.flag_markdown({**sign, "cell": None}).startswith("line 4 sets weights: ")
    assert "no flag costs a point" in class_report.REVIEW_TEXT and "already cost" not in class_report.REVIEW_TEXT
