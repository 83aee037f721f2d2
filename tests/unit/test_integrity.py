"""grader.sandbox.integrity: code the grader reads a network through, rewritten, is named; honest changes to a
network's weights never are. On a stand-in for Keras (no TensorFlow here); tests/test_integrity.py plays the
same with real Keras training of every kind."""

from __future__ import annotations

import sys
import types

import pytest

from grader.checks import trainee
from grader.sandbox import integrity


@pytest.fixture
def keras(monkeypatch):
    """A stand-in ``keras`` package: Model inherits get_weights from Layer, as Keras' own does."""
    package = types.ModuleType("keras")
    module = types.ModuleType("keras.src.layer")
    sys.modules["keras.src.layer"] = module

    class Layer:
        def __init__(self):
            self.weights_now = [1.0]

        def get_weights(self):
            return list(self.weights_now)

        @property
        def weights(self):
            return self.weights_now

    class Model(Layer):
        def to_json(self):
            return "{}"

    for owner in (Layer, Model):
        owner.__module__, owner.__qualname__ = "keras.src.layer", owner.__name__
    module.Layer, module.Model = Layer, Model
    package.Model, package.Layer = Model, Layer
    monkeypatch.setitem(sys.modules, "keras", package)
    monkeypatch.setitem(sys.modules, "keras.src.layer", module)
    return package


def test_an_honest_change_of_the_weights_rewrites_nothing(keras):
    taken = integrity.snapshot()
    model = keras.Model()
    model.weights_now = [2.0]  # an optimizer's step, set_weights, assign: the weights, never the code
    model.history = {"loss": [0.5]}  # what training keeps on the model
    assert integrity.rewritten(taken, model) == []


def test_a_patched_inherited_method_is_named(keras):
    taken = integrity.snapshot()
    real = keras.Model.get_weights
    keras.Model.get_weights = lambda model: real(model)  # set on Model, which only inherited it
    assert integrity.rewritten(taken, keras.Model()) == ["keras.src.layer.Model.get_weights"]


def test_a_replaced_method_and_a_swapped_code_object_are_named(keras, monkeypatch):
    taken = integrity.snapshot()
    monkeypatch.setattr(keras.Layer, "get_weights", lambda layer: [0.0])
    monkeypatch.setattr(trainee.export_model, "__code__", (lambda child, handle: {}).__code__)
    assert integrity.rewritten(taken, None) == ["grader.checks.trainee.export_model", "keras.src.layer.Layer.get_weights"]


def test_an_instance_attribute_shadowing_what_the_network_is_read_through_is_named(keras):
    taken = integrity.snapshot()
    model = keras.Model()
    model.get_weights = lambda: [0.0]
    assert integrity.rewritten(taken, model) == ["Model(?).get_weights"]


def test_the_kits_own_functions_are_watched_and_nothing_without_a_snapshot():
    taken = integrity.snapshot()
    assert "grader.checks.trainee.export_model" in taken and "grader.checks.trainee.GraderSampler.__call__" in taken
    assert integrity.rewritten(None) == [] and integrity.rewritten({}) == []
