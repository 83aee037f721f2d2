"""The grader's checks, in report order: the one list.

``--list``, ``--list-messages``, the report, the JSON (Gradescope's
``results.json``), the batch CSV's columns, the README's table of checks,
the points and the child's table of operations are all drawn from
``CHECKS``, which is found, not written: every module of ``grader/checks/``
that defines a ``CHECK`` (the grader's side, the child's operations and the
messages, side by side) is one. Adding a check is writing that one module;
``tests/unit/test_registry.py`` proves nothing else has to change.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Callable

from grader import checks as check_modules
from grader.checks import CONTRACT_METHODS
from grader import messages
from grader.check import ERRORS, Check
from grader.sandbox.child import describe_submission
from grader.messages import Messages
from grader.sandbox.runner import operation_key

def report_order(check: Check) -> tuple:
    """Checks of the contract's methods in the template's order, then any other, then the slow ones."""
    method = CONTRACT_METHODS.index(check.method) if check.method in CONTRACT_METHODS else len(CONTRACT_METHODS)
    return (check.slow, method, check.id)


def discover() -> list[Check]:
    """The ``CHECK`` of every module in ``grader/checks/``, in report order: a new check is one new module."""
    found = []
    for module_info in pkgutil.iter_modules(check_modules.__path__):
        module = importlib.import_module(f"{check_modules.__name__}.{module_info.name}")
        check = getattr(module, "CHECK", None)
        if isinstance(check, Check):
            found.append(check)
    return sorted(found, key=report_order)


CHECKS: list[Check] = discover()

ENGINE_OPERATIONS: tuple[Callable, ...] = (describe_submission,)
"""Operations of the grading engine itself, not of one check."""


def check_ids(checks: list[Check] | None = None) -> list[str]:
    return [check.id for check in (CHECKS if checks is None else checks)]


def methods(checks: list[Check] | None = None) -> list[str]:
    """The contract's methods that the checks grade and run through (their TODO markers are read), in report
    order."""
    named = [method for check in (CHECKS if checks is None else checks)
             for method in (check.method, *check.depends_on) if method]
    return list(dict.fromkeys(named))


def operations() -> dict[str, Callable]:
    """Every operation the child may run, by its key: the engine's and those of the registered checks."""
    table: dict[str, Callable] = {}
    for operation in ENGINE_OPERATIONS + tuple(op for check in CHECKS for op in check.operations):
        table[operation_key(operation)] = operation
    return table


def message_tables(checks: list[Check] | None = None) -> list[Messages]:
    """Every table of messages the grader can say: the shared ones (those of the modules imported so far: the
    engine's and the batch's are, wherever a grade runs), then each check's (``--list-messages``)."""
    own = [check.messages for check in (CHECKS if checks is None else checks) if check.messages is not None]
    others = [table for table in messages.ALL.values() if table is not ERRORS and table not in own]
    return list(dict.fromkeys([ERRORS, *others, *own]))


def find_message(message_id: str):
    """The message of that id in any table, or None (a result read back from an older grader's JSON)."""
    for table in message_tables():
        for message in table:
            if message.id == message_id:
                return message
    return None
