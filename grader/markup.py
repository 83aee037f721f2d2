"""Text a student controls, written into Markdown or HTML as data, never as markup.

Every writer that puts a submission's words into a page (the class report,
Classroom 50's release body, the Actions job summary) passes them through
here: ``markdown_text`` for words in a line or a table cell, ``markdown_code``
for a quoted line of code, ``html_text`` for HTML. Plain text (the terminal,
the student's report, Gradescope's ``text`` output) needs none of it.

Standard library only, and nothing else of the grader: Classroom 50's runner
imports it before any package is installed, and the Actions workflow runs
this module's own source inside its summary step (``grader.hosting.actions``).
"""

import html
import re

LINE_BREAKS = re.compile(r"[\r\n\v\f\x1c\x1d\x1e\x85\u2028\u2029]+")
"""Whatever ends a line (a new line ends a table row, and can start a heading or a list)."""
MARKDOWN_ESCAPED = re.compile(r"[\\`*\[\]~|$]")
"""Characters that open inline markup anywhere (code, emphasis, links and images, strikethrough, tables, math)."""
LONE_UNDERSCORE = re.compile(r"(?<![0-9A-Za-z])_|_(?![0-9A-Za-z])")
"""An underscore that could open or close emphasis; one inside a word (x_train) cannot, and stays as it is."""
LINE_START = re.compile(r"^(\s*\d*)([#>+=.)-])")
"""What makes a block of a line's start: a heading, a quote, a list item, a setext underline."""
ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}
"""HTML tags and character references: written as entities, which Markdown shows as the characters."""


def one_line(text) -> str:
    """``text`` on one line: every line break a space."""
    return LINE_BREAKS.sub(" ", str(text))


def markdown_text(text) -> str:
    """``text`` as Markdown that shows exactly these characters, on one line: no emphasis, link, image, code span,
    HTML tag or table cell of its own. Plain words (letters, digits, spaces, ``. , : ; ( ) ' " - _``
    inside words) stay as they are."""
    text = one_line(text)
    text = "".join(ENTITIES.get(character, character) for character in text)
    text = MARKDOWN_ESCAPED.sub(lambda match: "\\" + match.group(0), text)
    text = LONE_UNDERSCORE.sub(r"\\_", text)
    return LINE_START.sub(lambda match: match.group(1) + "\\" + match.group(2), text, count=1)


def markdown_cell(text) -> str:
    """``text`` for a table cell (``markdown_text``: a ``|`` is escaped, a new line is a space)."""
    return markdown_text(text)


def fence_for(text: str, shortest: int = 1) -> str:
    """Backticks longer than any run of them in ``text``, and at least ``shortest``: a code span's or a fenced
    block's delimiter that the text cannot close."""
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    return "`" * max(shortest, longest + 1)


def markdown_code(text, table: bool = False) -> str:
    """``text`` as an inline code span, on one line, that nothing in it can close; ``table``: inside a table
    cell, where GitHub ends the cell at a ``|`` even in code (``\\|`` there shows as ``|``)."""
    text = one_line(text)
    if not text:
        return ""
    fence = fence_for(text)
    if text.startswith("`") or text.endswith("`") or (text.startswith(" ") and text.endswith(" ")):
        text = f" {text} "  # Markdown takes one space off each end of a padded span
    if table:  # GitHub splits a row at a | after an even run of backslashes, in code too: make each run odd
        text = re.sub(r"(\\*)\|", lambda match: match.group(1) + "\\" * (len(match.group(1)) % 2 == 0) + "|", text)
    return f"{fence}{text}{fence}"


def html_text(text) -> str:
    """``text`` as HTML that shows exactly these characters (quotes too, for an attribute's value)."""
    return html.escape(str(text), quote=True)
