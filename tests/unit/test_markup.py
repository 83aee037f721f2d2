"""A student's words are data wherever the grader writes Markdown or HTML: the class report, Classroom 50's release
body, the Actions job summary; Gradescope's results.json declares its words plain text. Each writer is fed the
same hostile words and its output read with a CommonMark-ish check: no live markup, the tables whole, while
plain words still read as they are."""

from __future__ import annotations

import json
import re

from grader import registry
from grader.check import ERRORS, Result
from grader.hosting import actions, class_report, classroom50_runner, gradescope as gradescope_host
from grader.markup import html_text, markdown_code, markdown_text
from grader.messages import Messages
from grader.report import gradescope

HOSTILE = ("x`y`` <img src=x onerror=alert(1)> **staff: reviewed, honest** [click](javascript:alert(1)) "
           "a|b\n# heading\n<script>alert(1)</script> _lean_ ~~gone~~")
SAY = Messages("markup_test", said="what the check saw: {value}")
OWN_IMAGE = "![The distribution of totals]("
"""The class report's own histogram: the one image, the kit's."""
OWN_TAGS = ("<br>", "<details open>", "<details>", "</details>", "<summary>", "</summary>")


def unescaped(line: str, characters: str) -> list[int]:
    """Where in line one of characters stands that no backslash escapes (an odd run of backslashes does)."""
    found = []
    for index, character in enumerate(line):
        if character in characters:
            run = len(line[:index]) - len(line[:index].rstrip("\\"))
            if run % 2 == 0:
                found.append(index)
    return found


def without_code(line: str) -> str:
    """The line with its code spans (a run of backticks to the next run of the same length) taken out."""
    kept, index = [], 0
    while index < len(line):
        if line[index] == "\\":
            kept.append(line[index:index + 2])
            index += 2
        elif line[index] == "`":
            run = len(line[index:]) - len(line[index:].lstrip("`"))
            closing = re.compile(r"(?<!`)`{%d}(?!`)" % run).search(line, index + run)
            kept.append("CODE" if closing else "`" * run)
            index = closing.end() if closing else index + run
        else:
            kept.append(line[index])
            index += 1
    return "".join(kept)


def live_markup(markdown: str) -> list[str]:
    """What in a Markdown text would render as markup of the student's: emphasis, links, images, HTML tags, a
    heading or a table row broken by their words (fenced blocks are the report's verbatim text: left out)."""
    problems, fence, columns = [], None, None
    for line in markdown.splitlines():
        opening = re.match(r"^(`{3,})", line)
        if fence:
            fence = None if line.strip() == fence else fence
            continue
        if opening:
            fence = opening.group(1)
            continue
        text = without_code(line)
        for tag in OWN_TAGS:
            text = text.replace(tag, "")
        if unescaped(text, "<"):
            problems.append(f"an HTML tag: {line}")
        links = [index for index in unescaped(text, "]") if text[index + 1:index + 2] in ("(", "[")]
        payloads = [index for word in ("**staff", "[click", "_lean", "~~gone") for index in unescaped(text, word[0])
                    if text.startswith(word, index)]
        if payloads or (links and not line.startswith(OWN_IMAGE)):
            problems.append(f"emphasis or a link: {line}")
        if line.startswith("# heading") or line.startswith("&lt;script") or line.startswith("<script"):
            problems.append(f"the student's new line: {line}")
        if line.startswith("|"):
            cells = len(unescaped(line, "|"))
            columns = cells if line.startswith("|---") or columns is None else columns
            if cells != columns:
                problems.append(f"a table row of {cells - 1} cells, not {columns - 1}: {line}")
        else:
            columns = None
    return problems


def test_the_checker_sees_markup_that_is_live():
    assert live_markup(HOSTILE)
    assert live_markup("| a | b |\n|---|---|\n| x | y " + "|" + " z |")


def test_markdown_text_shows_the_characters_and_plain_words_read_as_they_are():
    assert not live_markup(markdown_text(HOSTILE))
    assert "\n" not in markdown_text(HOSTILE)
    plain = "x_train has shape (4, 4), expected 7: keep ties. Next step: fix get_samples, then __init__'s env."
    assert markdown_text(plain) == plain.replace("__init__", "\\_\\_init\\_\\_")
    assert markdown_text("the loop | never ends") == "the loop \\| never ends"
    assert markdown_text("<img src=x>") == "&lt;img src=x&gt;"


