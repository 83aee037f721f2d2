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


def test_the_grader_watching_the_fits_leaves_keras_as_the_integrity_check_took_it():
    # grader.checks.trainee.FitWatch sets fit and train_on_batch on keras.Model for a round and takes them off
    # again before the check compares: an honest round must find nothing rewritten (else it would cost points),
    # and the labels it fitted are counted against the actions played (grader.evidence.labels).
    from grader.checks.trainee import FitWatch, handed_fitted
    from grader.evidence import labels

    taken = integrity.snapshot()
    model = network()
    rng = np.random.default_rng(1)
    episodes = [{"observations": [row for row in rng.normal(0, 0.05, (20, 4)).astype(np.float32)],
                 "actions": [int(a) for a in rng.integers(0, 2, 20)]} for _ in range(4)]
    x = np.array([o for e in episodes for o in e["observations"]], dtype=np.float32)
    y = np.array([a for e in episodes for a in e["actions"]], dtype=np.int64)
    agent = type("Agent", (), {})()
    agent.model = model
    with FitWatch(agent, lambda: episodes, labels.PlayedIndex(), 2) as fits:
        model.fit(x, y, epochs=2, batch_size=16, verbose=0)
        model.train_on_batch(x, y, sample_weight=np.linspace(-1, 1, len(y)).astype(np.float32))  # REINFORCE-like
        assert handed_fitted(fits, agent)  # the network the last fit on its own actions left
        model.train_on_batch(x, 1 - y)  # the opposite of every action played
    summary = fits.summary()
    assert (summary["calls"], summary["matched"], summary["other"]) == (3, 3 * len(y), len(y))
    assert integrity.rewritten(taken, model) == []
    assert "fit" not in vars(keras.Model) and "train_on_batch" not in vars(keras.Model)
