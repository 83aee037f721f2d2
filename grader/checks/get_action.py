"""``get_action``: samples from the model's probabilities, follows a swapped or retrained model, and is fast."""

from __future__ import annotations

import time

import numpy as np

from grader.check import Check, Context, Result, call, has_todo
from grader.child import Child, describe_action, describe_error, operation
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
    outcome = call(ctx, result, draw_actions, {"calls_per_case": 1000, "time_budget": GET_ACTION_BUDGET}, 90,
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
        probabilities = np.asarray(case["probabilities"])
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


@operation
def draw_actions(child: Child, calls_per_case: int, time_budget: float) -> dict:
    """Draw actions with known models, for a frequency test in the grader."""
    rng = np.random.default_rng(child.seed)
    model_a = child.known_model(4, 2, np.log([0.2, 0.8]), logits_per_input=[1.0, -1.0])
    model_b = child.known_model(4, 2, np.log([0.6, 0.4]))
    model_c = child.known_model(6, 3, np.log([0.15, 0.25, 0.6]))
    agent = child.prepared_agent(4, 2, model_a)
    zero = np.zeros(4, dtype=np.float32)
    shifted = np.array([1.2, 0.0, 0.0, 0.0], dtype=np.float32)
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
        layer.set_weights([kernel, np.log([0.35, 0.65]).astype(np.float32)])
        return agent

    cases = [
        ("model A, observation 0", lambda: agent, model_a, 2, zero),
        ("model A, another observation", lambda: agent, model_a, 2, shifted),
        ("model B swapped in", swap_in_b, model_b, 2, zero),
        ("model B retrained", retrain_b, model_b, 2, zero),
        # An agent of its own, so that what its __init__ derives from the sizes (self.num_actions...) fits them.
        ("3 actions, 6 observations", lambda: child.prepared_agent(6, 3, model_c), model_c, 3,
         rng.normal(size=6).astype(np.float32) * 0.1),
    ]
    results = []
    for name, prepare, model, num_actions, observation in cases:
        playing = prepare()
        probabilities = child.probabilities(model, observation[None])[0]
        actions = []
        case = {"case": name, "probabilities": probabilities, "actions": actions, "num_actions": num_actions}
        try:
            for _ in range(draws):
                actions.append(describe_action(playing.get_action(observation.copy())))
        except Exception as error:  # one case's error must not hide what the other cases show
            case["error"] = describe_error(error, child.path)
        results.append(case)
    return {"seconds_per_call": seconds_per_call, "draws": draws, "cases": results}


CHECK = Check("get_action", 10, "samples actions with the model's probabilities (statistical test), fast", "get_action",
              check_get_action, operations=(draw_actions,))
