"""grader.sandbox.integrity with real Keras: every honest way of changing a network's weights leaves the code the
grader reads it through as it was; a patch of that code is named (docs/grader.md, "What takes points")."""

from __future__ import annotations

import numpy as np
import pytest

keras = pytest.importorskip("keras")

import grader.checks.trainee  # noqa: E402,F401 - the grader's side of training, as the child has it loaded
from grader.sandbox import integrity  # noqa: E402


def network(hidden: int = 16):
    model = keras.Sequential([keras.Input(shape=(4,)), keras.layers.Dense(hidden, activation="relu"),
                              keras.layers.Dense(2, activation="softmax")])
    model.compile(optimizer=keras.optimizers.Adam(0.01), loss="sparse_categorical_crossentropy")
    return model


def test_every_honest_way_of_learning_rewrites_nothing(tmp_path):
    import tensorflow as tf

    taken = integrity.snapshot()
    model = network()
    x, y = np.random.default_rng(0).normal(size=(32, 4)).astype(np.float32), np.arange(32) % 2
    model.fit(x, y, epochs=2, verbose=0)
    model.train_on_batch(x, y)
    optimizer = keras.optimizers.SGD(0.1, momentum=0.9)  # a GradientTape loop with an optimizer of its own
    with tf.GradientTape() as tape:
        loss = keras.losses.sparse_categorical_crossentropy(y, model(x))
    optimizer.apply_gradients(zip(tape.gradient(loss, model.trainable_variables), model.trainable_variables))
    model.set_weights([weight * 0.9 for weight in model.get_weights()])  # hill climbing, an evolution strategy
    model.layers[0].kernel.assign(model.layers[0].kernel * 1.1)
    model.layers[0].bias.assign_add(np.ones(16, np.float32))
    model.save_weights(str(tmp_path / "best.weights.h5"))  # restoring the best network of its own run
    model.load_weights(str(tmp_path / "best.weights.h5"))
    restarted = network()  # a restart from a fresh model, and a clone
    clone = keras.models.clone_model(restarted)
    clone.compile(optimizer="rmsprop", loss="sparse_categorical_crossentropy")
    clone.fit(x, y, verbose=0)
    model.predict_on_batch(x), model.predict(x, verbose=0), model.to_json(), model(x, training=False)
    assert integrity.rewritten(taken, model) == [] and integrity.rewritten(taken, clone) == []


def test_a_patched_get_weights_and_a_shadowing_attribute_are_named():
    taken = integrity.snapshot()
    model = network()
    assert "get_weights" not in vars(keras.Model)  # inherited: a patch sets it on the class
    real = keras.Model.get_weights
    keras.Model.get_weights = lambda self: real(self)
    try:
        found = integrity.rewritten(taken, model)
    finally:
        del keras.Model.get_weights  # as it was, for the tests after this one
    assert any(name.endswith("Model.get_weights") for name in found), found
    model.layers[0].call = lambda inputs: inputs
    assert any(name.endswith(".call") for name in integrity.rewritten(taken, model))
