"""``filter_episodes``: keeps exactly the episodes at or above np.percentile, in order, inputs untouched."""

from __future__ import annotations

import copy
import math

import numpy as np

from grader.check import Check, Context, Result, call
from grader.child import Child, operation, type_text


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
        problem = compare_filter(outcome.value, case)
        if problem:
            result.fail(f"{what}: {problem}")
            return
        result.details.append(f"ok: {case['name']}")
    result.score = result.max_score


def compare_filter(value: dict, case: dict) -> str | None:
    rewards, episodes, percentile = case["rewards"], case["episodes"], case["percentile"]
    if "shape_error" in value:
        return f"returned {value['shape_error']}, expected a tuple (x_train, y_train, reward_bound)."
    bound = float(np.percentile(rewards, percentile))
    if value["bound"] is None:
        return f"reward_bound is a {value['bound_type']}, expected a number ({bound:g})."
    if not math.isclose(value["bound"], bound, rel_tol=1e-9, abs_tol=1e-9):
        hint = ""
        if math.isclose(value["bound"], float(np.mean(rewards)), abs_tol=1e-9):
            hint = " That is the mean: the bound is np.percentile(rewards, percentile)."
        elif math.isclose(value["bound"], float(np.percentile(rewards, 100 - percentile)), abs_tol=1e-9):
            hint = " That is the (100 - percentile)th percentile."
        return f"reward_bound is {value['bound']:g}, expected np.percentile(rewards, {percentile}) = {bound:g}.{hint}"
    expected_x, expected_y = elite(rewards, episodes, lambda r: r >= bound)
    x_train, y_train = value["x_train"], value["y_train"]
    if x_train is None or y_train is None:
        return f"x_train is a {value['x_train_type']} and y_train a {value['y_train_type']}: expected arrays."
    num_inputs, num_actions = case["num_inputs"], case["num_actions"]
    if x_train.size == 0 and expected_x.size == 0:
        x_train = x_train.reshape(0, num_inputs)
    kept_episodes = sum(r >= bound for r in rewards)
    if x_train.ndim != 2 or x_train.shape[1:] != (num_inputs,) or x_train.shape[0] != len(expected_x):
        strict_x, _ = elite(rewards, episodes, lambda r: r > bound)
        hint = ""
        if x_train.ndim == 2 and x_train.shape[0] == len(strict_x) and len(strict_x) != len(expected_x):
            hint = " Those are the episodes strictly above the bound: keep ties, reward >= reward_bound."
        elif x_train.ndim == 2 and x_train.shape[0] == len(elite(rewards, episodes, lambda r: r <= bound)[0]):
            hint = " Those are the episodes at or below the bound: keep the best ones, reward >= reward_bound."
        elif x_train.ndim == 2 and x_train.shape[0] == sum(len(e) for e in episodes):
            hint = " That is every step of every episode: keep only the episodes at or above the bound."
        return (f"x_train has shape {x_train.shape}, expected ({len(expected_x)}, {num_inputs}): the {kept_episodes} "
                f"episodes with reward >= {bound:g} have {len(expected_x)} steps.{hint}")
    if not np.allclose(x_train, expected_x, atol=1e-6):
        row = int(np.argmax(np.abs(x_train - expected_x).max(axis=1) > 1e-6))
        return (f"x_train row {row} is {np.round(x_train[row], 4).tolist()}, expected "
                f"{np.round(expected_x[row], 4).tolist()}: the observations of the kept episodes, in order.")
    if y_train.shape == (len(expected_y),):
        labels = y_train
    elif y_train.shape == (len(expected_y), num_actions):
        if not (np.isin(y_train, (0.0, 1.0)).all() and np.allclose(y_train.sum(axis=1), 1)):
            return "y_train has one row per step but its rows are not one-hot."
        labels = y_train.argmax(axis=1)
    else:
        hint = (f" One-hot rows need num_classes=self.actions ({num_actions}), not a hard-coded 2."
                if y_train.ndim == 2 and y_train.shape[1] == 2 and num_actions != 2 else "")
        return (f"y_train has shape {y_train.shape}, expected ({len(expected_y)},) integer labels or "
                f"({len(expected_y)}, {num_actions}) one-hot rows.{hint}")
    if not np.array_equal(labels, expected_y):
        row = int(np.argmax(labels != expected_y))
        return f"y_train row {row} means action {labels[row]:g}, expected {expected_y[row]}: the action of that step."
    if not value["unchanged"]:
        return "the rewards or episodes passed in were modified: build new arrays, leave the inputs as they were."
    return None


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
              "filter_episodes", check_filter_episodes, operations=(filter_elite,))
