"""A sandbox whose child is a script, for unit tests of the checks' and the engine's decisions.

Each operation a check asks for is answered by the test: a value, an
``Outcome`` (an error, a timeout...), or a function of the arguments (and
the envs the check serves) that returns either. No process, no TensorFlow.

    sandbox = FakeSandbox({build_agent: {"env_is_self_env": True, ...}})
    ctx = fake_context(sandbox)
    result = Result("init", 10)
    check_init(ctx, result)
"""

from __future__ import annotations

import threading
from typing import Any, Callable

from grader import registry
from grader.check import Context, Result
from grader.sandbox.runner import Outcome


class FakeSandbox:
    def __init__(self, answers: dict[Callable, Any] | None = None, load: dict | None = None):
        self.answers = dict(answers or {})
        self.load = load if load is not None else {"counts": {"steps": 0, "fits": 0}}
        self.calls: list[tuple[Callable, dict, float]] = []
        self.deadline: float | None = None
        self.stop = threading.Event()
        self.closed = False

    def call(self, operation, arguments: dict | None = None, timeout: float = 30.0, envs: dict | None = None):
        arguments = arguments or {}
        self.calls.append((operation, arguments, timeout))
        if operation not in self.answers:
            raise AssertionError(f"the test gave no answer for {operation.__name__}")
        answer = self.answers[operation]
        if callable(answer) and not isinstance(answer, Outcome):
            answer = answer(arguments, envs) if envs is not None else answer(arguments)
        return answer if isinstance(answer, Outcome) else Outcome(value=answer)

    def start(self) -> dict:
        return self.load

    def close(self) -> None:
        self.closed = True

    def called(self, operation) -> list[dict]:
        """The arguments of every call of ``operation``, in order."""
        return [arguments for op, arguments, _timeout in self.calls if op is operation]


def fake_context(sandbox: FakeSandbox | None = None, description: dict | None = None,
                 results: dict[str, Result] | None = None, budget: float = 60.0, seed: int = 1) -> Context:
    """A Context on ``sandbox`` for a file that defines every method of the contract (no TODO left)."""
    ctx = Context(sandbox or FakeSandbox(), seed, budget, False, lambda line: None, registry.CHECKS)
    methods = {method: {"todo": False, "required": []} for method in registry.methods()}
    ctx.description = description if description is not None else {
        "has_agent": True, "classes": ["Agent"], "methods": methods, "defined": sorted(methods)}
    ctx.results = dict(results or {})
    return ctx


def raised(message: str, type: str = "ValueError", kind: str = "error", traceback: str = "", **extra) -> Outcome:
    """What the child reports when the student's code raised."""
    return Outcome(error={"type": type, "message": message, "traceback": traceback, "kind": kind,
                          "in_student_code": bool(traceback), "functions": extra.pop("functions", []), **extra})


def timed_out(seconds: float = 30.0) -> Outcome:
    """What the sandbox reports when an operation did not finish in its time."""
    return Outcome(error={"kind": "timeout", "type": "Timeout", "traceback": "",
                          "message": f"did not finish within {seconds:.0f} s"})
