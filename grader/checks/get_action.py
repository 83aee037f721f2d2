"""``get_action``: samples from the model's probabilities, follows a swapped or retrained model, and is fast."""

from __future__ import annotations

import time

import numpy as np

from grader.check import Check, Context, Result, call, has_todo
from grader.child import Child, describe_action, describe_error, operation
from kitcore.policy import softmax
from grader.stats import hoeffding_tolerance

SLOW_CALL = 0.020
"""Seconds per get_action call above which the check costs points (model.predict is ~0.057 s)."""
FALSE_FAIL = 1e-6
"""The probability that a correct get_action fails the frequency test, at most."""


GET_ACTION_BUDGET = 40.0
"""Seconds of get_action calls for the frequency test; a slow agent gets fewer draws (1000, 300 or 100 per case)."""
PREDICT_HINT = ("model.predict costs ~57 ms per call here; model.predict_on_batch(x) or model(x) answers in "
                "~0.6-1.6 ms, about 100x faster.")


def check_get_action(ctx: Context, result: Result) -> None:
    """get_action samples from the model's probabilities, follows a swapped or retrained model, and is fast.

    Five cases, each with a model of known probabilities. For each action the
    observed frequency must lie within Hoeffding's bound of its probability;
    the bound is set so that a correct agent fails with probability below
    FALSE_FAIL over all cases and actions together.
    """
    third_observation = (np.random.default_rng(ctx.derived_seed("get_action")).normal(size=6) * 0.1).astype(
        np.float32)
    outcome = call(ctx, result, draw_actions, {"calls_per_case": 1000, "time_budget": GET_ACTION_BUDGET,
                                               "third_observation": third_observation}, 90,
                   "get_action(observation)", "get_action")
    if outcome is None:
        return
    value = outcome.value
    seconds = value["seconds_per_call"]
    draws = value["draws"]
    if value.get("too_slow"):
        result.fail(f"get_action takes {seconds * 1000:.0f} ms per call: too slow to test its frequencies in "
                    f"{GET_ACTION_BUDGET:.0f} s, and solving CartPole needs tens of thousands of calls. "
                    + PREDICT_HINT)
        return
    total_tests = sum(case["num_actions"] for case in value["cases"])
    tolerance = hoeffding_tolerance(draws, FALSE_FAIL / total_tests)
    wrong = []
    for case in value["cases"]:
        if "error" in case:
            error = case["error"]
            result.fail(f"{case['case']}: get_action raised {error['type']}: {error['message']}")
            if error.get("traceback"):
                result.fail("Your code, where it happened:\n" + error["traceback"].rstrip())
            wrong.append((case, None, None, ""))
            continue
        actions = case["actions"]
        bad = [a for a in actions if not isinstance(a, int)]
        if bad:
            result.fail(f"get_action returned {bad[0]['bad']}; expected one int in range({case['num_actions']}): "
                        "return int(action).")
            return
        out_of_range = [a for a in actions if not 0 <= a < case["num_actions"]]
        if out_of_range:
            result.fail(f"get_action returned {out_of_range[0]} with {case['num_actions']} actions; expected "
                        f"an int in range({case['num_actions']}).")
            return
        probabilities = expected_probabilities(case["case"], third_observation)
        frequencies = np.bincount(actions, minlength=case["num_actions"]) / len(actions)
        gap = np.abs(frequencies - probabilities).max()
        line = (f"{case['case']}: model probabilities {np.round(probabilities, 3).tolist()}, your frequencies "
                f"{np.round(frequencies, 3).tolist()} over {len(actions)} calls (tolerance ±{tolerance:.3f})")
        if gap > tolerance:
            wrong.append((case, frequencies, probabilities, line))
        else:
            result.details.append("ok: " + line)
    for case, frequencies, probabilities, line in wrong:
        if line:
            result.fail("Frequencies do not follow the model: " + line)
    if wrong:
        sampled = [(c, f, p, l) for c, f, p, l in wrong if f is not None]
        if sampled and all(f.max() > 1 - tolerance for _c, f, _p, _l in sampled):
            result.fail("Hint: it always picks the same action: argmax takes the most likely action; sample instead "
                        "with np.random.choice(self.actions, p=probabilities).")
        elif sampled and all(np.abs(f - 1 / len(f)).max() < tolerance for _c, f, _p, _l in sampled):
            result.fail("Hint: the actions look uniformly random (env.action_space.sample()?): ask self.model for "
                        "the probabilities and draw with them.")
        elif any(c["case"].startswith("model B") for c, _f, _p, _l in wrong) and not any(
                c["case"].startswith("model A") for c, _f, _p, _l in wrong):
            result.fail("Hint: a swapped-in or retrained model has no effect: ask self.model itself at every call, "
                        "do not keep an old copy of it or of its weights.")
        elif any(c["case"].startswith("3 actions") for c, _f, _p, _l in wrong):
            result.fail("Hint: with 3 actions the draws are wrong: use self.actions, not a hard-coded 2.")
        if has_todo(ctx, "get_action"):
            result.fail("(Agent.get_action still has its TODO(student) marker: not implemented yet.)")
        return
    result.details.append(f"{seconds * 1000:.2f} ms per call")
    if seconds > SLOW_CALL:
        result.score = result.max_score * 0.6
        result.fail(f"get_action is correct but takes {seconds * 1000:.0f} ms per call (the limit is "
                    f"{SLOW_CALL * 1000:.0f} ms): solving CartPole needs tens of thousands of calls. " + PREDICT_HINT)
        return
    result.score = result.max_score


