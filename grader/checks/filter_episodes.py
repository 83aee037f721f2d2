"""``filter_episodes``: keeps exactly the episodes at or above np.percentile, in order, inputs untouched."""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Callable

import numpy as np

from grader.check import Check, Context, Result, call
from grader.sandbox.child import Child, operation, type_text
from grader.messages import Messages, Said, hint, rounded

MESSAGES = Messages(
    "filter_episodes",
    not_a_triple="{call}: returned {type}, expected a tuple (x_train, y_train, reward_bound).",
    bound_not_a_number="{call}: reward_bound is a {type}, expected a number ({bound:g}).",
    wrong_bound="{call}: reward_bound is {returned:g}, expected np.percentile(rewards, {percentile}) = {bound:g}.",
    bound_is_the_mean=hint("That is the mean: the bound is np.percentile(rewards, percentile)."),
    bound_is_the_other_percentile=hint("That is the (100 - percentile)th percentile."),
    not_arrays="{call}: x_train is a {x_type} and y_train a {y_type}: expected arrays.",
    x_train_shape="{call}: x_train has shape {shape}, expected ({rows}, {num_inputs}): the {kept} episodes with "
                  "reward >= {bound:g} have {rows} steps.",
    strictly_above=hint("Those are the episodes strictly above the bound: keep ties, reward >= reward_bound."),
    at_or_below=hint("Those are the episodes at or below the bound: keep the best ones, reward >= reward_bound."),
    every_step=hint("That is every step of every episode: keep only the episodes at or above the bound."),
    x_train_row="{call}: x_train row {row} is {returned}, expected {expected}: the observations of the kept "
                "episodes, in order.",
    not_one_hot="{call}: y_train has one row per step but its rows are not one-hot.",
    y_train_shape="{call}: y_train has shape {shape}, expected ({rows},) integer labels or ({rows}, {num_actions}) "
                  "one-hot rows.",
    two_classes=hint("One-hot rows need num_classes=self.actions ({num_actions}), not a hard-coded 2."),
    y_train_row="{call}: y_train row {row} means action {action:g}, expected {expected}: the action of that step.",
    inputs_modified="{call}: the rewards or episodes passed in were modified: build new arrays, leave the inputs as "
                    "they were.",
)
TOLERANCE = 1e-9
"""How far reward_bound may be from np.percentile's (or the mean's, for its hint)."""
ROW_TOLERANCE = 1e-6
"""How far an x_train value may be from the observation (float32 observations, float64 arrays)."""


def filter_cases(seed: int) -> list[dict]:
    """Fixed cases (the lectorial's, ties, all equal) and random ones, with ties."""
    rng = np.random.default_rng(seed)

    def episodes_of(lengths, num_inputs, num_actions):
        return [[(rng.normal(size=num_inputs).astype(np.float32), int(rng.integers(num_actions))) for _ in range(length)]
                for length in lengths]

    cases = [
        {"name": "the lectorial's example: rewards 50, 80, 0, percentile 50", "rewards": [50.0, 80.0, 0.0],
         "percentile": 50, "num_inputs": 4, "num_actions": 2, "lengths": [3, 4, 2]},
        {"name": "ties at the bound: rewards 10, 20, 20, 20, 30, percentile 50",
         "rewards": [10.0, 20.0, 20.0, 20.0, 30.0], "percentile": 50, "num_inputs": 4, "num_actions": 2,
         "lengths": [2, 3, 1, 2, 4]},
        {"name": "all episodes equal: rewards 15, 15, 15, percentile 70", "rewards": [15.0, 15.0, 15.0],
         "percentile": 70, "num_inputs": 4, "num_actions": 2, "lengths": [2, 2, 3]},
    ]
    for index, (num_inputs, num_actions, percentile) in enumerate([(4, 2, 70), (6, 3, 80), (2, 3, 30)]):
        lengths = rng.integers(8, 25, size=16).tolist()
        cases.append({"name": f"random episodes #{index + 1}: 16 episodes, {num_inputs} observations, "
                              f"{num_actions} actions, percentile {percentile}",
                      "rewards": [float(n) for n in lengths], "percentile": percentile,
                      "num_inputs": num_inputs, "num_actions": num_actions, "lengths": lengths})
    for case in cases:
        case["episodes"] = episodes_of(case.pop("lengths"), case["num_inputs"], case["num_actions"])
    return cases


def elite(rewards, episodes, keep) -> tuple[np.ndarray, np.ndarray]:
    """The observations and actions of the episodes whose reward ``keep`` accepts, in order."""
    kept = [steps for reward, steps in zip(rewards, episodes) if keep(reward)]
    observations = [observation for steps in kept for observation, _a in steps]
    actions = [action for steps in kept for _o, action in steps]
    return np.asarray(observations, dtype=np.float64), np.asarray(actions, dtype=np.int64)


