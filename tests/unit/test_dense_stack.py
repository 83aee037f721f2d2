"""The rebuild process's NumPy path: which configurations it reads as a stack of Dense layers (everything else
goes to Keras), and what it computes from their weights. Keras' own configurations of these networks are in
tests/test_parent_safety.py, which holds the two paths equal."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from grader.sandbox import network


def dense(units: int, activation: str, use_bias: bool = True, **extra) -> dict:
    config = {"name": f"dense_{units}", "trainable": True,
              "dtype": {"module": "keras", "class_name": "DTypePolicy", "config": {"name": "float32"},
                        "registered_name": None},
              "units": units, "activation": activation, "use_bias": use_bias,
              "kernel_initializer": {"module": "keras.initializers", "class_name": "GlorotUniform",
                                     "config": {"seed": None}, "registered_name": None},
              "bias_initializer": {"module": "keras.initializers", "class_name": "Zeros", "config": {},
                                   "registered_name": None},
              "kernel_regularizer": None, "bias_regularizer": None, "kernel_constraint": None,
              "bias_constraint": None, "quantization_config": None, **extra}
    return {"module": "keras.layers", "class_name": "Dense", "config": config, "registered_name": None,
            "build_config": {"input_shape": [None, 4]}}


def sequential(*layers: dict, inputs: int = 4) -> dict:
    first = {"module": "keras.layers", "class_name": "InputLayer",
             "config": {"batch_shape": [None, inputs], "dtype": "float32", "sparse": False, "ragged": False,
                        "name": "input_layer", "optional": False}, "registered_name": None}
    return {"module": "keras", "class_name": "Sequential",
            "config": {"name": "sequential", "trainable": True, "dtype": "float32", "layers": [first, *layers]},
            "registered_name": None, "build_config": {"input_shape": [None, inputs]}, "compile_config": {}}


THE_EXERCISE = sequential(dense(16, "relu"), dense(2, "softmax"))


def test_the_exercises_network_is_computed_as_its_weights_say():
    stack = network.dense_stack(json.dumps(THE_EXERCISE))
    assert stack is not None and stack.inputs == 4 and stack.layers == [(16, True, "relu"), (2, True, "softmax")]
    rng = np.random.default_rng(0)
    weights = [rng.normal(size=(4, 16)), rng.normal(size=16), rng.normal(size=(16, 2)), rng.normal(size=2)]
    observations = rng.normal(size=(5, 4)).astype(np.float32)
    hidden = np.maximum(observations @ weights[0].astype(np.float32) + weights[1].astype(np.float32), 0)
    scores = hidden @ weights[2].astype(np.float32) + weights[3].astype(np.float32)
    expected = np.exp(scores - scores.max(axis=1, keepdims=True))
    expected /= expected.sum(axis=1, keepdims=True)
    assert np.allclose(stack.policy(weights)(observations), expected, atol=1e-6)
    without_bias = network.dense_stack(json.dumps(sequential(dense(3, "tanh", use_bias=False), dense(2, "softmax"))))
    assert without_bias.policy([np.ones((4, 3)), np.ones((3, 2)), np.zeros(2)]) is not None


def test_weights_that_do_not_fit_are_left_to_keras():
    stack = network.dense_stack(json.dumps(THE_EXERCISE))
    fitting = [np.zeros((4, 16)), np.zeros(16), np.zeros((16, 2)), np.zeros(2)]
    assert stack.policy(fitting) is not None
    for wrong in (fitting[:3], fitting + [np.zeros(2)], [np.zeros((4, 8)), *fitting[1:]],
                  [fitting[0], np.zeros(8), *fitting[2:]], [np.array([["a"] * 16] * 4), *fitting[1:]]):
        assert stack.policy(wrong) is None
    with pytest.raises(network.NeedsKeras):  # and a rebuild process without Keras asks for one that has it
        network.rebuild_here(json.dumps(THE_EXERCISE), fitting[:3], keras_allowed=False)


def changed(path: list, value) -> dict:
    tree = copy.deepcopy(THE_EXERCISE)
    node = tree
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return tree


LAYER, INPUT = ["config", "layers", 1], ["config", "layers", 0]


@pytest.mark.parametrize("tree", [
    changed(["class_name"], "Functional"),  # the functional API: Keras rebuilds it
    changed(["registered_name"], "Custom>Model"),
    changed(["config", "layers"], [THE_EXERCISE["config"]["layers"][1]]),  # no keras.Input: Keras says so
    changed([*INPUT, "config", "batch_shape"], [None, 4, 1]),
    changed([*INPUT, "config", "batch_shape"], [None, True]),
    changed([*INPUT, "config", "sparse"], True),
    changed([*LAYER, "class_name"], "Dropout"),
    changed([*LAYER, "module"], "__main__"),  # a Dense subclass of the student's own
    changed([*LAYER, "registered_name"], "Custom>Dense"),
    changed([*LAYER, "config", "activation"], "gelu"),  # an activation the NumPy pass does not know
    changed([*LAYER, "config", "activation"], {"module": "builtins", "class_name": "function"}),
    changed([*LAYER, "config", "units"], True),
    changed([*LAYER, "config", "use_bias"], 1),
    changed([*LAYER, "config", "lora_rank"], 4),
    changed([*LAYER, "config", "quantization_config"], {"mode": "int8"}),
    changed([*LAYER, "config", "dtype"], "mixed_float16"),
    changed([*LAYER, "config", "kernel_regularizer"], {"module": "__main__", "class_name": "Mine",
                                                       "registered_name": "Custom>Mine"}),
    changed([*LAYER, "config", "something_new"], 1),  # a key Dense does not have: Keras decides
    changed([*LAYER, "inbound_nodes"], []),
])
def test_anything_but_a_plain_stack_of_dense_layers_goes_to_keras(tree):
    assert network.dense_stack(json.dumps(tree)) is None
    with pytest.raises(network.NeedsKeras):
        network.rebuild_here(json.dumps(tree), [], keras_allowed=False)


@pytest.mark.parametrize("text", ["", "[]", "null", "{", json.dumps({"class_name": "Sequential"}),
                                  "[" * 100_000 + "]" * 100_000])
def test_text_that_is_no_configuration_goes_to_keras(text):
    assert network.dense_stack(text) is None
