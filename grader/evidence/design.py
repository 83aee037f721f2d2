"""What a submission built and how it learned under the grader's settings: for the lecturer's discussion of designs.

The design is read from what the grader recorded, never from the student's
code running: the network's Keras configuration as the grader's process
received it to rebuild the network (its layers, and its ``compile_config``:
the optimizer, its learning rate, the loss), and the optimizer's step count
after each round (``grader.checks.trainee.optimizer_steps``), from which the
gradient steps per iteration are observed. How it learned comes from the
training the grader ran with the same settings for everyone (rounds of
``train(percentile=70, num_iterations=5, num_episodes=16)``, a check-up
after each): the iterations and seconds to the first check-up that passed,
the evaluation's mean and its 95 % interval, or how far it got.

Nothing here costs a point or raises: what is not recorded is None (the
report says "not read").
"""

from __future__ import annotations

import json
import math
import statistics

CHECKS = ("solved", "train")
"""Whose training is read, the first that trained: solved trains under the budget, train for a few rounds."""


def design_of(results) -> dict:
    """The design and its learning, from the results of one grade (a check's ``facts``); {} when no check
    trained. Never raises."""
    try:
        return _design_of(results)
    except Exception:  # noqa: BLE001 - a record that is not what the grader writes reads as nothing read
        return {}


def _design_of(results) -> dict:
    by_id = {result.id: result for result in results or []}
    for check_id in CHECKS:
        result = by_id.get(check_id)
        curve = result and (result.facts.get("curve") or result.facts.get("training_curve"))
        if curve and curve.get("iterations"):
            return {"check": check_id, **network_design(curve.get("network_config")), **learning(curve)}
    return {}


def network_design(config: str | None) -> dict:
    """Layers, hidden units, activations, optimizer, learning rate and loss from a Keras model's JSON
    (``model.to_json()``); each None when it is not there."""
    found: dict = {"layers": None, "hidden_units": None, "activations": None, "optimizer": None,
                   "learning_rate": None, "loss": None}
    try:
        data = json.loads(config) if config else None
    except (TypeError, ValueError):
        data = None
    if not isinstance(data, dict):
        return found
    layers = [layer for layer in _layers(data) if isinstance(layer, dict) and layer.get("class_name") != "InputLayer"]
    if layers:
        found["layers"] = [_layer(layer) for layer in layers]
        dense = [layer for layer in found["layers"] if layer["units"] is not None]
        found["hidden_units"] = sum(layer["units"] for layer in dense[:-1]) if dense else None
        found["activations"] = [layer["activation"] for layer in found["layers"]]
    compiled = data.get("compile_config")
    if isinstance(compiled, dict):
        found.update(_compiled(compiled))
    return found


def _layers(data: dict) -> list:
    config = data.get("config")
    layers = config.get("layers") if isinstance(config, dict) else None
    return layers if isinstance(layers, list) else []


def _layer(layer: dict) -> dict:
    config = layer.get("config") if isinstance(layer.get("config"), dict) else {}
    units = config.get("units")
    activation = config.get("activation")
    return {"kind": str(layer.get("class_name", "?"))[:40],
            "units": int(units) if isinstance(units, int) and not isinstance(units, bool) else None,
            "activation": activation[:40] if isinstance(activation, str) else None}


def _compiled(compiled: dict) -> dict:
    optimizer = compiled.get("optimizer")
    found: dict = {}
    if isinstance(optimizer, dict):
        found["optimizer"] = str(optimizer.get("class_name"))[:40] if optimizer.get("class_name") else None
        rate = (optimizer.get("config") or {}).get("learning_rate") if isinstance(optimizer.get("config"),
                                                                                  dict) else None
        if isinstance(rate, (int, float)) and not isinstance(rate, bool) and math.isfinite(rate):
            found["learning_rate"] = float(f"{rate:.3g}")  # float32's 0.009999999776 is the 0.01 written
        elif isinstance(rate, dict):  # a schedule: its kind, no single rate
            found["learning_rate"] = None
            found["schedule"] = str(rate.get("class_name", "a schedule"))[:40]
    elif isinstance(optimizer, str):
        found["optimizer"] = optimizer[:40]
    loss = compiled.get("loss")
    found["loss"] = loss[:60] if isinstance(loss, str) else (
        str(loss.get("class_name"))[:60] if isinstance(loss, dict) and loss.get("class_name") else None)
    return found


def learning(curve: dict) -> dict:
    """How the training the grader ran went: iterations and seconds to the first passing check-up, the
    gradient steps per iteration observed, the evaluation (solved's), the best check-up's mean."""
    checkups = curve.get("checkups") or []
    rounds = curve.get("rounds") or []
    first = next((index for index, checkup in enumerate(checkups) if checkup.get("passed")), None)
    means = [checkup["mean"] for checkup in checkups if checkup.get("mean") is not None]
    found = {"iterations_to_solve": checkups[first]["iteration"] if first is not None else None,
             "seconds_to_solve": None, "iterations": len(curve.get("iterations") or []),
             "seconds": rounds[-1]["seconds"] if rounds else None,
             "steps_per_iteration": steps_per_iteration(rounds),
             "best_checkup": max(means) if means else None,
             "restarted": len({entry.get("agent") for entry in rounds}) > 1}
    if first is not None and first < len(rounds) and rounds[first].get("iteration") == checkups[first]["iteration"]:
        found["seconds_to_solve"] = rounds[first]["seconds"]
    if curve.get("final") is not None:
        found["evaluation"] = {"mean": float(curve["final"]), "half": curve.get("final_half"),
                               "episodes": curve.get("final_episodes")}
    return found


def steps_per_iteration(rounds: list[dict]) -> float | None:
    """The median over rounds of the optimizer's steps in a round per iteration in it, counted from 0 for each
    agent (a fresh start's optimizer starts again); None when no round's count could be read or none moved (an
    optimizer of its own, not self.model's, or a new one each time)."""
    rates = []
    iteration, steps, agent = 0, 0, None
    for entry in rounds:
        if entry.get("agent") != agent:
            steps, agent = 0, entry.get("agent")
        now, done = entry.get("optimizer_steps"), entry.get("iteration", 0) - iteration
        if isinstance(now, int) and isinstance(steps, int) and done > 0 and now > steps:
            rates.append((now - steps) / done)
        iteration, steps = entry.get("iteration", 0), now
    return round(statistics.median(rates), 1) if rates else None