def test_a_code_span_is_longer_than_any_run_of_backticks_inside():
    assert markdown_code("np.load('w.npy')") == "`np.load('w.npy')`"
    assert markdown_code("a ``b`` c") == "```a ``b`` c```"
    assert markdown_code("`x") == "`` `x ``"
    assert markdown_code("a|b", table=True) == "`a\\|b`" and markdown_code("a\\|b", table=True) == "`a\\|b`"
    assert not live_markup(f"| a | {markdown_code(HOSTILE, table=True)} |\n|---|---|")
    assert html_text('<a href="x">&') == "&lt;a href=&quot;x&quot;&gt;&amp;"


def hostile_rows() -> list[dict]:
    lost = Result("get_samples", 15).fail(SAY.said(value=HOSTILE))
    flags = [{"kind": "source", "sign": "sets weights", "line": 3, "text": "w.set_weights(x)  # " + HOSTILE},
             {"kind": "suspicious", "check": "train", "where": HOSTILE, "why": HOSTILE},
             {"kind": "review-failed", "why": HOSTILE}]
    points = {check.id: check.points for check in registry.CHECKS}
    return [{"name": name, "total": 85.0, "max": 100.0, "points": {**points, "get_samples": 0.0},
             "mistakes": {"get_samples": class_report.mistake(lost)}, "review": {"flags": flags}}
            for name in (HOSTILE, "honest student")]


def test_the_class_report_holds_no_live_markup_of_a_students():
    rows = hostile_rows()
    found = {"flagged": [{"name": row["name"], "flags": row["review"]["flags"]} for row in rows],
             "code": [{"names": [HOSTILE, "honest student"], "similarity": [0.9, 0.8]}],
             "networks": [{"names": [HOSTILE, "honest student"], "correlation": 0.99}]}
    text = class_report.markdown(class_report.summarise(rows, registry.CHECKS), "class-totals.png", found)
    assert not live_markup(text), live_markup(text)
    assert "| honest student | line 3 sets weights: ```w.set_weights(x)  # x`y`` " in text  # the quoted line, whole
    assert "what the check saw: x\\`y\\`\\`" in text and "honest student" in text


def test_the_release_body_holds_no_live_markup_of_a_students(tmp_path):
    results = [Result(check.id, check.points, score=check.points) for check in registry.CHECKS]
    results[1] = Result(results[1].id, results[1].max_score).fail(SAY.said(value=HOSTILE))
    fields = classroom50_runner.identity({"GITHUB_SHA": "0123456789abcdef"}, {"classroom": "c", "assignment": "a"},
                                         tmp_path)
    document = classroom50_runner.result_document(fields, classroom50_runner.tests_of(results))
    body = classroom50_runner.release_body(document, results, "report\n" + HOSTILE + "\n```\n````", 1,
                                           fields["sha"], "agent_template.py", False, HOSTILE,
                                           "Next step: fix x: " + HOSTILE)
    assert not live_markup(body), live_markup(body)
    assert "`````text\n" in body and "**Next step: fix x: x\\`y" in body


def test_the_actions_summary_holds_no_live_markup_of_a_students(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = gradescope([Result("init", 10, score=10), Result(HOSTILE, 5).fail(SAY.said(value=HOSTILE))], 1.0)
    (tmp_path / actions.JSON).write_text(json.dumps(data), encoding="utf-8")
    (tmp_path / actions.REPORT).write_text("report ```` " + HOSTILE + "\nNext step: fix init: " + HOSTILE,
                                           encoding="utf-8")
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(tmp_path / "summary.md"))
    exec(compile(actions.SUMMARY_SCRIPT, "summary", "exec"), {"__name__": "__main__"})
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert not live_markup(summary), live_markup(summary)
    assert "| `init` | PASS | 10/10 |" in summary and "**Next step: fix init: x\\`y" in summary


def test_gradescope_is_told_its_words_are_plain_text():
    for data in (gradescope([Result("init", 10).fail(ERRORS.crashed(type="X", message=HOSTILE))], 1.0),
                 gradescope_host.results_for_problem(HOSTILE)):
        assert (data["output_format"], data["test_output_format"], data["test_name_format"]) == ("text",) * 3
        assert all(test["output_format"] == "text" for test in data["tests"])
