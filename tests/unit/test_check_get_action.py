"""check_get_action on scripted answers of draw_actions: the speed, the actions drawn in each case, the hints.

The grader computes each case's probabilities itself from KNOWN_MODELS, so
the answers here are built with NumPy: the actions of a correct agent come
in exactly the model's proportions, a mistaken agent's in its own.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.check import Result
from grader.checks.get_action import CHECK, check_get_action, draw_actions, expected_probabilities
from tests.unit.fakes import FakeSandbox, fake_context

CASES = [("model A, observation 0", 2), ("model A, another observation", 2), ("model B swapped in", 2),
         ("model B retrained", 2), ("3 actions, 6 observations", 3)]
"""draw_actions' cases: name and actions."""
DRAWS = 1000


def in_proportion(probabilities, draws: int = DRAWS) -> list[int]:
    """Actions whose frequencies are ``probabilities``, to the nearest draw."""
    counts = np.floor(np.asarray(probabilities) * draws).astype(int)
    counts[np.argmax(probabilities)] += draws - counts.sum()
    return [action for action, count in enumerate(counts) for _ in range(count)]


def correct(name: str, probabilities: np.ndarray) -> list:
    return in_proportion(probabilities)


def argmax(name: str, probabilities: np.ndarray) -> list:
    return [int(np.argmax(probabilities))] * DRAWS


def uniform(name: str, probabilities: np.ndarray) -> list:
    return in_proportion(np.full(len(probabilities), 1 / len(probabilities)))


def keeps_model_a(name: str, probabilities: np.ndarray) -> list:
    """Model B's cases drawn with model A's probabilities for the zero observation."""
    if name.startswith("model B"):
        probabilities = expected_probabilities("model A, observation 0", np.zeros(6))
    return in_proportion(probabilities)


def two_actions(name: str, probabilities: np.ndarray) -> list:
    """min(action, 1): the third action's draws go to the second."""
    return [min(action, 1) for action in in_proportion(probabilities)]


def drawn(policy=correct, seconds: float = 0.001, error_in: str | None = None,
          message: str = "a and p must have same size", draws: int = DRAWS, **replaced):
    """draw_actions' answer: each case's actions from ``policy`` (``replaced``: a case's actions as given)."""
    def answer(arguments: dict) -> dict:
        cases = []
        for name, num_actions in CASES:
            probabilities = expected_probabilities(name, arguments["third_observation"])
            case = {"case": name, "num_actions": num_actions,
                    "actions": replaced.get(name, policy(name, probabilities))}
            if name == error_in:
                case["actions"] = case["actions"][:10]
                case["error"] = {"type": "ValueError", "message": message, "kind": "error",
                                 "traceback": '  File "agent.py", line 80, in get_action\n'}
            cases.append(case)
        return {"seconds_per_call": seconds, "draws": draws, "cases": cases}
    return answer


def graded(answer, todo: bool = False) -> Result:
    ctx = fake_context(FakeSandbox({draw_actions: answer}))
    ctx.description["methods"]["get_action"]["todo"] = todo
    result = Result(CHECK.id, CHECK.points)
    check_get_action(ctx, result)
    return result


def test_a_fast_get_action_that_follows_every_model_gets_full_marks():
    result = graded(drawn())
    assert result.score == CHECK.points and not result.said, result.lines
    assert sum(line.startswith("ok: ") for line in result.details) == len(CASES)


def test_a_correct_but_slow_get_action_gets_60_percent_and_the_predict_hint():
    result = graded(drawn(seconds=0.030))
    assert result.score == pytest.approx(0.6 * CHECK.points)
    assert [said.id for said in result.said] == ["get_action.slow", "get_action.predict-on-batch"]
    assert result.lines[0] == ("get_action is correct but takes 30 ms per call (the limit is 20 ms): solving CartPole "
                               "needs tens of thousands of calls.")


