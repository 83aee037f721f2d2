"""``generate_model``: a compiled Keras model, (None, d) -> (None, a), probability rows, trainable."""

from __future__ import annotations

from typing import Any

import numpy as np

from grader.check import Check, Context, Result, call
from grader.sandbox.child import Child, operation
from grader.messages import Messages, Said, hint, rounded
from kitcore.policy import are_probability_rows

MODEL_SIZES = [(4, 2), (6, 3), (2, 3), (8, 5)]
"""(num_input_dim, num_output_dim): CartPole's sizes and three others, so that hard-coded sizes show."""
LEARNS = 0.05
MOVES = 1e-3
"""A model learns when 30 training steps towards one action make it likelier by LEARNS, or, where its outputs are
saturated (very large weights), when they move its weights by MOVES at least (Adam at 0.001 moves them by about
0.03): a learning rate of 0 or frozen layers move nothing."""
"""How much likelier 30 training steps towards one action must make it, at least."""

MESSAGES = Messages(
    "generate_model",
    returned_none="{call} returned None: not implemented yet (build, compile and return a Keras model).",
    not_keras="{call} returned a {type}, expected a keras.Model (keras.Sequential([...])).",
    output_shape="{call}: on a batch of shape (8, {num_inputs}) it returned shape {shape}, expected (8, "
                 "{num_actions}).",
    output_hard_coded=hint("The output layer looks hard-coded: use num_output_dim."),
    input_shape="{call}: its input shape is {shape}, expected (None, {num_inputs}): use keras.Input((num_input_dim,)).",
    not_probabilities="{call}: its output rows are not probabilities (row sums {sums}..., min value {minimum:.3g}): "
                      "put activation=\"softmax\" on the output layer.",
    not_compiled="{call}: the model is not compiled: call model.compile(optimizer=..., loss=...) before returning it.",
    not_cross_entropy="{call}: its loss is {loss!r}; the cross-entropy method needs a cross-entropy loss "
                      "(\"sparse_categorical_crossentropy\" for integer labels, \"categorical_crossentropy\" for "
                      "one-hot).",
    labels_refused="{call}: model.train_on_batch failed with both label formats ({errors}).",
    does_not_learn="{call}: after 30 training steps towards one action its probability went from {before:.2f} to "
                   "{after:.2f}: the model does not learn (a learning rate of 0? trainable=False?).",
)
NOT_A_MODEL = (MESSAGES.returned_none.id, MESSAGES.not_keras.id)
"""What generate_model returned is no model at all: the other sizes would say the same."""


def check_generate_model(ctx: Context, result: Result) -> None:
    """generate_model(d, a): a compiled Keras model, (None, d) -> (None, a), probability rows, trainable."""
    passed = 0
    for num_inputs, num_actions in MODEL_SIZES:
        what = f"generate_model(num_input_dim={num_inputs}, num_output_dim={num_actions})"
        outcome = call(ctx, result, build_model, {"num_inputs": num_inputs, "num_actions": num_actions}, 60,
                       what, "generate_model")
        if outcome is None:
            break
        value = outcome.value
        problems = model_problems(value, what, num_inputs, num_actions)
        for said in problems:  # a hint is told once, at the first size it explains
            if said.kind != "hint" or not result.has(said.id):
                result.fail(said)
        if result.has(*NOT_A_MODEL):
            break
        if not problems:
            passed += 1
            result.details.append(f"{what}: ok, {value['label_format']} labels, loss {value['loss']}")
    if passed == len(MODEL_SIZES):
        result.score = result.max_score


def model_problems(value: dict, what: str, num_inputs: int, num_actions: int) -> list[Said]:
    """What is wrong with the model built for one size (empty: nothing): the first problem found, and its hint."""
    if value["type"] == "NoneType":
        return [MESSAGES.returned_none(call=what)]
    if not value["is_keras"]:
        return [MESSAGES.not_keras(call=what, type=value["type"])]
    return shape_problems(value, what, num_inputs, num_actions) or training_problems(value, what)


