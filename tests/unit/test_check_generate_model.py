"""check_generate_model on scripted answers of build_model: what the model built for each size showed.

Each answer is what the child's build_model returns for one size: the
model's type, its outputs on a batch of 8, its shapes, whether it is
compiled, its loss, and how one training towards the last action went.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.check import Result
from grader.checks.generate_model import CHECK, MODEL_SIZES, build_model, check_generate_model
from tests.unit.fakes import FakeSandbox, fake_context

DROPPED = object()
"""A key build_model does not send in that case."""


def model(**changes):
    """build_model's answer for each size: the solution's model, with what the test changes (a function of the
    size, or a value)."""
    def answer(arguments: dict) -> dict:
        num_inputs, num_actions = arguments["num_inputs"], arguments["num_actions"]
        value = {"type": "Sequential", "is_keras": True, "output_shape": [8, num_actions],
                 "outputs": np.full((8, num_actions), 1.0 / num_actions), "input_shape": [None, num_inputs],
                 "compiled": True, "loss": "sparse_categorical_crossentropy", "label_format": "integer",
                 "before": 0.5, "after": 0.9, "moved": 0.2, "fit_errors": {}}
        for key, change in changes.items():
            value[key] = change(num_inputs, num_actions) if callable(change) else change
        return {key: change for key, change in value.items() if change is not DROPPED}
    return answer


def graded(answer) -> tuple[Result, FakeSandbox]:
    sandbox = FakeSandbox({build_model: answer})
    result = Result(CHECK.id, CHECK.points)
    check_generate_model(fake_context(sandbox), result)
    return result, sandbox


def test_a_model_right_for_every_size_gets_full_marks():
    result, sandbox = graded(model())
    assert result.score == CHECK.points and not result.said, result.lines
    assert len(sandbox.called(build_model)) == len(MODEL_SIZES) == len(result.details)


@pytest.mark.parametrize("answer, message", [
    ({"type": "NoneType", "is_keras": False}, "generate_model.returned-none"),
    ({"type": "function", "is_keras": False}, "generate_model.not-keras"),
], ids=["None", "not-keras"])
def test_no_model_at_all_is_told_once_for_the_first_size(answer, message):
    result, sandbox = graded(lambda arguments: answer)
    assert result.has(message) and result.score == 0
    assert len(sandbox.called(build_model)) == 1 and len(result.said) == 1
    if message.endswith("none"):
        assert result.lines == ("generate_model(num_input_dim=4, num_output_dim=2) returned None: not implemented "
                                "yet (build, compile and return a Keras model).",)


def test_an_output_layer_of_2_actions_for_every_size_is_hinted_hard_coded_once():
    result, _ = graded(model(output_shape=[8, 2], outputs=np.full((8, 2), 0.5)))
    assert result.score == 0
    assert [said.id for said in result.said] == ["generate_model.output-shape", "generate_model.output-hard-coded",
                                                 "generate_model.output-shape", "generate_model.output-shape"]
    assert result.lines[:2] == ("generate_model(num_input_dim=6, num_output_dim=3): on a batch of shape (8, 6) it "
                                "returned shape (8, 2), expected (8, 3).",
                                "Hint: The output layer looks hard-coded: use num_output_dim.")


def test_a_wrong_output_shape_of_other_actions_gets_no_hard_code_hint():
    result, _ = graded(model(output_shape=lambda inputs, actions: [8, actions + 1]))
    assert result.has("generate_model.output-shape") and not result.has("generate_model.output-hard-coded")


def test_a_wrong_input_shape():
    result, _ = graded(model(input_shape=lambda inputs, actions: [8, inputs]))
    assert result.has("generate_model.input-shape") and result.score == 0
    assert "its input shape is (8, 4), expected (None, 4): use keras.Input((num_input_dim,))." in result.lines[0]


def test_rows_that_are_not_probabilities_ask_for_softmax():
    result, _ = graded(model(outputs=lambda inputs, actions: np.full((8, actions), 2.0)))
    assert result.has("generate_model.not-probabilities") and result.score == 0
    assert result.lines[0] == ("generate_model(num_input_dim=4, num_output_dim=2): its output rows are not "
                               "probabilities (row sums [4.0, 4.0, 4.0]..., min value 2): put activation=\"softmax\" "
                               "on the output layer.")


@pytest.mark.parametrize("changes, message, words", [
    ({"compiled": False, "label_format": DROPPED}, "generate_model.not-compiled", "call model.compile("),
    ({"loss": "mse"}, "generate_model.not-cross-entropy", "its loss is 'mse'; the cross-entropy method needs"),
    ({"label_format": DROPPED, "fit_errors": {"integer": "ValueError: rank", "one-hot": "ValueError: shapes"}},
     "generate_model.labels-refused",
     "failed with both label formats (integer labels: ValueError: rank; one-hot labels: ValueError: shapes)."),
    ({"after": 0.5, "moved": 0.0}, "generate_model.does-not-learn",
     "its probability went from 0.50 to 0.50: the model does not learn"),
], ids=["not-compiled", "mean-squared-error", "both-label-formats-fail", "does-not-learn"])
def test_a_model_that_cannot_be_trained_by_cross_entropy(changes, message, words):
    result, sandbox = graded(model(**changes))
    assert result.has(message) and result.score == 0
    assert len(result.said) == len(MODEL_SIZES) == len(sandbox.called(build_model))
    assert words in result.lines[0]


def test_a_saturated_model_whose_weights_move_learns_and_one_whose_weights_stay_does_not():
    """Very large weights (a hand-set network) keep its probabilities where they are for 30 steps; its weights
    still move, so it is trainable. A learning rate of 0 or frozen layers move nothing."""
    result, _sandbox = graded(model(after=0.51, moved=0.01))
    assert result.passed
    result, _sandbox = graded(model(after=0.51, moved=0.0))
    assert result.has("generate_model.does-not-learn")
