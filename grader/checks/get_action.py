"""``get_action``: samples from the model's probabilities, follows a swapped or retrained model, and is fast."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from grader.check import ERRORS, HINTS, Check, Context, Result, call, has_todo
from grader.sandbox.child import Child, describe_action, describe_error, operation
from grader.messages import Messages, Said, hint, note, rounded
from grader.evidence.stats import hoeffding_tolerance
from kitcore.policy import softmax

SLOW_CALL = 0.020
"""Seconds per get_action call above which the check costs points (model.predict is ~0.057 s)."""
SLOW_SCORE = 0.6
"""The share of the points a correct but slow get_action earns."""
FALSE_FAIL = 1e-6
"""The probability that a correct get_action fails the frequency test, at most."""


GET_ACTION_BUDGET = 40.0
"""Seconds of get_action calls for the frequency test; a slow agent gets fewer draws (1000, 300 or 100 per case)."""
COMPARISON = ("{case}: model probabilities {probabilities}, your frequencies {frequencies} over {calls} calls "
              "(tolerance ±{tolerance:.3f})")
"""One case's frequencies beside its model's probabilities, in the report (wrong) and in -v (ok)."""

MESSAGES = Messages(
    "get_action",
    too_slow="get_action takes {milliseconds:.0f} ms per call: too slow to test its frequencies in {budget:.0f} s, "
             "and solving CartPole needs tens of thousands of calls.",
    slow="get_action is correct but takes {milliseconds:.0f} ms per call (the limit is {limit:.0f} ms): solving "
         "CartPole needs tens of thousands of calls.",
    predict_on_batch=hint("model.predict is made for large batches and spends tens of milliseconds per call on "
                          "one observation (57 ms on the kit's test machine); model.predict_on_batch(x) or model(x) "
                          "answers in about a millisecond there, tens of times faster."),
    case_raised="{case}: get_action raised {type}: {message}",
    not_an_int="get_action returned {bad}; expected one int in range({num_actions}): return int(action).",
    out_of_range="get_action returned {action} with {num_actions} actions; expected an int in range({num_actions}).",
    wrong_frequencies="Frequencies do not follow the model: " + COMPARISON,
    argmax=hint("it always picks the same action: argmax takes the most likely action; sample instead with "
                "np.random.choice(self.actions, p=probabilities)."),
    uniform=hint("the actions look uniformly random (env.action_space.sample()?): ask self.model for the "
                 "probabilities and draw with them."),
    kept_model=hint("a swapped-in or retrained model has no effect: ask self.model itself at every call, do not keep "
                    "an old copy of it or of its weights."),
    two_actions=hint("with 3 actions the draws are wrong: use self.actions, not a hard-coded 2."),
    todo_marker=note("(Agent.get_action still has its TODO(student) marker: not implemented yet.)"),
)


@dataclasses.dataclass
class Drawn:
    """One case's draws beside its model: the frequencies of each action (None: get_action raised)."""

    case: str
    probabilities: np.ndarray | None = None
    frequencies: np.ndarray | None = None
    calls: int = 0

    def comparison(self, tolerance: float) -> dict:
        """The values of COMPARISON."""
        return {"case": self.case, "probabilities": rounded(self.probabilities, 3),
                "frequencies": rounded(self.frequencies, 3), "calls": self.calls, "tolerance": tolerance}

    def follows(self, tolerance: float) -> bool:
        """Every action's frequency within the tolerance of its probability."""
        return bool(np.abs(self.frequencies - self.probabilities).max() <= tolerance)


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
    milliseconds = seconds * 1000
    result.facts["milliseconds_per_call"] = milliseconds  # train and solved tell what the student's own run costs
    if value.get("too_slow"):
        result.fail(MESSAGES.too_slow(milliseconds=milliseconds, budget=GET_ACTION_BUDGET), MESSAGES.predict_on_batch())
        return
    total_tests = sum(case["num_actions"] for case in value["cases"])
    tolerance = hoeffding_tolerance(value["draws"], FALSE_FAIL / total_tests)
    if value.get("hurried"):  # the machine, not the code: fewer draws, a wider tolerance, the same error rate
        result.details.append(f"the machine was busy: {value['draws']} draws a case (tolerance ±{tolerance:.3f})")
    wrong = wrong_cases(result, value["cases"], third_observation, tolerance)
    if wrong is None:  # an action that is no action: told, and no frequency to compare
        return
    if wrong:
        result.fail(*(MESSAGES.wrong_frequencies(**drawn.comparison(tolerance)) for drawn in wrong
                      if drawn.frequencies is not None))
        likely = likely_mistake(wrong, tolerance)
        if likely is not None:
            result.fail(likely)
        if has_todo(ctx, "get_action"):
            result.fail(MESSAGES.todo_marker())
        return
    result.details.append(f"{milliseconds:.2f} ms per call")
    if seconds > SLOW_CALL:
        result.score = result.max_score * SLOW_SCORE
        result.fail(MESSAGES.slow(milliseconds=milliseconds, limit=SLOW_CALL * 1000), MESSAGES.predict_on_batch())
        return
    result.score = result.max_score


