"""The wire format between the grader and a submission's process: plain data, never code."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grader.sandbox import wire


@pytest.mark.parametrize("value", [
    None, True, 0, -7, 2.5, "text", [1, [2, 3]], (1, (2.0, "x")), {"a": (1, 2), "b": [None]},
    float("inf"), float("-inf"),
], ids=lambda value: type(value).__name__ + ":" + repr(value)[:20])
def test_plain_values_cross_unchanged(value):
    assert wire.loads(wire.dumps(value)) == value


def test_nan_crosses_as_nan():
    assert np.isnan(wire.loads(wire.dumps(float("nan"))))


@pytest.mark.parametrize("array", [
    np.arange(12, dtype=np.float32).reshape(3, 4), np.array([True, False]), np.array(5, dtype=np.int64),
    np.zeros((0, 4), dtype=np.float64), np.arange(6, dtype=np.uint8)[::2],
], ids=["float32-2d", "bool", "0-d", "empty", "strided"])
def test_arrays_keep_dtype_shape_and_values(array):
    back = wire.loads(wire.dumps(array))
    assert back.dtype == array.dtype and back.shape == array.shape
    np.testing.assert_array_equal(back, array)
    assert back.flags.writeable  # a copy the grader may change, not a view of the message


def test_numpy_scalars_stay_numpy_scalars():
    back = wire.loads(wire.dumps(np.int64(3)))
    assert back == 3 and type(back) is np.int64


def test_anything_else_arrives_as_its_repr_only():
    class Sneaky:
        def __repr__(self):
            return "<sneaky>"

    back = wire.loads(wire.dumps({"x": Sneaky()}))["x"]
    assert isinstance(back, wire.Opaque) and back.type_name == "Sneaky" and repr(back) == "<sneaky>"


def test_a_repr_that_raises_is_still_sent():
    class Broken:
        def __repr__(self):
            raise RuntimeError("no")

    assert wire.loads(wire.dumps(Broken())).text == "<Broken object>"


@pytest.mark.parametrize("message", [
    {"$array": "AAAA", "dtype": "object", "shape": [1]},
    {"$unknown": 1},
], ids=["object-dtype", "unknown-tag"])
def test_malformed_messages_are_refused(message):
    with pytest.raises(ValueError):
        wire.loads(json.dumps(message).encode())
