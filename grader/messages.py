"""Every message the grader can say, by id: each module's table, and what a check's result records.

As pylint's checkers keep their messages in one ``msgs`` table, a check's
module declares its messages once, in a ``Messages`` table: a name, the text
with its values as ``str.format`` fields, and its kind. A result records what
was said as ``Said`` (the message and its values); the report renders the
text, and every decision that reads another check's outcome (not attempted,
fix X first, the next step, the class report's groups) reads the ids, never
the words, so a message can be reworded without changing any grade.
``python -m grader --list-messages`` prints every table.

    MESSAGES = Messages("get_samples",
                        steps_after_end="env.step() was called {count} times after an episode had ended",
                        truncated_ignored=hint("end the episode when terminated or truncated"))
    result.fail(MESSAGES.steps_after_end(count=3))
"""

from __future__ import annotations

import dataclasses
import re
import string
from typing import Any, Iterable

KINDS = ("problem", "hint", "note", "code")
"""problem: what went wrong (or why the check was not attempted); hint: the likely fix, shown after
'Hint: '; note: context beside the problem (the training's picture, the scoring scheme, a caveat); code: the
student's own lines where it happened."""
_FIELD = re.compile(r"\{([a-z_][a-z0-9_]*)[^{}]*\}")


@dataclasses.dataclass(frozen=True)
class Message:
    """One entry of a table: its id (``area.name``), its text, its kind."""

    id: str
    text: str
    kind: str = "problem"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"message {self.id}: unknown kind {self.kind!r}")

    def __call__(self, **values: Any) -> "Said":
        missing = self.fields - set(values)
        if missing:  # the grader's own bug: caught by the unit tests, never by a student
            raise KeyError(f"message {self.id} needs the values {sorted(missing)}")
        return Said(self, values)

    @property
    def fields(self) -> set[str]:
        """The names of the values the text shows."""
        return {name for _text, name, _spec, _conversion in string.Formatter().parse(self.text) if name}

    def partly(self, values: dict) -> str:
        """The text with the values given filled in and every other shown as '…' (a group's shared words)."""
        def field(match: re.Match) -> str:
            name = match.group(1)
            return ("{" + match.group(0)[1:-1] + "}") if name in values else "…"

        text = _FIELD.sub(field, self.text)
        try:
            return text.format(**values)
        except (ValueError, KeyError, IndexError):  # a value of another type than the text's format expects
            return self.summary

    @property
    def summary(self) -> str:
        """The text with every value shown as '…': the same for every student it is said to."""
        return _FIELD.sub("…", self.text).replace("{{", "{").replace("}}", "}")


@dataclasses.dataclass(frozen=True)
class Said:
    """A message said to one submission: the message and its values."""

    message: Message
    values: dict

    @property
    def id(self) -> str:
        return self.message.id

    @property
    def kind(self) -> str:
        return self.message.kind

    @property
    def text(self) -> str:
        return self.message.text.format(**self.values)

    @property
    def line(self) -> str:
        """As the report shows it."""
        return ("Hint: " if self.kind == "hint" else "") + self.text


def rounded(values, digits: int) -> list | float:
    """Numbers as people read them in a message: rounded to ``digits`` decimals as float64, so that a float32
    0.0055 shows as 0.0055, not 0.005499999970197678 (its float32 value widened)."""
    import numpy as np  # here, so that a table of messages costs no NumPy import

    return np.round(np.asarray(values, dtype=np.float64), digits).tolist()


def hint(text: str) -> tuple[str, str]:
    """A table entry of kind hint: ``Messages("x", name=hint("..."))``."""
    return ("hint", text)


def note(text: str) -> tuple[str, str]:
    return ("note", text)


def code(text: str) -> tuple[str, str]:
    return ("code", text)


ALL: dict[str, "Messages"] = {}
"""Every table made, by its area (a table registers itself when its module is imported, as a pylint checker
registers its messages)."""


class Messages:
    """One module's table of messages: ``Messages(area, name=text, other=hint(text), ...)``.

    Each entry becomes the attribute ``name`` (a ``Message`` whose id is
    ``area.name`` with dashes: ``get_samples.steps-after-end``); a plain text
    is a problem.
    """

    def __init__(self, area: str, **entries: str | tuple[str, str]):
        self.area = area
        self.table: dict[str, Message] = {}
        for name, entry in entries.items():
            kind, text = ("problem", entry) if isinstance(entry, str) else entry
            self.table[name] = Message(f"{area}.{name.replace('_', '-')}", text, kind)
        ALL[area] = self

    def __getattr__(self, name: str) -> Message:
        try:
            return self.__dict__["table"][name]
        except KeyError:
            raise AttributeError(f"{self.__dict__.get('area', '?')} has no message {name!r}") from None

    def __iter__(self):
        return iter(self.table.values())

    def __len__(self) -> int:
        return len(self.table)


def listing(tables: Iterable[Messages]) -> str:
    """Every message of ``tables``: id, kind and text (``python -m grader --list-messages``)."""
    messages = [message for table in tables for message in table]
    width = max((len(message.id) for message in messages), default=2) + 2
    lines = [f"{'id':<{width}}{'kind':<9}text ({{name}}: a value of the submission's)"]
    for message in messages:
        lines.append(f"{message.id:<{width}}{message.kind:<9}{message.text.replace(chr(10), ' / ')}")
    return "\n".join(lines)
