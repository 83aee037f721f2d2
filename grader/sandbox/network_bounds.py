"""How large a network's configuration says it is, read before anything of it is built: ``bounds_problem``.

It reads the Keras configuration (JSON) a child sent, in the grader's
process and without Keras, and refuses more than ``MAX_LAYERS`` layers,
``MAX_PARAMETERS`` parameters, or a layer that outputs more than
``MAX_OUTPUT`` numbers for one observation (or any size above
``MAX_DIMENSION``): what passes is rebuilt in the rebuild process
(``grader.sandbox.rebuild_process``). Each kind of bound is a rule of its own
(the ``_..._rule`` functions), which raises ``Refused`` with its reason; the
rules run in a fixed order, so the first bound a network breaks is the one
its refusal names. It imports nothing of the grader.
"""

from __future__ import annotations

import json

MAX_CONFIG_CHARS = 2_000_000
MAX_LAYERS = 64
"""Layers of a network, nested models' included (the exercise's has 2 or 3)."""
MAX_PARAMETERS = 5_000_000
"""Parameters of a network (the exercise's: under 1,000; Dense(1024) twice: about a million)."""
MAX_OUTPUT = 100_000
"""Numbers one layer outputs for one observation."""
MAX_DIMENSION = 100_000
"""The largest size anywhere in a layer's configuration (units, repeats, shapes)."""
SIZE_KEYS = ("units", "n", "filters", "output_dim", "input_dim", "size", "target_shape", "kernel_size", "num_heads",
             "key_dim", "value_dim", "depth", "max_tokens", "output_sequence_length", "cropping", "dims")


class Refused(ValueError):
    """Inside bounds_problem: the configuration is refused, for the message's reason."""


def _ints(value) -> list[int]:
    if isinstance(value, bool):
        return []
    if isinstance(value, int):
        return [value]
    if isinstance(value, (list, tuple)):
        return [item for element in value for item in _ints(element)]
    return []


def _product(values) -> int:
    total = 1
    for value in values:
        total *= max(int(value), 1)
    return total


def _shape(value) -> list[int] | None:
    """A Keras shape as written in a configuration ([null, 4]): its sizes after the batch, or None."""
    if isinstance(value, dict) and "shape" in value:  # a __keras_tensor__
        value = value["shape"]
    if isinstance(value, (list, tuple)) and value and all(item is None or isinstance(item, int) for item in value):
        return [item if isinstance(item, int) else 1 for item in value[1:]]
    return None


def _layers(node, found: list, depth: int = 0) -> None:
    """Every layer of a configuration, nested models' included: (class name, its config, its input shape)."""
    if depth > 50:
        raise Refused("its configuration nests models more than 50 deep")
    if not isinstance(node, dict):
        return
    config = node.get("config")
    if not isinstance(config, dict):
        return
    if isinstance(config.get("layers"), list):
        found.append((str(node.get("class_name")), {}, None))  # the model itself
        for layer in config["layers"]:
            _layers(layer, found, depth + 1)
            if len(found) > MAX_LAYERS:
                return
        return
    build = node.get("build_config") if isinstance(node.get("build_config"), dict) else {}
    shape = _shape(build.get("input_shape"))
    if shape is None and isinstance(node.get("inbound_nodes"), list) and node["inbound_nodes"]:
        first = node["inbound_nodes"][0]
        arguments = first.get("args") if isinstance(first, dict) else None
        if isinstance(arguments, list) and arguments:
            shape = _shape(arguments[0].get("config") if isinstance(arguments[0], dict) else None)
    found.append((str(node.get("class_name")), config, shape))


def bounds_problem(config: str, weights) -> str | None:
    """Why a network of this configuration and these weights is too large to rebuild, or None.

    Read from the configuration alone (no Keras): its layer count, the
    parameters its layers' sizes imply, and the numbers each layer outputs for
    one observation; then the weights sent.
    """
    try:
        layers = _layers_rule(_text_rule(config))
        _count_rule(layers)
        _each_layer_rules(layers)
        _weights_rule(weights)
    except Refused as refusal:
        return str(refusal)
    return None


# -- the rules, in the order bounds_problem applies them ---------------------------------------------------------


def _text_rule(config):
    """The configuration as data; refused when it is not text, too long, or not JSON."""
    if not isinstance(config, str):
        raise Refused("its configuration is not text")
    if len(config) > MAX_CONFIG_CHARS:
        raise Refused(f"its configuration is {len(config):,} characters long (at most {MAX_CONFIG_CHARS:,})")
    try:
        return json.loads(config)
    except (ValueError, RecursionError):
        raise Refused("its configuration is not JSON") from None


