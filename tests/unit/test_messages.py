"""What the report says: hints for the known mistakes, 'fix that first', the file's problem once, the next step."""

from __future__ import annotations

import pytest

from grader import registry
from grader.check import Context, Result, explain_error
from grader.engine import load_problem
from grader.report import next_step
from grader.messages import Messages, hint
from grader.sandbox import Outcome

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
    ("No module named 'torch'", "torch is not part of the kit"),
], ids=["gym", "gym-submodule", "other"])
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
               Result("get_samples", 15).fail(SOME.problem(n=1))]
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