def check_filter_episodes(ctx: Context, result: Result) -> None:
    """filter_episodes keeps exactly the episodes at or above np.percentile, in order, inputs untouched."""
    for case in filter_cases(ctx.derived_seed("filter_episodes")):
        what = f"filter_episodes on {case['name']}"
        outcome = call(ctx, result, filter_elite,
                       {"rewards": case["rewards"], "episodes": case["episodes"], "percentile": case["percentile"],
                        "num_inputs": case["num_inputs"], "num_actions": case["num_actions"]}, 30, what,
                       "filter_episodes")
        if outcome is None:
            return
        problems = compare_filter(outcome.value, case, what)
        if problems:
            result.fail(*problems)
            return
        result.details.append(f"ok: {case['name']}")
    result.score = result.max_score


@dataclasses.dataclass
class Filtered:
    """One call of filter_episodes on one case: what it returned, and what it should have."""

    call: str
    case: dict
    value: dict
    """filter_elite's description of the return value."""
    bound: float
    """np.percentile(rewards, percentile)."""
    expected_x: np.ndarray
    """The observations of the episodes at or above the bound (never none: the best episode always is)."""
    expected_y: np.ndarray

    def rows_kept_by(self, keep: Callable[[float], bool]) -> int:
        """How many steps the episodes ``keep`` accepts have: what x_train holds for a mistaken filter."""
        return len(elite(self.case["rewards"], self.case["episodes"], keep)[0])


def compare_filter(value: dict, case: dict, what: str) -> list[Said]:
    """What differs between what filter_episodes returned and the case's elite: the first problem, with its hint.

    Each predicate proves one property, in an order where every one may rely
    on those before it (a triple, a right bound, arrays of the right shape).
    Empty when every property holds.
    """
    rewards, episodes = case["rewards"], case["episodes"]
    bound = float(np.percentile(rewards, case["percentile"]))
    filtered = Filtered(what, case, value, bound, *elite(rewards, episodes, lambda reward: reward >= bound))
    for predicate in PREDICATES:
        problems = predicate(filtered)
        if problems:
            return problems
    return []


def returned_triple(filtered: Filtered) -> list[Said]:
    """filter_episodes returned (x_train, y_train, reward_bound)."""
    if "shape_error" not in filtered.value:
        return []
    return [MESSAGES.not_a_triple(call=filtered.call, type=filtered.value["shape_error"])]


def bound_is_a_number(filtered: Filtered) -> list[Said]:
    """reward_bound converts to a float."""
    if filtered.value["bound"] is not None:
        return []
    return [MESSAGES.bound_not_a_number(call=filtered.call, type=filtered.value["bound_type"], bound=filtered.bound)]


def bound_is_right(filtered: Filtered) -> list[Said]:
    """reward_bound is np.percentile(rewards, percentile)."""
    returned, rewards, percentile = filtered.value["bound"], filtered.case["rewards"], filtered.case["percentile"]
    if math.isclose(returned, filtered.bound, rel_tol=TOLERANCE, abs_tol=TOLERANCE):
        return []
    said = [MESSAGES.wrong_bound(call=filtered.call, returned=returned, percentile=percentile, bound=filtered.bound)]
    if math.isclose(returned, float(np.mean(rewards)), abs_tol=TOLERANCE):
        said.append(MESSAGES.bound_is_the_mean())
    elif math.isclose(returned, float(np.percentile(rewards, 100 - percentile)), abs_tol=TOLERANCE):
        said.append(MESSAGES.bound_is_the_other_percentile())
    return said


def train_arrays(filtered: Filtered) -> list[Said]:
    """x_train and y_train convert to arrays of numbers."""
    if filtered.value["x_train"] is not None and filtered.value["y_train"] is not None:
        return []
    return [MESSAGES.not_arrays(call=filtered.call, x_type=filtered.value["x_train_type"],
                                y_type=filtered.value["y_train_type"])]


def x_train_shape(filtered: Filtered) -> list[Said]:
    """x_train has one row of num_inputs observations per step of the kept episodes."""
    x_train, rows, num_inputs = filtered.value["x_train"], len(filtered.expected_x), filtered.case["num_inputs"]
    if x_train.ndim == 2 and x_train.shape[1:] == (num_inputs,) and x_train.shape[0] == rows:
        return []
    bound = filtered.bound
    kept = sum(reward >= bound for reward in filtered.case["rewards"])
    # the shape as Python writes it: a tuple read back from results.json would be a list
    said = [MESSAGES.x_train_shape(call=filtered.call, shape=str(x_train.shape), rows=rows, num_inputs=num_inputs,
                                   kept=kept, bound=bound)]
    if x_train.ndim == 2:  # as many rows as a mistaken filter keeps: name that mistake
        strictly_above = filtered.rows_kept_by(lambda reward: reward > bound)
        if x_train.shape[0] == strictly_above and strictly_above != rows:
            said.append(MESSAGES.strictly_above())
        elif x_train.shape[0] == filtered.rows_kept_by(lambda reward: reward <= bound):
            said.append(MESSAGES.at_or_below())
        elif x_train.shape[0] == sum(len(steps) for steps in filtered.case["episodes"]):
            said.append(MESSAGES.every_step())
    return said


