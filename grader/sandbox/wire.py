"""What crosses between the grader and a submission's process: plain data only.

The child process runs student code, so nothing it sends may run code in the
grader: messages are JSON with NumPy arrays spelled out (dtype, shape, bytes),
never pickle. Anything else is sent as its ``repr`` and marked as such.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

_ARRAY_DTYPES = {"bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
                 "float16", "float32", "float64"}


class Opaque:
    """A value that could not be sent as data; only its type and repr arrive."""

    def __init__(self, type_name: str, text: str):
        self.type_name = type_name
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _encode(value: Any) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return {"$float": repr(value)} if not np.isfinite(value) else value
    if isinstance(value, np.ndarray) and value.dtype.name in _ARRAY_DTYPES:
        array = value.copy(order="C")  # (ascontiguousarray would turn 0-d into 1-d)
        return {"$array": base64.b64encode(array.tobytes()).decode("ascii"),
                "dtype": array.dtype.name, "shape": list(array.shape)}
    if isinstance(value, np.generic) and value.dtype.name in _ARRAY_DTYPES:
        return {"$scalar": _encode(np.asarray(value)), "dtype": value.dtype.name}
    if isinstance(value, tuple):
        return {"$tuple": [_encode(item) for item in value]}
    if isinstance(value, list):
        return [_encode(item) for item in value]
    if isinstance(value, dict) and all(isinstance(key, str) for key in value):
        return {"$dict": {key: _encode(item) for key, item in value.items()}}
    try:
        text = repr(value)
    except Exception:  # a repr that raises is still reported, not fatal
        text = f"<{type(value).__name__} object>"
    return {"$opaque": text[:2000], "type": type(value).__name__}


def _decode(value: Any) -> Any:
    if isinstance(value, list):
        return [_decode(item) for item in value]
    if not isinstance(value, dict):
        return value
    if "$array" in value:
        dtype = str(value["dtype"])
        if dtype not in _ARRAY_DTYPES:
            raise ValueError(f"unexpected dtype {dtype!r}")
        data = base64.b64decode(value["$array"])
        return np.frombuffer(data, dtype=dtype).reshape(tuple(int(n) for n in value["shape"])).copy()
    if "$scalar" in value:
        return _decode(value["$scalar"])[()]
    if "$float" in value:
        return float(value["$float"])
    if "$tuple" in value:
        return tuple(_decode(item) for item in value["$tuple"])
    if "$dict" in value:
        return {str(key): _decode(item) for key, item in value["$dict"].items()}
    if "$opaque" in value:
        return Opaque(str(value.get("type", "?")), str(value["$opaque"]))
    raise ValueError("malformed message")


def dumps(message: Any) -> bytes:
    return json.dumps(_encode(message), separators=(",", ":")).encode("utf-8")


def loads(data: bytes) -> Any:
    return _decode(json.loads(data.decode("utf-8")))