def wrong_cases(result: Result, cases: list[dict], third_observation: np.ndarray,
                tolerance: float) -> list[Drawn] | None:
    """The cases whose frequencies do not follow their model, or whose draws raised (those told at once).

    None when a case returned an action that is not one int in range: that
    is told, and the frequencies say nothing more. The cases that follow
    their model go to the details.
    """
    wrong = []
    for case in cases:
        if "error" in case:
            error = case["error"]
            result.fail(MESSAGES.case_raised(case=case["case"], type=error["type"], message=error["message"]))
            known = next((found for needle, found in HINTS if needle in error["message"]), None)
            if known is not None and not result.has(known.id):  # the library's words name the mistake
                result.fail(known())
            if error.get("traceback"):
                result.fail(ERRORS.traceback(traceback=error["traceback"].rstrip()))
            wrong.append(Drawn(case["case"]))
            continue
        invalid = invalid_action(case["actions"], case["num_actions"])
        if invalid is not None:
            result.fail(invalid)
            return None
        drawn = drawn_case(case, third_observation)
        if drawn.follows(tolerance):
            result.details.append("ok: " + COMPARISON.format(**drawn.comparison(tolerance)))
        else:
            wrong.append(drawn)
    return wrong


def invalid_action(actions: list, num_actions: int) -> Said | None:
    """Expected: every action one int (the child described any other value as {"bad": ...}) in range(num_actions)."""
    not_ints = [action for action in actions if not isinstance(action, int)]
    if not_ints:
        return MESSAGES.not_an_int(bad=not_ints[0]["bad"], num_actions=num_actions)
    out_of_range = [action for action in actions if not 0 <= action < num_actions]
    if out_of_range:
        return MESSAGES.out_of_range(action=out_of_range[0], num_actions=num_actions)
    return None


def drawn_case(case: dict, third_observation: np.ndarray) -> Drawn:
    """One case's frequencies beside the probabilities its model gives, computed here."""
    actions = case["actions"]
    return Drawn(case["case"], expected_probabilities(case["case"], third_observation),
                 np.bincount(actions, minlength=case["num_actions"]) / len(actions), len(actions))


def likely_mistake(wrong: list[Drawn], tolerance: float) -> Said | None:
    """The hint for what the wrong cases have in common, if they show a known mistake."""
    sampled = [drawn.frequencies for drawn in wrong if drawn.frequencies is not None]
    names = [drawn.case for drawn in wrong]
    compared = [drawn.case for drawn in wrong if drawn.frequencies is not None]  # a case that raised says its own
    if sampled and all(always_the_same(frequencies) for frequencies in sampled):
        return MESSAGES.argmax()
    if sampled and all(uniform(frequencies, tolerance) for frequencies in sampled):
        return MESSAGES.uniform()
    if any(name.startswith("model B") for name in compared) and not any(name.startswith("model A") for name in names):
        return MESSAGES.kept_model()  # the first model right, the swapped-in or retrained one not
    if any(name.startswith("3 actions") for name in names):
        return MESSAGES.two_actions()
    return None


ALWAYS = 0.95
"""The share of the draws one action must have for 'it always picks the same action' (argmax, a hand-written rule):
no known model gives an action more than 0.8, so a sampling get_action stays clear of it even with 100 draws."""


def always_the_same(frequencies: np.ndarray) -> bool:
    """One action drawn (nearly) every time. A fixed share, not 1 - tolerance: with the 300 draws of a get_action
    timed slow on a busy machine the tolerance is ±0.17, and a hard-coded 2 of 3 actions ([0.13, 0.87, 0]) would
    pass for argmax."""
    return bool(frequencies.max() >= ALWAYS)