def _layers_rule(tree) -> list:
    """Its layers (``_layers``); refused when its models nest too deep."""
    layers: list = []
    try:
        _layers(tree, layers)
    except RecursionError:
        raise Refused("its configuration nests too deep") from None
    return layers


def _count_rule(layers: list) -> None:
    if len(layers) > MAX_LAYERS:
        raise Refused(f"it has more than {MAX_LAYERS} layers (nested models' included), more than the grader "
                      "rebuilds: the exercise's network has two or three")


def _each_layer_rules(layers: list) -> None:
    """Layer by layer, in order: its sizes, the numbers it outputs, then the parameters of all layers so far (a
    layer without an input shape of its own takes the previous layer's output shape)."""
    parameters = 0
    previous: list[int] = []
    for class_name, layer, shape in layers:
        if not layer:
            continue  # a model: its layers follow
        shape = shape if shape is not None else previous
        name = f"{layer.get('name', '?')!s:.60} ({class_name:.40})"
        _dimension_rule(name, class_name, layer, shape)
        added, output, previous = _layer_size(class_name, layer, shape or [1])
        parameters += added
        _output_rule(name, output)
        _parameters_rule(parameters)


def _sizes(layer: dict) -> list[int]:
    """Every size a layer's configuration holds under SIZE_KEYS."""
    return [value for key in SIZE_KEYS for value in _ints(layer.get(key))]


def _declared(class_name: str, layer: dict) -> list[int] | None:
    """An InputLayer's declared shape (its batch_shape after the batch), or None."""
    return _shape(layer.get("batch_shape")) if class_name == "InputLayer" else None


def _dimension_rule(name: str, class_name: str, layer: dict, shape: list[int]) -> None:
    declared = _declared(class_name, layer)
    largest = max([*_sizes(layer), *(shape or []), *(declared or [])], default=0)
    if largest > MAX_DIMENSION:
        raise Refused(f"its layer {name} has a size of {largest:,} (the grader rebuilds layers of sizes up to "
                      f"{MAX_DIMENSION:,})")


def _output_rule(name: str, output: int) -> None:
    if output > MAX_OUTPUT:
        raise Refused(f"its layer {name} outputs {output:,} numbers for one observation (the grader rebuilds "
                      f"layers of at most {MAX_OUTPUT:,})")


def _parameters_rule(parameters: int) -> None:
    if parameters > MAX_PARAMETERS:
        raise Refused(f"its layers add up to more than {MAX_PARAMETERS:,} parameters (the exercise's network has "
                      "about a thousand)")


def _weights_rule(weights) -> None:
    if not isinstance(weights, list) or len(weights) > 8 * MAX_LAYERS:
        raise Refused("its weights are not a list of arrays of its layers")
    sent = sum(int(getattr(weight, "size", 0)) for weight in weights)
    if sent > MAX_PARAMETERS:
        raise Refused(f"its weights hold {sent:,} numbers (at most {MAX_PARAMETERS:,})")


# -- what one layer implies: (its parameters, the numbers it outputs for one observation, its output shape) ------


def _layer_size(class_name: str, layer: dict, shape: list[int]) -> tuple[int, int, list[int]]:
    """What a layer of this class and configuration implies, given its input shape (never empty)."""
    declared = _declared(class_name, layer)
    if declared is not None:
        return 0, _product(declared), declared
    if class_name in _BY_CLASS:
        return _BY_CLASS[class_name](layer, shape)
    sizes = _sizes(layer)
    if sizes:  # any other layer that has sizes of its own: as if every size multiplied both
        output = _product(shape) * _product(sizes)
        return _product(sizes) * shape[-1], output, [output]
    # activations, dropout, normalisation: the same numbers out, a few parameters per input
    return 4 * shape[-1], _product(shape), shape


def _dense(layer: dict, shape: list[int]) -> tuple[int, int, list[int]]:
    units = _ints(layer.get("units"))[:1] or [1]
    last = shape[-1]
    return last * units[0] + units[0], _product(shape) // max(last, 1) * units[0], [*shape[:-1], units[0]]


def _repeat_vector(layer: dict, shape: list[int]) -> tuple[int, int, list[int]]:
    output = _product(shape) * _product(_ints(layer.get("n"))[:1])
    return 0, output, [_product(_ints(layer.get("n"))[:1]), *shape]


def _flatten(layer: dict, shape: list[int]) -> tuple[int, int, list[int]]:
    output = _product(shape)
    return 0, output, [output]


def _reshape(layer: dict, shape: list[int]) -> tuple[int, int, list[int]]:
    output = _product(shape)
    return 0, output, _ints(layer.get("target_shape")) or [output]


_BY_CLASS = {"Dense": _dense, "RepeatVector": _repeat_vector, "Flatten": _flatten, "Reshape": _reshape}
"""The layers whose parameters and output the rules compute from their class (any other: ``_layer_size``)."""
