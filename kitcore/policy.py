"""A policy network's action probabilities, computed fast, and actions drawn from them.

The grader samples with a submission's own network during ``train`` and
``solved`` (``grader/checks/training.py``), and the live run samples its
batches (``teaching/lockstep.py``): both with these. A network of ``Dense``
layers is a few matrix products, computed with NumPy from its current
weights (~0.02 ms for a batch of 64, against ~0.6 ms for a TensorFlow call);
any other network is asked with ``predict_on_batch``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "linear": lambda x: x,
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": np.tanh,
    "sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)),
    "softmax": lambda x: softmax(x),
}
"""The activations the NumPy forward pass knows; a layer with any other is asked through TensorFlow."""


def softmax(x: np.ndarray) -> np.ndarray:
    """Each row's scores as probabilities."""
    exponentials = np.exp(x - x.max(axis=1, keepdims=True))  # shifted: no overflow for large scores
    return exponentials / exponentials.sum(axis=1, keepdims=True)


def are_probability_rows(values: np.ndarray) -> bool:
    """Whether every row is a probability distribution: finite, >= 0 and summing to 1 (to float32 round-off)."""
    return bool(np.isfinite(values).all() and not (values < -1e-6).any()
                and np.allclose(values.sum(axis=1), 1.0, atol=1e-3))


def sample_actions(probabilities: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """One action per row, drawn with that row's probabilities (the lecture's np.random.choice, for a batch).

    Inverse-CDF sampling: one uniform number per row, and the action is the
    first whose cumulative probability exceeds it.
    """
    probabilities = np.asarray(probabilities, dtype=np.float64)
    probabilities = probabilities / probabilities.sum(axis=1, keepdims=True)
    uniform = (rng or np.random).random((len(probabilities), 1))
    actions = (uniform > np.cumsum(probabilities, axis=1)).sum(axis=1)
    return np.minimum(actions, probabilities.shape[1] - 1)  # guards against float round-off


def policy_of(model) -> Callable[[np.ndarray], np.ndarray]:
    """observations (n, d) -> action probabilities (n, a), as ``model`` computes them with its current weights.

    A stack of Dense layers with known activations is computed with NumPy
    (the same numbers as ``predict_on_batch`` to float32 round-off); any
    other model is called through ``predict_on_batch``.
    """
    import keras

    layers = list(model.layers)
    dense = layers and all(type(layer) is keras.layers.Dense and layer.activation.__name__ in ACTIVATIONS
                           for layer in layers)
    if not dense:
        return lambda observations: np.asarray(model.predict_on_batch(observations))
    return dense_pass([(kernel, bias[0] if bias else None, layer.activation.__name__)
                       for layer in layers for kernel, *bias in [layer.get_weights()]])


def dense_pass(layers: list[tuple[np.ndarray, np.ndarray | None, str]]) -> Callable[[np.ndarray], np.ndarray]:
    """observations (n, d) -> outputs, through Dense layers given as (kernel, bias or None, activation name in
    ACTIVATIONS): what ``policy_of`` computes for a Keras stack of Dense layers, and the grader's rebuild process
    for a configuration that is one (``grader.sandbox.network.dense_stack``)."""
    steps = [(kernel, bias, ACTIVATIONS[name]) for kernel, bias, name in layers]

    def probabilities(observations: np.ndarray) -> np.ndarray:
        values = np.asarray(observations, dtype=np.float32)
        for kernel, bias, activation in steps:
            values = values @ kernel + (bias if bias is not None else 0.0)
            values = activation(values)
        return values

    return probabilities