def test_a_get_action_too_slow_to_test_is_told_its_speed():
    result = graded(lambda arguments: {"seconds_per_call": 0.1, "draws": 0, "cases": [], "too_slow": True})
    assert result.score == 0
    assert result.lines == ("get_action takes 100 ms per call: too slow to test its frequencies in 40 s, and solving "
                            "CartPole needs tens of thousands of calls.",
                            "Hint: model.predict is made for large batches and spends tens of milliseconds per "
                            "call on one observation (57 ms on the kit's test machine); model.predict_on_batch(x) or "
                            "model(x) answers in about a millisecond there, tens of times faster.")
    assert result.facts["milliseconds_per_call"] == 100  # train and solved tell the student's own run what it costs


def test_an_action_that_is_not_an_int_is_told_without_frequencies():
    result = graded(drawn(**{"model B swapped in": [{"bad": "a float (0.5)"}] * DRAWS}))
    assert result.score == 0
    assert result.lines == ("get_action returned a float (0.5); expected one int in range(2): return int(action).",)


def test_an_action_out_of_range():
    result = graded(drawn(**{"model A, observation 0": [0, 1, 2] * 10}))
    assert result.has("get_action.out-of-range") and len(result.said) == 1
    assert result.lines[0] == "get_action returned 2 with 2 actions; expected an int in range(2)."


@pytest.mark.parametrize("policy, hint, wrong", [
    (argmax, "get_action.argmax", 5),
    (uniform, "get_action.uniform", 5),
    (keeps_model_a, "get_action.kept-model", 2),
    (two_actions, "get_action.two-actions", 1),
], ids=["argmax", "uniform", "keeps-the-first-model", "two-actions-hard-coded"])
def test_wrong_frequencies_get_the_hint_of_their_mistake(policy, hint, wrong):
    result = graded(drawn(policy))
    assert result.score == 0
    ids = [said.id for said in result.said]
    assert ids == ["get_action.wrong-frequencies"] * wrong + [hint]
    assert result.lines[0].startswith("Frequencies do not follow the model: ")


def test_the_words_of_a_wrong_case():
    result = graded(drawn(argmax))
    assert result.lines[0] == ("Frequencies do not follow the model: model A, observation 0: model probabilities "
                               "[0.2, 0.8], your frequencies [0.0, 1.0] over 1000 calls (tolerance ±0.092)")
    assert result.lines[-1].startswith("Hint: it always picks the same action: argmax")


def test_wrong_frequencies_of_an_agent_with_its_todo_marker_say_so():
    result = graded(drawn(argmax), todo=True)
    assert result.said[-1].id == "get_action.todo-marker"
    assert result.lines[-1] == "(Agent.get_action still has its TODO(student) marker: not implemented yet.)"


def test_one_case_that_raises_is_told_with_its_traceback_and_the_others_are_compared():
    result = graded(drawn(error_in="3 actions, 6 observations"))
    assert result.score == 0
    assert [said.id for said in result.said] == ["get_action.case-raised", "error.traceback", "get_action.two-actions"]
    assert result.lines[0] == "3 actions, 6 observations: get_action raised ValueError: a and p must have same size"
    assert sum(line.startswith("ok: ") for line in result.details) == len(CASES) - 1


def test_a_case_that_raises_a_known_error_gets_that_errors_hint_not_a_guess_from_the_others():
    """float32 probabilities fail on models B only (their rows do not sum to 1 in float64): the hint is the
    library's, not 'a swapped-in model has no effect'."""
    result = graded(drawn(error_in="model B swapped in", message="probabilities do not sum to 1"))
    assert result.has("error.float32-probabilities") and not result.has("get_action.kept-model")