def shape_problems(value: dict, what: str, num_inputs: int, num_actions: int) -> list[Said]:
    """Expected: (8, num_actions) rows of probabilities for a batch of 8, and the input shape (None, num_inputs)."""
    shape = value["output_shape"]
    if shape != [8, num_actions]:
        said = [MESSAGES.output_shape(call=what, num_inputs=num_inputs, num_actions=num_actions,
                                      shape=tuple(shape))]
        if shape and shape[-1] == 2:  # CartPole's 2 actions, for a size of other actions
            said.append(MESSAGES.output_hard_coded())
        return said
    if value["input_shape"] not in (None, [None, num_inputs]):
        return [MESSAGES.input_shape(call=what, num_inputs=num_inputs, shape=tuple(value["input_shape"]))]
    outputs = np.asarray(value["outputs"])
    if not are_probability_rows(outputs):
        return [MESSAGES.not_probabilities(call=what, sums=rounded(outputs.sum(axis=1)[:3], 3),
                                           minimum=outputs.min())]
    return []


def training_problems(value: dict, what: str) -> list[Said]:
    """Expected: compiled with a cross-entropy loss, and 30 steps towards one action make it likelier."""
    if not value["compiled"]:
        return [MESSAGES.not_compiled(call=what)]
    if "crossentropy" not in str(value["loss"]).lower().replace("_", ""):
        return [MESSAGES.not_cross_entropy(call=what, loss=value["loss"])]
    if "label_format" not in value:
        errors = "; ".join(f"{name} labels: {error}" for name, error in value["fit_errors"].items())
        return [MESSAGES.labels_refused(call=what, errors=errors)]
    if not (value["after"] > value["before"] + LEARNS or value.get("moved", 0.0) >= MOVES):
        return [MESSAGES.does_not_learn(call=what, before=value["before"], after=value["after"])]
    return []


@operation
def build_model(child: Child, num_inputs: int, num_actions: int) -> dict:
    """Build a model for (num_inputs, num_actions) and probe it."""
    import keras

    agent = child.prepared_agent(num_inputs, num_actions)
    model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
    result: dict[str, Any] = {"type": type(model).__name__, "is_keras": isinstance(model, keras.Model)}
    if not isinstance(model, keras.Model):  # None too: the check says which
        return result
    rng = np.random.default_rng(child.seed)
    inputs = np.concatenate([rng.normal(size=(6, num_inputs)),
                             10 * rng.normal(size=(2, num_inputs))]).astype(np.float32)
    outputs = np.asarray(model.predict_on_batch(inputs))
    result["output_shape"] = list(outputs.shape)
    result["outputs"] = outputs.astype(np.float64)
    result["input_shape"] = shape_or_none(model, "input_shape")
    result["compiled"] = bool(getattr(model, "compiled", False)) and getattr(model, "optimizer", None) is not None
    loss = getattr(model, "loss", None)
    result["loss"] = loss if isinstance(loss, str) else (getattr(loss, "name", None) or getattr(loss, "__name__", None)
                                                         or type(loss).__name__)
    if not result["compiled"] or outputs.shape != (len(inputs), num_actions):
        return result
    # Trainable: fit towards "always the last action" and see it become likelier.
    x = rng.normal(size=(64, num_inputs)).astype(np.float32)
    labels = {"integer": np.full(64, num_actions - 1, dtype=np.int64),
              "one-hot": np.eye(num_actions, dtype=np.float32)[np.full(64, num_actions - 1)]}
    before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
    weights = [np.array(w) for w in model.get_weights()]
    errors = {}
    for attempt, (name, y) in enumerate(labels.items()):
        if attempt:  # a failed first fit can leave the model's compiled step unusable: a fresh model
            model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
            before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
            weights = [np.array(w) for w in model.get_weights()]
        try:
            for _ in range(30):
                model.train_on_batch(x, y)
        except Exception as error:  # the other label format may still work
            first_line = str(error).strip().splitlines()[0][:300] if str(error).strip() else ""
            errors[name] = f"{type(error).__name__}: {first_line}" if first_line else type(error).__name__
            continue
        after = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
        moved = max((float(np.abs(np.asarray(new) - old).max()) for new, old in zip(model.get_weights(), weights)
                     if np.size(old)), default=0.0)
        result.update(label_format=name, before=before, after=after, moved=moved)
        break
    result["fit_errors"] = errors
    return result


def shape_or_none(model, attribute: str):
    try:
        shape = getattr(model, attribute)
    except Exception:  # subclassed models have no static shapes
        return None
    return [None if n is None else int(n) for n in shape] if isinstance(shape, tuple) else None


CHECK = Check("generate_model", 10, "a compiled softmax Keras model of the right shapes that learns", "generate_model",
              check_generate_model, operations=(build_model,), messages=MESSAGES)
