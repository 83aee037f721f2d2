"""The grader's checks, in report order: the one list.

``--list``, the report, the JSON (Gradescope's ``results.json``), the batch
CSV's columns, the points and the child's table of operations are all drawn
from ``CHECKS``. Adding a check is writing one module in ``grader/checks/``
(its ``CHECK``: the grader's side and the child's operations) and one line
here; ``tests/unit/test_registry.py`` proves nothing else has to change.
"""

from __future__ import annotations

from typing import Callable

from grader.check import ERRORS, Check
from grader.checks import filter_episodes, generate_model, get_action, get_samples, init, play, solved, train
from grader.child import describe_submission
from grader.messages import Messages
from grader.sandbox import operation_key

CHECKS: list[Check] = [
    init.CHECK,
    generate_model.CHECK,
    get_action.CHECK,
    get_samples.CHECK,
    filter_episodes.CHECK,
    train.CHECK,
    play.CHECK,
    solved.CHECK,
]

ENGINE_OPERATIONS: tuple[Callable, ...] = (describe_submission,)
"""Operations of the grading engine itself, not of one check."""


def check_ids(checks: list[Check] | None = None) -> list[str]:
    return [check.id for check in (CHECKS if checks is None else checks)]


def methods(checks: list[Check] | None = None) -> list[str]:
    """The contract's methods that the checks grade, in report order."""
    named = [check.method for check in (CHECKS if checks is None else checks) if check.method]
    return list(dict.fromkeys(named))


def operations() -> dict[str, Callable]:
    """Every operation the child may run, by its key: the engine's and those of the registered checks."""
    table: dict[str, Callable] = {}
    for operation in ENGINE_OPERATIONS + tuple(op for check in CHECKS for op in check.operations):
        table[operation_key(operation)] = operation
    return table


def message_tables(checks: list[Check] | None = None) -> list[Messages]:
    """Every table of messages the grader can say: the shared ones, then each check's (``--list-messages``)."""
    shared = [ERRORS]
    own = [check.messages for check in (CHECKS if checks is None else checks) if check.messages is not None]
    return list(dict.fromkeys([*shared, *own]))
