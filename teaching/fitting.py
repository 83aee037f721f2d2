"""The live run's gradient steps, traced once for every batch size.

The lecture's ``train`` fits with ``model.train_on_batch(x_train, y_train)``:
Keras runs its train step as a ``tf.function``, traced (turned into a
TensorFlow graph, ~0.2 s here each time) for the first batch's exact number
of rows, traced a second time inside that first call because the first step
creates the optimizer's variables, and traced again for the second batch,
whose elite has another number of rows, then for any number. In a run that
solves in about ten iterations those three traces were about half the
training time.

``trace_once(model)`` builds the optimizer's variables up front (they are
what ``train_on_batch`` would create on its first call) and hands Keras a
train function that traces the same ``model.train_step`` once, on the first
call, for batches of any number of rows: the same gradient steps, the same
losses, one trace. Anything it does not know (``fit``'s datasets, a
distribution strategy, eager or XLA runs) is left to Keras' own.
"""

from __future__ import annotations

import types

import tensorflow as tf


def trace_once(model):
    """``model``, with its optimizer built and a train function for ``train_on_batch`` traced once for any batch size
    (a model Keras would run eagerly, with XLA or a distribution strategy is returned as it is)."""
    if (getattr(model, "optimizer", None) is None or model.run_eagerly or model.jit_compile
            or model.steps_per_execution != 1 or tf.distribute.has_strategy()):
        return model
    model.optimizer.build(model.trainable_variables)
    step = tf.function(model.train_step, reduce_retracing=True, autograph=False)  # as Keras runs it

    def train_function(data):
        if not isinstance(data, types.GeneratorType):  # fit's dataset iterator: Keras' own function
            model.train_function = None
            model.make_train_function()
            return model.train_function(data)
        batch = tf.nest.map_structure(lambda value: None if value is None else tf.convert_to_tensor(value), next(data))
        if step.experimental_get_tracing_count() == 0:  # the one trace: for this batch's columns, any rows
            step.get_concrete_function(tf.nest.map_structure(any_rows, batch))
        return step(batch)

    train_function.step = step  # for tracing_count
    model.train_function = train_function
    return model


def any_rows(tensor):
    """The spec of ``tensor`` with any number of rows (None stays None)."""
    if tensor is None:
        return None
    return tf.TensorSpec((None, *tensor.shape[1:]), tensor.dtype)


def tracing_count(model) -> int | None:
    """How many times ``trace_once``'s train step has been traced (None for a model it left to Keras)."""
    step = getattr(getattr(model, "train_function", None), "step", None)
    return None if step is None else step.experimental_get_tracing_count()