def test_the_draws_stop_at_their_time_and_report_the_cost_of_every_call():
    from grader.checks.get_action import CallClock

    now = [0.0]
    clock = CallClock(limit=60.0, clock=lambda: now[0])
    while True:
        now[0] += 0.2  # 200 ms per call: a busy machine after fast timing calls
        if clock.tick():
            break
    assert 300 <= clock.calls <= 301  # stopped at its 60 s, within the call's timeout
    assert round(clock.seconds_per_call, 3) == 0.2


def test_with_few_draws_a_hard_coded_2_of_3_actions_is_not_taken_for_argmax():
    """A get_action timed slow on a busy machine gets 300 draws, and a tolerance of ±0.17: [0.13, 0.87, 0] then
    looks like 'always the same action', but argmax would draw the model's most likely one (0.6), never 0."""
    actions = [0] * 40 + [1] * 260
    result = graded(drawn(draws=300, seconds=0.012, **{"3 actions, 6 observations": actions},
                          policy=lambda name, probabilities: in_proportion(probabilities, 300)))
    assert [said.id for said in result.said] == ["get_action.wrong-frequencies", "get_action.two-actions"]


def test_the_cost_per_call_is_the_fastest_batch_so_a_busy_moment_does_not_count():
    from grader.checks import get_action

    ticks = iter([0.0, 0.4, 0.4, 0.404, 0.404, 0.408, 0.408, 0.412, 0.412, 0.416])  # a first batch 100x slower
    assert get_action.timed_call(lambda: None, clock=lambda: next(ticks)) == pytest.approx(0.001)
    calls = []
    slow = iter([0.0, 8.0, 8.0, 16.0])  # two seconds a call: two batches are enough
    assert get_action.timed_call(lambda: calls.append(1), clock=lambda: next(slow)) == pytest.approx(2.0)
    assert len(calls) == 2 * get_action.TIMING_CALLS


def test_a_fast_get_action_on_a_busy_machine_is_tested_with_fewer_draws_never_failed_for_the_load():
    from grader.checks.get_action import HURRIED_DRAWS, CallClock, draw_cases

    now = [0.0]

    class Busy:  # one action a call; each call 15 ms, as a fast get_action beside other grades
        def __init__(self, action):
            self.action = action

        def get_action(self, observation):
            now[0] += 0.015
            return self.action

    cases = [(f"case {i}", lambda i=i: Busy(i % 2), 2, np.zeros(4)) for i in range(5)]
    clock = CallClock(limit=60.0, clock=lambda: now[0])
    results, draws = draw_cases(cases, 1000, clock, soft_limit=40.0)
    assert draws == HURRIED_DRAWS and [len(case["actions"]) for case in results] == [HURRIED_DRAWS] * 5
    assert now[0] < 60.0  # within the hard limit: tested, not "too slow"
    # A quiet machine: every draw kept.
    now[0] = 0.0
    fast = [(name, lambda: type("Quick", (), {"get_action": lambda self, o: 0})(), n, o) for name, _p, n, o in cases]
    results, draws = draw_cases(fast, 1000, CallClock(limit=60.0, clock=lambda: now[0]), soft_limit=40.0)
    assert draws == 1000 and all(len(case["actions"]) == 1000 for case in results)
    # Slow even at 100 draws a case: None (the check then reports the speed alone).
    now[0] = 0.0
    slow = [(name, lambda: type("Slow", (), {"get_action": lambda self, o: now.__setitem__(0, now[0] + 0.2) or 0})(),
             n, o) for name, _p, n, o in cases]
    assert draw_cases(slow, 1000, CallClock(limit=60.0, clock=lambda: now[0]), soft_limit=40.0) is None


def test_a_hurried_draw_is_judged_with_the_tolerance_of_its_draws_and_says_the_machine_was_busy():
    answer = drawn(draws=100, seconds=0.001, policy=lambda name, probabilities: in_proportion(probabilities, 100))
    result = graded(lambda arguments: {**answer(arguments), "hurried": True})
    assert result.passed and result.score == result.max_score
    assert any(line.startswith("the machine was busy: 100 draws a case") for line in result.details)
