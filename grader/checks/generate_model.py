"""``generate_model``: a compiled Keras model, (None, d) -> (None, a), probability rows, trainable."""

from __future__ import annotations

from typing import Any

import numpy as np

from grader.check import Check, Context, Result, call
from grader.child import Child, operation
from kitcore.policy import are_probability_rows

MODEL_SIZES = [(4, 2), (6, 3), (2, 3), (8, 5)]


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
        if value["type"] == "NoneType":
            result.fail(f"{what} returned None: not implemented yet (build, compile and return a Keras model).")
            break
        if not value["is_keras"]:
            result.fail(f"{what} returned a {value['type']}, expected a keras.Model (keras.Sequential([...])).")
            break
        problems = []
        expected_shape = [8, num_actions]
        if value.get("output_shape") != expected_shape:
            got = value.get("output_shape")
            hint = " The output layer looks hard-coded: use num_output_dim." if got and got[-1] == 2 else ""
            problems.append(f"on a batch of shape (8, {num_inputs}) it returned shape {tuple(got) if got else got}, "
                            f"expected (8, {num_actions}).{hint}")
        elif value.get("input_shape") not in (None, [None, num_inputs]):
            problems.append(f"its input shape is {tuple(value['input_shape'])}, expected (None, {num_inputs}): "
                            "use keras.Input((num_input_dim,)).")
        else:
            outputs = np.asarray(value["outputs"])
            sums = outputs.sum(axis=1)
            if not are_probability_rows(outputs):
                problems.append(f"its output rows are not probabilities (row sums {np.round(sums[:3], 3).tolist()}..., "
                                "min value {:.3g}): put activation=\"softmax\" on the output layer.".format(outputs.min()))
        if not problems:
            if not value.get("compiled"):
                problems.append("the model is not compiled: call model.compile(optimizer=..., loss=...) before returning it.")
            elif "crossentropy" not in str(value.get("loss", "")).lower().replace("_", ""):
                problems.append(f"its loss is {value.get('loss')!r}; the cross-entropy method needs a cross-entropy loss "
                                "(\"sparse_categorical_crossentropy\" for integer labels, \"categorical_crossentropy\" for one-hot).")
            elif "label_format" not in value:
                errors = "; ".join(f"{k} labels: {v}" for k, v in value.get("fit_errors", {}).items())
                problems.append(f"model.train_on_batch failed with both label formats ({errors}).")
            elif not value["after"] > value["before"] + 0.05:
                problems.append(f"after 30 training steps towards one action its probability went from "
                                f"{value['before']:.2f} to {value['after']:.2f}: the model does not learn "
                                "(a learning rate of 0? trainable=False?).")
        if problems:
            result.fail(f"{what}: " + " ".join(problems))
        else:
            passed += 1
            result.details.append(f"{what}: ok, {value['label_format']} labels, loss {value['loss']}")
    if passed == len(MODEL_SIZES):
        result.score = result.max_score


@operation
def build_model(child: Child, num_inputs: int, num_actions: int) -> dict:
    """Build a model for (num_inputs, num_actions) and probe it."""
    import keras

    agent = child.prepared_agent(num_inputs, num_actions)
    model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
    result: dict[str, Any] = {"type": type(model).__name__, "is_keras": isinstance(model, keras.Model)}
    if model is None or not isinstance(model, keras.Model):
        return result
    rng = np.random.default_rng(child.seed)
    inputs = np.concatenate([rng.normal(size=(6, num_inputs)), 10 * rng.normal(size=(2, num_inputs))]).astype(np.float32)
    outputs = np.asarray(model.predict_on_batch(inputs))
    result["output_shape"] = list(outputs.shape)
    result["outputs"] = outputs.astype(np.float64)
    result["input_shape"] = shape_or_none(model, "input_shape")
    result["declared_output_shape"] = shape_or_none(model, "output_shape")
    result["compiled"] = bool(getattr(model, "compiled", False)) and getattr(model, "optimizer", None) is not None
    loss = getattr(model, "loss", None)
    result["loss"] = loss if isinstance(loss, str) else getattr(loss, "name", None) or getattr(loss, "__name__", None) or type(loss).__name__
    if not result["compiled"] or outputs.shape != (len(inputs), num_actions):
        return result
    # Trainable: fit towards "always the last action" and see it become likelier.
    x = rng.normal(size=(64, num_inputs)).astype(np.float32)
    labels = {"integer": np.full(64, num_actions - 1, dtype=np.int64),
              "one-hot": np.eye(num_actions, dtype=np.float32)[np.full(64, num_actions - 1)]}
    before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
    errors = {}
    for attempt, (name, y) in enumerate(labels.items()):
        if attempt:  # a failed first fit can leave the model's compiled step unusable: a fresh model
            model = agent.generate_model(num_input_dim=num_inputs, num_output_dim=num_actions)
            before = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
        try:
            for _ in range(30):
                model.train_on_batch(x, y)
        except Exception as error:  # the other label format may still work
            errors[name] = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:300]}" if str(error).strip() else type(error).__name__
            continue
        after = float(np.mean(np.asarray(model.predict_on_batch(x))[:, -1]))
        result.update(label_format=name, before=before, after=after)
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
              check_generate_model, operations=(build_model,))
