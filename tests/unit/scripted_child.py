"""A stand-in for grader.sandbox.worker.main that speaks the grader's wire format without TensorFlow or a submission.

What it does is chosen by the name of the "submission" path it is given
(``import-hangs``, ``import-dies``, ``garbage``), then by the operation asked:
``echo`` answers its arguments, ``sleep`` never answers, ``exit`` ends the
process, ``env`` asks the grader's env for a step first. Used by
``tests/unit/test_sandbox_life.py`` to drive the sandbox's child life cycle in
a real process.
"""

from __future__ import annotations

import os
import time

from grader.sandbox import wire


def main(connection, path: str, seed: int, kit_root: str, user=None, operations=(), plan=None) -> None:
    name = os.path.basename(path)
    if name == "import-hangs":
        time.sleep(60)
    if name == "import-dies":
        os._exit(3)
    if name == "garbage":
        connection.send_bytes(b"\xff not json")
        time.sleep(60)
    if plan:  # the real child confines itself first and says so: this one applies nothing and says that
        connection.send_bytes(wire.dumps(("contained", {"failed": [], "landlock": 0, "seconds": 0.0})))
    connection.send_bytes(wire.dumps(("ready", {"counts": {}, "seconds": 0.0, "output": "", "output_chars": 0})))
    while True:
        kind, operation, arguments = wire.loads(connection.recv_bytes())
        if kind == "stop":
            os._exit(0)
        short = operation.rsplit(".", 1)[-1]
        if short == "sleep":
            time.sleep(60)
        if short == "exit":
            os._exit(7)
        value = arguments
        if short == "env":
            connection.send_bytes(wire.dumps(("env", 0, "step", [1])))
            value = {"env said": wire.loads(connection.recv_bytes())}
        connection.send_bytes(wire.dumps(("result", {"value": value, "seconds": 0.0, "output": "", "output_chars": 0})))


def echo(child, **arguments):
    """Operations by these names: the scripted child answers them itself."""


def sleep(child):
    pass


def exit(child):  # noqa: A001 - the operation's name
    pass


def env(child):
    pass


def unknown(child):
    pass
