"""The child's serving loop, in-process with a scripted channel: each operation's answer, the student's
exceptions described (SystemExit, input(), a KeyError of its own), the output captured and bounded, stop."""

from __future__ import annotations

import builtins

from grader.sandbox import worker
from grader.sandbox.child import OUTPUT_KEPT, Child, no_input, operation


@operation(reseed=False)
def student_says(child, what: str):
    """Stands in for an operation that calls the student's code."""
    if what == "exit":
        raise SystemExit(3)
    if what == "input":
        return builtins.input("your move? ")
    if what == "key":
        return {}["missing"]
    if what == "print":
        print("x" * (OUTPUT_KEPT * 3))
        return "printed"
    return what


class Channel:
    def __init__(self, *messages):
        self.inbox = list(messages)
        self.sent = []

    def receive(self):
        if not self.inbox:
            raise EOFError
        return self.inbox.pop(0)

    def send(self, message):
        self.sent.append(message)


def child(*messages) -> Child:
    serving = Child(Channel(*messages), "/nowhere/student.py", seed=1)
    serving.operations = {"op": student_says}
    return serving


def answers(*whats) -> list[dict]:
    serving = child(*[("op", "op", {"what": what}) for what in whats], ("stop", "", {}), ("op", "op", {"what": "x"}))
    saved = builtins.input
    builtins.input = no_input
    try:
        worker.serve(serving)
    finally:
        builtins.input = saved
    return [message[1] for message in serving.channel.sent]


def test_each_operation_is_answered_until_stop():
    first, second = answers("hello", "again")  # the operation after stop is never run
    assert first["value"] == "hello" and second["value"] == "again" and "error" not in first


def test_the_students_exits_and_keyboard_and_errors_are_described_as_theirs():
    exit_, input_, key = answers("exit", "input")[0], answers("input")[0], answers("key")[0]
    assert exit_["error"]["kind"] == "exit" and exit_["error"]["message"] == "sys.exit(3)"
    assert input_["error"]["kind"] == "input"
    assert key["error"]["kind"] == "error" and key["error"]["type"] == "KeyError"  # not "unknown operation"


def test_an_unknown_operation_is_the_graders_error():
    serving = child(("op", "grader.checks.nothing", {}))
    worker.serve(serving)
    assert serving.channel.sent[0][1]["error"]["kind"] == "grader"


def test_what_an_operation_prints_is_kept_up_to_a_bound_and_counted():
    (printed,) = answers("print")
    assert printed["value"] == "printed" and len(printed["output"]) == OUTPUT_KEPT
    assert printed["output_chars"] == OUTPUT_KEPT * 3 + 1


def test_a_hang_up_ends_the_loop():
    serving = child()
    worker.serve(serving)  # EOF at once: returns
    assert serving.channel.sent == []