def uniform(frequencies: np.ndarray, tolerance: float) -> bool:
    """Every action drawn as often as any other, whatever the model says."""
    return bool(np.abs(frequencies - 1 / len(frequencies)).max() < tolerance)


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


class CallClock:
    """Time per get_action call over every call made, and whether the draws ran past their time.

    The timing calls (timed_call) decide how many draws there are; a machine that
    gets busy after them (or a get_action slower on later calls) would run
    the draws past the call's timeout and read as an endless loop. The clock
    stops the draws at ``limit`` seconds instead, so the report gives the
    per-call cost it measured over all of them.
    """

    def __init__(self, limit: float, clock=time.perf_counter):
        self.clock = clock
        self.start = clock()
        self.limit = limit
        self.calls = 0

    def tick(self) -> bool:
        """One more call made; True when the draws are past their time."""
        self.calls += 1
        return self.elapsed > self.limit

    @property
    def elapsed(self) -> float:
        return self.clock() - self.start

    @property
    def seconds_per_call(self) -> float:
        return (self.clock() - self.start) / max(self.calls, 1)


TIMING_BATCHES, TIMING_CALLS = 5, 4
"""get_action's cost per call is the fastest of TIMING_BATCHES batches of TIMING_CALLS calls: what the code costs,
whatever else the machine does (a busy machine only adds to a batch: the catalogue's GradientTape agent, 1.2 ms per
call on a quiet machine, was once timed at 86 ms per call by ten calls in a row under a load of 10)."""


def timed_call(call, clock=time.perf_counter) -> float:
    """Seconds per ``call()``: the fastest batch's mean (TIMING_BATCHES of TIMING_CALLS); fewer batches when one
    call alone takes over a second (the grader's time matters more then than the precision)."""
    fastest = float("inf")
    for batch in range(TIMING_BATCHES):
        start = clock()
        for _ in range(TIMING_CALLS):
            call()
        fastest = min(fastest, (clock() - start) / TIMING_CALLS)
        if batch >= 1 and fastest > 1.0:
            break
    return fastest


DRAWS_LIMIT = 1.5
"""The draws stop at this many times GET_ACTION_BUDGET (60 s, within the call's 90 s timeout)."""
HURRIED_DRAWS = 100
"""Draws per case once the draws pass GET_ACTION_BUDGET, the machine busier than the timing calls said (a fast
get_action beside other grades): every case is cut to its first 100 draws, a test as exact for that many (its
tolerance follows the draws), so that a correct agent never loses its points to the machine's load."""


def draw_cases(cases: list, draws: int, clock: CallClock, soft_limit: float,
               path: str | None = None) -> tuple[list[dict], int] | None:
    """Each case's actions, ``draws`` a case, or HURRIED_DRAWS a case once ``soft_limit`` seconds have passed
    (every case then cut to that many); None when the clock's limit passes even so (too slow to test)."""
    results, hurried = [], False
    for name, prepare, num_actions, observation in cases:
        playing = prepare()
        actions = []
        case = {"case": name, "actions": actions, "num_actions": num_actions}
        try:
            while len(actions) < (min(draws, HURRIED_DRAWS) if hurried else draws):
                actions.append(describe_action(playing.get_action(observation.copy())))
                if clock.tick():  # slower than its timing calls said: the speed is the report
                    return None
                hurried = hurried or clock.elapsed > soft_limit
        except Exception as error:  # one case's error must not hide what the other cases show
            case["error"] = describe_error(error, path)
        results.append(case)
    if not hurried:
        return results, draws
    for case in results:
        del case["actions"][HURRIED_DRAWS:]
    return results, min(draws, HURRIED_DRAWS)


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
    seconds_per_call = timed_call(lambda: agent.get_action(zero))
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
    clock = CallClock(DRAWS_LIMIT * time_budget)
    drawn = draw_cases(cases, draws, clock, time_budget, child.path)
    if drawn is None:
        return {"seconds_per_call": clock.seconds_per_call, "draws": 0, "cases": [], "too_slow": True}
    results, drawn_per_case = drawn
    return {"seconds_per_call": seconds_per_call, "draws": drawn_per_case, "cases": results,
            "hurried": drawn_per_case < draws}


CHECK = Check("get_action", 10, "samples actions with the model's probabilities (statistical test), fast", "get_action",
              check_get_action, operations=(draw_actions,), messages=MESSAGES)
