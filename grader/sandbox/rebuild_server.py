"""The rebuild process's own side: its first lines (``BOOT``), then ``serve``, which answers the grader's requests
(rebuild, play, probabilities) with ``grader.sandbox.network``'s work; and the frames both ends send.

It runs as sources the grader handed over (``network.SOURCES``), not from the kit's folder
(``grader.sandbox.rebuild_process`` says why), so it imports only the modules shipped before it: ``wire`` and
``containment``.
"""

from __future__ import annotations

import os
import sys

from grader.sandbox import containment, wire

BOOT = r"""
import json, os, sys, types
excluded = set(json.loads(sys.argv[1]))
sys.path[:] = [entry for entry in sys.path if entry and os.path.realpath(entry) not in excluded]
stdin = os.fdopen(os.dup(0), "rb")
protocol = os.fdopen(os.dup(1), "wb")
null = os.open(os.devnull, os.O_RDWR)
os.dup2(null, 0)
os.dup2(null, 1)
header = stdin.read(4)
setup = json.loads(stdin.read(int.from_bytes(header, "big")))
for name, source in setup["modules"]:
    parts = name.split(".")
    for end in range(1, len(parts)):  # every package above the module, as an empty holder
        above = ".".join(parts[:end])
        if above not in sys.modules:
            holder = types.ModuleType(above)
            holder.__path__ = []
            sys.modules[above] = holder
            if end > 1:
                setattr(sys.modules[".".join(parts[:end - 1])], parts[end - 1], holder)
    package, _, leaf = name.rpartition(".")
    module = types.ModuleType(name)
    module.__file__ = "<" + name + ">"
    sys.modules[name] = module
    if package:
        setattr(sys.modules[package], leaf, module)
    exec(compile(source, "<" + name + ">", "exec"), module.__dict__)
sys.modules[setup["serve"]].serve(stdin, protocol, setup)
"""
"""The rebuild process's first lines: the sources handed over become modules, in their order (each after those it
imports), then the ``serve`` of the module ``setup["serve"]`` names (this one)."""

NETWORK = "grader.sandbox.network"
"""The module whose work the rebuild process does (``setup["network"]``): the last of the sources handed over."""


def write_frame(stream, data: bytes) -> None:
    stream.write(len(data).to_bytes(4, "big") + data)
    stream.flush()


def read_frame(stream) -> bytes:
    header = stream.read(4)
    if len(header) < 4:
        raise EOFError
    size = int.from_bytes(header, "big")
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return data


def serve(stdin, out, setup: dict) -> None:
    """The rebuild process: import gymnasium (and Keras, where ``setup["keras"]`` asks for it), confine itself, then
    answer requests until the grader hangs up; a network only Keras can rebuild, where it was not imported, is
    answered "needs_keras" (the grader starts it again with Keras)."""
    import collections

    network = sys.modules[setup["network"]]
    keras_allowed = bool(setup.get("keras"))
    try:
        import gymnasium  # noqa: F401
        if keras_allowed:  # a stack of Dense layers needs no Keras (network.dense_stack): imported only when asked
            import keras  # noqa: F401
    except Exception as error:  # noqa: BLE001
        write_frame(out, wire.dumps({"error": f"{type(error).__name__}: {error}"[:300]}))
        return
    _confine(setup.get("plan") or {})
    write_frame(out, wire.dumps({"ready": True}))
    models: collections.OrderedDict = collections.OrderedDict()
    while True:
        try:
            request = wire.loads(read_frame(stdin))
        except EOFError:
            os._exit(0)
        try:
            reply = _answer(network, request, models, keras_allowed)
        except Exception as error:  # noqa: BLE001 - whatever the network does, an answer
            reply = {"error": f"{type(error).__name__}: {str(error)[:300]}"}
        while len(models) > 8:
            models.popitem(last=False)
        write_frame(out, wire.dumps(reply))


def _confine(plan: dict) -> None:
    """Before a first request: confined as a child is (``grader.sandbox.containment``), where the plan is active."""
    if plan.get("active"):
        try:
            containment.set_limits(containment.PROCESS_LIMIT + containment.tasks_of(os.getuid()))
            containment.no_new_privileges()
            if plan.get("landlock"):
                containment.restrict_landlock(plan["landlock"], containment.read_rules(plan))
            if plan.get("seccomp"):
                containment.deny_calls()
        except OSError:
            pass  # the grader's own side: as contained as the kernel allows


def _answer(network, request: dict, models, keras_allowed: bool = True) -> dict:
    try:
        policy = network.rebuild_here(request["config"], request["weights"], models, keras_allowed)
    except network.NeedsKeras:
        return {"needs_keras": True}
    except network.NetworkRefused as refusal:
        return {"refused": str(refusal)}
    models.move_to_end(request["config"])
    if request["op"] == "rebuild":
        return {"ok": True}
    if request["op"] == "probabilities":
        return {"probabilities": policy(request["observations"])}
    if request["op"] == "many":
        return network.play_many(policy, request["env_id"], request["count"], request["seed"], request["timeout"])
    return network.play(policy, request["env_id"], request["seeds"], request["timeout"], request["give_up_below"])