KNOWN_MODELS = {
    "A": {"num_inputs": 4, "num_actions": 2, "logits_bias": np.log([0.2, 0.8]), "logits_per_input": [1.0, -1.0]},
    "B": {"num_inputs": 4, "num_actions": 2, "logits_bias": np.log([0.6, 0.4])},
    "C": {"num_inputs": 6, "num_actions": 3, "logits_bias": np.log([0.15, 0.25, 0.6])},
}
"""The yardsticks: one softmax layer each, whose weights the grader chooses (the first input's row, the bias)."""
RETRAINED_B = np.log([0.35, 0.65])
"""Model B's bias after its "retraining" case."""
ZERO = np.zeros(4, dtype=np.float32)
SHIFTED = np.array([1.2, 0.0, 0.0, 0.0], dtype=np.float32)


def softmax_of(logits_bias, logits_per_input, observation) -> np.ndarray:
    """A known model's probabilities for one observation, computed here from the weights chosen for it."""
    logits = np.asarray(logits_bias, dtype=np.float64).copy()
    if logits_per_input is not None:
        logits += float(observation[0]) * np.asarray(logits_per_input, dtype=np.float64)
    return softmax(logits[None])[0]


def expected_probabilities(case: str, third_observation: np.ndarray) -> np.ndarray:
    """What each case's model gives, computed in the grader's process (the child's report is not asked)."""
    a, b, c = KNOWN_MODELS["A"], KNOWN_MODELS["B"], KNOWN_MODELS["C"]
    return {
        "model A, observation 0": softmax_of(a["logits_bias"], a["logits_per_input"], ZERO),
        "model A, another observation": softmax_of(a["logits_bias"], a["logits_per_input"], SHIFTED),
        "model B swapped in": softmax_of(b["logits_bias"], None, ZERO),
        "model B retrained": softmax_of(RETRAINED_B, None, ZERO),
        "3 actions, 6 observations": softmax_of(c["logits_bias"], None, third_observation),
    }[case]


@operation
def draw_actions(child: Child, calls_per_case: int, time_budget: float, third_observation) -> dict:
    """Draw actions with the grader's known models; the grader computes their probabilities itself."""
    model_a, model_b, model_c = (child.known_model(**KNOWN_MODELS[name]) for name in "ABC")
    agent = child.prepared_agent(4, 2, model_a)
    zero, shifted = ZERO, SHIFTED
    # Time per call first, after a few warm-up calls (the first ones compile
    # TensorFlow functions), so that a slow agent gets fewer draws. The
    # draws come in three fixed sizes, so the same file gets the same report.
    for _ in range(3):
        agent.get_action(zero)
    start = time.perf_counter()
    timing_calls = 10
    for _ in range(timing_calls):
        agent.get_action(zero)
    seconds_per_call = (time.perf_counter() - start) / timing_calls
    affordable = time_budget / 5 / max(seconds_per_call, 1e-6)
    if affordable < 100:  # even the smallest test would overrun its time: report the speed alone
        return {"seconds_per_call": seconds_per_call, "draws": 0, "cases": [], "too_slow": True}
    draws = next(size for size in (calls_per_case, 300, 100) if size <= affordable)

    def swap_in_b():
        agent.model = model_b  # the same agent, a new model: get_action must ask self.model at every call
        return agent

    def retrain_b():
        # "retrained": new weights in the same model object
        layer = model_b.layers[-1]
        kernel, _bias = layer.get_weights()
        layer.set_weights([kernel, RETRAINED_B.astype(np.float32)])
        return agent

    cases = [
        ("model A, observation 0", lambda: agent, 2, zero),
        ("model A, another observation", lambda: agent, 2, shifted),
        ("model B swapped in", swap_in_b, 2, zero),
        ("model B retrained", retrain_b, 2, zero),
        # An agent of its own, so that what its __init__ derives from the sizes (self.num_actions...) fits them.
        ("3 actions, 6 observations", lambda: child.prepared_agent(6, 3, model_c), 3,
         np.asarray(third_observation, dtype=np.float32)),
    ]
    results = []
    for name, prepare, num_actions, observation in cases:
        playing = prepare()
        actions = []
        case = {"case": name, "actions": actions, "num_actions": num_actions}
        try:
            for _ in range(draws):
                actions.append(describe_action(playing.get_action(observation.copy())))
        except Exception as error:  # one case's error must not hide what the other cases show
            case["error"] = describe_error(error, child.path)
        results.append(case)
    return {"seconds_per_call": seconds_per_call, "draws": draws, "cases": results}


CHECK = Check("get_action", 10, "samples actions with the model's probabilities (statistical test), fast", "get_action",
              check_get_action, operations=(draw_actions,))
