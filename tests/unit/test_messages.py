"""What the report says: hints for the known mistakes, 'fix that first', the file's problem once, the next step."""

from __future__ import annotations

import pytest

from grader import registry
from grader.check import Context, Result, explain_error
from grader.engine import load_problem
from grader.report import next_step
from grader.messages import Messages, hint
from grader.sandbox.runner import Outcome

SOME = Messages("test_messages", problem="get_action returned {n}", fix=hint("return int(action)"))


def context(**results: Result) -> Context:
    ctx = Context(sandbox=None, seed=1, budget=10, verbose=False, progress=print, checks=registry.CHECKS)
    ctx.results = dict(results)
    return ctx


def error(message: str, kind: str = "error", **extra) -> Outcome:
    return Outcome(error={"type": "Error", "message": message, "traceback": "", "kind": kind, **extra})


@pytest.mark.parametrize("message, words", [
    ("Argument(s) not recognized: {'lr': 0.001}", "Keras 3 calls it learning_rate"),
    ("name 'env' is not defined", "use self.env"),
    ("too many values to unpack (expected 4)", "old gym API"),
    ("probabilities do not sum to 1", "cast to float64"),
], ids=["adam-lr", "global-env", "old-step", "float32-probabilities"])
def test_known_mistakes_get_their_hint(message, words):
    said = explain_error(error(message), "train(...)", context(), "train")
    assert any(item.kind == "hint" and words in item.line and item.line.startswith("Hint: ") for item in said), said


def test_an_attribute_the_contract_does_not_name_gets_the_contracts_names():
    outcome = error("'Agent' object has no attribute 'rng'", attribute={"name": "rng", "of": ["Agent", "object"]})
    hint = next(item.line for item in explain_error(outcome, "get_action(...)", context(), "get_action")
                if item.kind == "hint")
    assert "self.rng is not one of the contract's names" in hint and "set self.rng in __init__" in hint


def test_a_missing_contract_attribute_or_one_of_another_object_gets_no_such_hint():
    for attribute in ({"name": "model", "of": ["Agent", "object"]}, {"name": "numpy", "of": ["ndarray", "object"]}):
        said = explain_error(error("no attribute", attribute=attribute), "x", context(), "get_action")
        assert not any(item.id == "error.not-a-contract-name" for item in said)


def test_an_error_inside_a_method_that_fails_its_own_check_says_fix_that_first():
    failed = Result("get_samples", 15).fail(SOME.problem(n=3))
    outcome = error("boom", functions=["train", "get_samples"])
    said = explain_error(outcome, "train(...)", context(get_samples=failed), "train")
    assert said[-1].id == "error.fix-first" and "fix get_samples first" in said[-1].text
    passed = Result("get_samples", 15, score=15)
    assert not any(item.id == "error.fix-first"
                   for item in explain_error(outcome, "train(...)", context(get_samples=passed), "train"))


@pytest.mark.parametrize("message, words", [
    ("No module named 'gym'", "write import gymnasium as gym"),
    ("No module named 'gym.wrappers'", "write import gymnasium as gym"),
    ("No module named 'model'", "model is neither installed for the grader nor beside your file"),
    ("No module named 'scipy'", "scipy is a package from the package index"),
    ("No module named 'gym_anytrading.envs'", "gym_anytrading is a package from the package index"),
    ("No module named 'envs.cartpole'", "a folder envs/ for a package of yours"),
], ids=["gym", "gym-submodule", "other", "index-package", "gym-family-package", "package-folder"])
def test_a_missing_module_is_told_once_with_its_fix(message, words):
    problem = load_problem({"error": {"type": "ModuleNotFoundError", "message": message, "kind": "error",
                                      "traceback": '  File "a.py", line 3, in <module>\n    import gym\n'}})
    assert words in problem.block and "    import gym" in problem.block
    assert problem.result(registry.CHECKS[0], first=False).lines == (
        "not graded: the file could not be imported (see the top of the report)",)
    assert problem.next_step.startswith("Next step: ") and words.split()[0] in problem.next_step


def test_the_next_step_is_the_first_check_that_falls_short_with_its_hint():
    results = [Result("init", 10, score=10),
               Result("get_action", 10).fail(SOME.problem(n=1.5), SOME.fix()),
               Result("get_samples", 15, score=10).fail(SOME.problem(n=1))]
    assert next_step(results) == "Next step: fix get_action: return int(action)"
    results[1].said.pop()
    assert next_step(results) == "Next step: fix get_action: get_action returned 1.5"
    assert next_step([Result("init", 10, score=10)]) == "Next step: none, every check passed."


def test_a_check_that_falls_short_names_the_method_it_runs_through_that_fails_first():
    from grader.check import failing_before
    from grader.checks import solved, train

    def failed(check_id):
        return Result(check_id, 10).fail(SOME.problem(n=0))

    ctx = context(get_samples=failed("get_samples"), filter_episodes=failed("filter_episodes"), train=failed("train"))
    assert failing_before(ctx, train.CHECK).text == ("get_samples fails its own check (get_samples, above), and "
                                                     "train runs through it: fix get_samples first.")
    assert "fix get_samples first" in failing_before(ctx, solved.CHECK).text
    assert failing_before(context(train=failed("train")), solved.CHECK).text.startswith("train fails")
    assert failing_before(context(), train.CHECK) is None