def x_train_rows(filtered: Filtered) -> list[Said]:
    """x_train holds the observations of the kept episodes, in order."""
    x_train, expected = filtered.value["x_train"], filtered.expected_x
    if np.allclose(x_train, expected, atol=ROW_TOLERANCE):
        return []
    row = int(np.argmax(np.abs(x_train - expected).max(axis=1) > ROW_TOLERANCE))
    return [MESSAGES.x_train_row(call=filtered.call, row=row, returned=rounded(x_train[row], 4),
                                 expected=rounded(expected[row], 4))]


def labels_of(filtered: Filtered) -> np.ndarray | None:
    """The actions y_train means, as integer labels (M,) or one-hot rows (M, actions); None for another shape."""
    y_train, rows = filtered.value["y_train"], len(filtered.expected_y)
    if y_train.shape == (rows,):
        return y_train
    if y_train.shape == (rows, filtered.case["num_actions"]):
        return y_train.argmax(axis=1)
    return None


def y_train_shape(filtered: Filtered) -> list[Said]:
    """y_train is one integer label, or one one-hot row, per step of the kept episodes."""
    y_train, rows, num_actions = filtered.value["y_train"], len(filtered.expected_y), filtered.case["num_actions"]
    if labels_of(filtered) is None:
        said = [MESSAGES.y_train_shape(call=filtered.call, shape=str(y_train.shape), rows=rows,
                                       num_actions=num_actions)]
        if y_train.ndim == 2 and y_train.shape[1] == 2 and num_actions != 2:
            said.append(MESSAGES.two_classes(num_actions=num_actions))
        return said
    if y_train.ndim == 2 and not (np.isin(y_train, (0.0, 1.0)).all() and np.allclose(y_train.sum(axis=1), 1)):
        return [MESSAGES.not_one_hot(call=filtered.call)]
    return []


def y_train_labels(filtered: Filtered) -> list[Said]:
    """y_train means the action of each step of the kept episodes, in order."""
    labels, expected = labels_of(filtered), filtered.expected_y
    if np.array_equal(labels, expected):
        return []
    row = int(np.argmax(labels != expected))
    return [MESSAGES.y_train_row(call=filtered.call, row=row, action=float(labels[row]), expected=int(expected[row]))]


def inputs_unchanged(filtered: Filtered) -> list[Said]:
    """The rewards and episodes passed in are as they were."""
    return [] if filtered.value["unchanged"] else [MESSAGES.inputs_modified(call=filtered.call)]


PREDICATES: tuple[Callable[[Filtered], list[Said]], ...] = (
    returned_triple, bound_is_a_number, bound_is_right, train_arrays, x_train_shape, x_train_rows, y_train_shape,
    y_train_labels, inputs_unchanged)
"""The properties compare_filter proves, in order: the first that fails is reported."""


@operation
def filter_elite(child: Child, rewards, episodes, percentile, num_inputs, num_actions) -> dict:
    agent = child.prepared_agent(num_inputs, num_actions)
    pristine = copy.deepcopy((rewards, episodes))
    returned = agent.filter_episodes(rewards, episodes, percentile)
    unchanged = deep_equal(pristine, (rewards, episodes))
    if not isinstance(returned, (tuple, list)) or len(returned) != 3:
        return {"shape_error": type_text(returned), "unchanged": unchanged}
    x_train, y_train, bound = returned
    described = {}
    for name, value in (("x_train", x_train), ("y_train", y_train)):
        try:
            described[name] = np.asarray(value, dtype=np.float64)
            described[name + "_type"] = type(value).__name__
        except (TypeError, ValueError) as error:
            described[name] = None
            described[name + "_type"] = f"{type(value).__name__} ({error})"
    try:
        described["bound"] = float(bound)
    except (TypeError, ValueError):
        described["bound"] = None
    described["bound_type"] = type(bound).__name__
    described["unchanged"] = unchanged
    return described


def deep_equal(first, second) -> bool:
    if isinstance(first, np.ndarray) or isinstance(second, np.ndarray):
        return isinstance(first, np.ndarray) and isinstance(second, np.ndarray) and first.shape == second.shape \
            and np.array_equal(first, second)
    if isinstance(first, (list, tuple)):
        return type(first) is type(second) and len(first) == len(second) and all(
            deep_equal(a, b) for a, b in zip(first, second))
    return first == second


CHECK = Check("filter_episodes", 15, "keeps the episodes at or above the percentile bound, ties included",
              "filter_episodes", check_filter_episodes, operations=(filter_elite,), messages=MESSAGES)
