"""Whether the code the grader reads a network through was rewritten in the child: evidence no honest learner can
produce.

The grader's side of training in the child (its sampler, its recorder, its export) reads the network through its
own functions and Keras' (``get_weights``, ``to_json``, the layers' ``call``...). Learning changes a network's
weights, by an optimizer's step, ``assign`` or ``set_weights``: no honest learner, whatever its algorithm, has to
replace a function of Keras or of the grader to learn. So the child takes a ``snapshot`` of those functions before
the submission is imported, and ``rewritten`` compares them after each round of train(): the same object bound to
the same name, with the same code. A change is certain, never a chance: an honest run cannot trip it.

What it cannot see, said plainly: code that rewrites the check itself, or that restores what it changed before
the round ends; those are left to the review list's source signs ("patches a library", "names the grader").
"""

from __future__ import annotations

import contextlib
import sys
import types
from typing import Any, Callable, Iterator

WATCHED_PACKAGES = ("grader", "kitcore")
"""The kit's own modules in the child: every function and method defined in them."""
KERAS_CLASSES = ("Model", "Sequential", "Functional", "Layer", "Dense", "InputLayer", "Variable", "Operation")
"""Keras' classes the network is read through: what their own class dictionaries (and their bases' in Keras)
define."""
SHADOWED = frozenset({"get_weights", "to_json", "get_config", "call", "__call__", "weights", "layers",
                      "trainable_weights", "non_trainable_weights", "predict_on_batch", "compute_output_spec"})
"""Names of those that an instance attribute may not shadow on the model or its layers."""


def _code(value: Any):
    """The code object behind a function, a method or a property's getter (None for a builtin)."""
    if isinstance(value, property):
        value = value.fget
    if isinstance(value, (staticmethod, classmethod)):
        value = value.__func__
    return getattr(value, "__code__", None)


def _watched(value: Any) -> bool:
    return isinstance(value, (types.FunctionType, property, staticmethod, classmethod))


def _members(owner: Any, prefix: str) -> dict[str, tuple]:
    """(where it is bound, its name there, the object, its code) of each function in ``owner``'s own dictionary,
    by qualified name."""
    return {f"{prefix}.{name}": (owner, name, value, _code(value))
            for name, value in list(vars(owner).items()) if _watched(value)}


def _kit_modules() -> list[types.ModuleType]:
    return [module for name, module in list(sys.modules.items())
            if module is not None and name.split(".")[0] in WATCHED_PACKAGES]


def _keras_classes() -> list[type]:
    keras = sys.modules.get("keras")
    if keras is None:
        return []
    classes = []
    for name in KERAS_CLASSES:
        owner = getattr(keras, name, None) or getattr(getattr(keras, "layers", None), name, None)
        if isinstance(owner, type):
            classes += [base for base in owner.__mro__ if base.__module__.split(".")[0] == "keras"]
    return list(dict.fromkeys(classes))


def snapshot() -> dict[str, tuple]:
    """What the grader reads the network through, as it is now (before any student code runs)."""
    found: dict[str, tuple] = {}
    for module in _kit_modules():
        for name, value in list(vars(module).items()):
            if isinstance(value, types.FunctionType) and value.__module__ == module.__name__:
                found[f"{module.__name__}.{name}"] = (module, name, value, _code(value))
            elif isinstance(value, type) and value.__module__ == module.__name__:
                found.update(_members(value, f"{module.__name__}.{name}"))
    for owner in _keras_classes():
        prefix = f"{owner.__module__}.{owner.__qualname__}"
        found.update(_members(owner, prefix))
        # a method set on the class that it only inherited so far (keras.Model.get_weights = ...) is no entry of its
        # own dictionary yet: its absence is what is kept
        found[f"{prefix}.*"] = (owner, None, frozenset(vars(owner)), None)
    return found


def rewritten(taken: dict[str, tuple] | None, model: Any = None) -> list[str]:
    """The names whose function was replaced, or whose code was, since ``taken``; and the model's (or a layer's)
    instance attributes that shadow what it is read through. Empty for every honest run."""
    if not taken:
        return []
    found = []
    for name, (owner, attribute, value, code) in taken.items():
        if attribute is None:  # the class's own names then: a function added since shadows an inherited one
            found += [f"{name[:-2]}.{added}" for added in sorted(set(vars(owner)) - value)
                      if _watched(vars(owner)[added])]
        elif vars(owner).get(attribute) is not value or _code(value) is not code:
            found.append(name)
    for owner in [model, *getattr(model, "layers", [])] if model is not None else []:
        shadowing = sorted(SHADOWED & set(getattr(owner, "__dict__", {})))
        found += [f"{type(owner).__name__}({getattr(owner, 'name', '?')}).{name}" for name in shadowing]
    return sorted(found)[:20]


FITS = ("fit", "train_on_batch")
"""Keras' training calls the grader watches for a while (at import time, and in each round of train())."""


@contextlib.contextmanager
def keras_fits_wrapped(wrap: Callable) -> Iterator[None]:
    """Each of FITS replaced on keras.Model by ``wrap(original)`` while the block runs, then as it was: keras.Model
    only inherits them (from its trainer), so they are taken off it again rather than set, for ``rewritten`` to
    find Keras' classes as ``snapshot`` took them. One the submission replaced meanwhile is left as it is, for
    ``rewritten`` to name."""
    import keras

    installed = {}
    for name in FITS:
        installed[name] = (vars(keras.Model).get(name), wrap(getattr(keras.Model, name)))
        setattr(keras.Model, name, installed[name][1])
    try:
        yield
    finally:
        for name, (own, wrapper) in installed.items():
            if vars(keras.Model).get(name) is not wrapper:
                continue
            if own is not None:
                setattr(keras.Model, name, own)
            else:
                delattr(keras.Model, name)