def test_a_wrong_call_on_the_students_own_line_names_that_line_and_the_contracts_call():
    outcome = error("Agent.get_action() missing 1 required positional argument: 'observation'",
                    functions=["play"], line="action = self.get_action()")
    said = explain_error(outcome, "play(3)", context(), "play")
    hints = [item for item in said if item.kind == "hint"]
    assert [item.id for item in hints] == ["error.call-arguments"]
    assert hints[0].text == ("your line 'action = self.get_action()' calls get_action with the wrong arguments: the "
                             "contract's is self.get_action(observation), with the observation the env returned")
    # The grader's own call of a method whose signature is not the contract's: the signatures are fixed.
    outcome = error("Agent.__init__() missing 1 required positional argument: 'hidden_units'")
    assert any(item.id == "error.fixed-signatures" for item in explain_error(outcome, "Agent(env)", context(),
                                                                             "__init__"))


def test_fix_first_points_at_the_method_in_whose_frame_or_on_whose_line_the_failure_happened():
    from grader.check import failing_before
    from grader.checks import train

    failing = {name: Result(name, 10).fail(SOME.problem(n=0)) for name in ("generate_model", "filter_episodes")}
    on_the_line = {"functions": ["train"], "line": "x_train, y_train, bound = self.filter_episodes(r, e, 70)"}
    assert "fix filter_episodes first" in failing_before(context(**failing), train.CHECK, on_the_line).text
    own_line = {"functions": ["train"], "line": "for _ in range(self.steps):"}
    assert failing_before(context(**failing), train.CHECK, own_line) is None
    inner = {"functions": ["train", "get_samples"], "line": "x = 1 / 0"}
    assert failing_before(context(**failing, get_samples=Result("get_samples", 15).fail(SOME.problem(n=0))),
                          train.CHECK, inner).text.startswith("get_samples fails")
    assert "fix generate_model first" in failing_before(context(**failing), train.CHECK, {}).text  # no traceback


def test_the_next_step_is_the_first_check_in_todo_order_a_missing_method_first_never_a_minor_point_first():
    from grader.check import ERRORS
    from grader.checks import init

    results = [Result("init", 10).fail(
                   init.MESSAGES.size_not_int(env_id="CartPole-v0", observations=4, actions=2, name="actions",
                                              type="numpy.int64", got=2, expected=2, source="int(env.action_space.n)"),
                   init.MESSAGES.generate_model_calls(env_id="CartPole-v0", observations=4, actions=2, count=0)),
               Result("generate_model", 10).fail(ERRORS.no_method(method="generate_model",
                                                                  suggestion=" Did you name it get_model?"))]
    step = next_step(results)
    assert step.startswith("Next step: fix generate_model: Agent has no method generate_model") and "expected" not in step
    # The template's order decides, not the points a check blocks: get_action's TODO comes before filter_episodes'.
    results = [Result("get_action", 10).fail(SOME.problem(n=1)), Result("filter_episodes", 15).fail(SOME.problem(n=2)),
               Result("train", 10).fail(ERRORS.depends_on_failing(method="filter_episodes", check="filter_episodes",
                                                                  this="train")),
               Result("solved", 25).fail(ERRORS.depends_on_failing(method="filter_episodes", check="filter_episodes",
                                                                   this="solved"))]
    assert next_step(results) == "Next step: fix get_action: get_action returned 1"
    results[0].score = 10
    assert next_step(results) == ("Next step: fix filter_episodes: get_action returned 2 (train and solved fail "
                                  "through it too)")
    # A check that falls short only through another one's method sends the student to that one, and says so.
    results = [Result("init", 10).fail(ERRORS.depends_on_failing(method="generate_model", check="generate_model",
                                                                 this="__init__")),
               Result("generate_model", 10).fail(SOME.problem(n=3))]
    assert next_step(results) == "Next step: fix generate_model: get_action returned 3 (init fails through it too)"
    # Alone, a minor point is still the next step, never hidden.
    minor = init.MESSAGES.size_not_int(env_id="CartPole-v0", observations=4, actions=2, name="actions",
                                       type="numpy.int64", got=2, expected=2, source="int(env.action_space.n)")
    assert next_step([Result("init", 10).fail(minor)]) == ("Next step: fix init: For CartPole-v0 (4 observations, 2 "
                                                           "actions): self.actions is a numpy.int64, expected a plain "
                                                           "int: int(env.action_space.n).")


def test_numbers_in_messages_are_rounded_for_people_not_widened_from_float32():
    import numpy as np

    from grader.messages import rounded

    assert rounded(np.array([0.0055, -0.01234567], dtype=np.float32), 4) == [0.0055, -0.0123]
    assert str(rounded(np.float32(0.0055), 4)) == "0.0055"


def test_a_method_with_other_argument_names_than_the_contracts_is_told_the_contracts_definition():
    from grader.check import signature_hint

    said = signature_hint("Agent.generate_model() got an unexpected keyword argument 'num_input_dim'")
    assert said.id == "error.contract-signature"
    assert said.text == ("the grader calls generate_model by the contract's argument names, and yours has no "
                         "'num_input_dim': define it as def generate_model(self, num_input_dim, num_output_dim)")
    assert signature_hint("helper() got an unexpected keyword argument 'x'") is None  # not the contract's method
