"""The grader's checks: one function per method of the contract, in one ordered list.

Each check runs in the grader's process and asks the submission's child
process for plain data (see :mod:`grader.worker`); every expected value is
computed here. A check of one method builds its agent without the others
where it can (a bare agent with the grader's own model, a recording
``get_action``), so one bug costs the check of its own method, not all.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import math
import time
from typing import Callable

import numpy as np

from grader.envs import ENV_ID
from grader.sandbox import Outcome, RecordedEnv, Sandbox, play_in_lockstep
from grader.stats import hoeffding_tolerance

OUTPUT_LIMIT = 1_000_000
"""Characters one method may print before it costs its check."""
RANDOM_POLICY_MEAN = 22.4
"""Mean reward of uniformly random actions on CartPole-v0 (measured over 10,000 episodes)."""


@dataclasses.dataclass
class Result:
    id: str
    max_score: float
    score: float = 0.0
    lines: list[str] = dataclasses.field(default_factory=list)
    details: list[str] = dataclasses.field(default_factory=list)
    output: str = ""
    seconds: float = 0.0
    skipped: bool = False

    @property
    def passed(self) -> bool:
        return self.score >= self.max_score

    def fail(self, line: str) -> "Result":
        self.lines.append(line)
        return self


class Context:
    """What the checks share: the child process, the seed and what was found so far."""

    def __init__(self, sandbox: Sandbox, seed: int, budget: float, verbose: bool, progress: Callable[[str], None]):
        self.sandbox = sandbox
        self.seed = seed
        self.budget = budget
        self.verbose = verbose
        self.progress = progress
        self.description: dict = {}
        self.results: dict[str, Result] = {}

    def derived_seed(self, purpose: str) -> int:
        """A seed for one purpose, fixed by the grader's seed: same seed, same report."""
        digest = hashlib.sha256(f"{self.seed}:{purpose}".encode()).digest()
        return int.from_bytes(digest[:4], "little")


@dataclasses.dataclass
class Check:
    id: str
    points: float
    summary: str
    method: str | None
    function: Callable[[Context, Result], None]


# -- messages -------------------------------------------------------------

HINTS = [
    ("too many values to unpack (expected 4)",
     "old gym API: gymnasium's env.step() returns 5 values: observation, reward, terminated, truncated, info"),
    ("not enough values to unpack (expected 5",
     "env.step() returns 5 values (observation, reward, terminated, truncated, info); env.reset() returns 2"),
    ("'tuple' object has no attribute",
     "old gym API: gymnasium's env.reset() returns (observation, info); write observation, info = env.reset()"),
    ("probabilities do not sum to 1",
     "np.random.choice rejects float32 probabilities: cast to float64 first, then divide by their sum"),
    ("invalid value for `units`",
     "Dense(units=...) got a numpy.int64 (env.action_space.n is one): pass int(...)"),
    ("Received an invalid value for",
     "Keras wants plain Python ints for sizes: wrap env.action_space.n and shape[0] in int()"),
    ("missing 1 required positional argument",
     "the contract's signatures are fixed: Agent(env) and the methods' arguments as in the template"),
    ("must have the same rank",
     "the loss and the labels do not match: sparse_categorical_crossentropy takes integer labels (M,), "
     "categorical_crossentropy one-hot labels (M, actions); filter_episodes' y_train must suit the model's loss"),
    ("before calling env.reset()",
     "reset the env at the start of every episode: observation, info = self.env.reset()"),
    ("Cannot call env.step() before calling env.reset()",
     "reset the env at the start of every episode: observation, info = self.env.reset()"),
]


def explain_error(outcome: Outcome, call: str, ctx: Context, method: str | None) -> list[str]:
    """Lines that say what the call did instead of returning, with a hint for the known mistakes."""
    error = outcome.error or {}
    kind = error.get("kind")
    message = error.get("message", "")
    if kind == "not_implemented":
        return [f"{call}: not implemented yet (it raises NotImplementedError): fill in its TODO(student)."]
    if kind == "import":
        load_error = (ctx.sandbox.load or {}).get("error", {})
        return [f"{call}: not graded, the file could not be imported: {load_error.get('message', '')}"]
    if kind == "timeout":
        lines = [f"{call} {message}: an endless loop, or far too slow? A while loop must end when "
                 "step() returns terminated or truncated."]
    elif kind in ("died", "memory"):
        lines = [f"{call}: {message}"]
    elif kind == "interrupted":
        lines = [f"{call}: not finished, grading was interrupted"]
    elif kind == "exit":
        lines = [f"{call} called {message}: a method returns its result; it must never end the program."]
    elif kind == "input":
        lines = [f"{call} called input(): there is no keyboard when grading; remove the input() call."]
    elif kind == "env":
        lines = [f"{call}: the env refused a call: {message}"]
    else:
        lines = [f"{call} raised {error.get('type', 'an error')}: {message}"]
    for needle, hint in HINTS:
        if needle in message:
            lines.append("Hint: " + hint)
            break
    if error.get("traceback"):
        lines.append("Your code, where it happened:\n" + error["traceback"].rstrip())
    if method and _has_todo(ctx, method):
        lines.append(f"(Agent.{method} still has its TODO(student) marker.)")
    return lines


def _has_todo(ctx: Context, method: str) -> bool:
    return bool(ctx.description.get("methods", {}).get(method, {}).get("todo"))


def call(ctx: Context, result: Result, operation: str, arguments: dict, timeout: float, what: str,
         method: str | None, envs: dict | None = None) -> Outcome | None:
    """Run an operation; on failure write why into result and return None."""
    outcome = ctx.sandbox.call(operation, arguments, timeout=timeout, envs=envs)
    if outcome.output:
        result.output += outcome.output
    if outcome.output_chars > OUTPUT_LIMIT:
        result.fail(f"{what} printed {outcome.output_chars:,} characters (the limit is {OUTPUT_LIMIT:,}): "
                    "print a summary line, not every step.")
        return None
    if not outcome.ok:
        for line in explain_error(outcome, what, ctx, method):
            result.fail(line)
        return None
    return outcome


def _suggest(ctx: Context, name: str) -> str:
    defined = ctx.description.get("defined", [])
    close = difflib.get_close_matches(name, defined, n=1, cutoff=0.4)
    if not close and name == "generate_model":
        close = [m for m in defined if "model" in m][:1]
    found = ", ".join(defined) if defined else "none"
    return (f" Did you name it {close[0]}? " if close else " ") + f"(Agent's methods: {found}.)"


# -- init -----------------------------------------------------------------

INIT_ENVS = [(ENV_ID, 4, 2), ("Acrobot-v1", 6, 3), ("MountainCar-v0", 2, 3)]


def check_init(ctx: Context, result: Result) -> None:
    """Agent(env) stores the env, reads both sizes from it and builds the model with generate_model.

    generate_model is replaced by a recorder here, so this check proves
    __init__ alone: the sizes it passes, as plain ints, for three envs.
    """
    counts = (ctx.sandbox.load or {}).get("counts", {})
    if counts.get("steps") or counts.get("fits"):
        result.fail(f"Importing the file played {counts.get('steps', 0)} env steps and called fit/train_on_batch "
                    f"{counts.get('fits', 0)} times: put training and playing under "
                    "if __name__ == \"__main__\": so that importing the file runs nothing.")
    for env_id, observations, actions in INIT_ENVS:
        outcome = call(ctx, result, "init", {"env_id": env_id}, 60, f"Agent(gymnasium.make({env_id!r}))", "__init__")
        if outcome is None:
            break
        value = outcome.value
        problems = []
        if not value["env_is_self_env"]:
            problems.append("self.env is not the env given to Agent(env)")
        for name, expected, source in (("observations", observations, "env.observation_space.shape[0]"),
                                       ("actions", actions, "int(env.action_space.n)")):
            got = value[name]
            if got["type"] != "int" or got["value"] != expected:
                cartpole_value = {"observations": 4, "actions": 2}[name]
                hard = (" It looks hard-coded: read it from the env." if got["value"] == cartpole_value
                        and expected != cartpole_value else "")
                kind = f" ({got['type']}: use int(...))" if got["type"] not in ("int",) and got["value"] == expected else ""
                problems.append(f"self.{name} is {got['value']!r}{kind}, expected {expected} ({source}).{hard}")
        calls = value["calls"]
        if len(calls) != 1:
            problems.append(f"__init__ called self.generate_model {len(calls)} times; expected once: "
                            "self.model = self.generate_model(num_input_dim=..., num_output_dim=...)")
        else:
            arguments = list(calls[0]["args"]) + [calls[0]["kwargs"].get(k) for k in ("num_input_dim", "num_output_dim")
                                                   if k in calls[0]["kwargs"]]
            given = [(a["type"], a["value"]) for a in arguments]
            if given != [("int", observations), ("int", actions)]:
                shown = ", ".join(f"{v!r} ({t})" for t, v in given)
                hint = " Hint: numpy.int64 is not an int for Keras' Dense(units=...): wrap it in int()." if any(
                    t != "int" and v in (observations, actions) for t, v in given) else ""
                problems.append(f"generate_model got ({shown}), expected ({observations}, {actions}) as ints.{hint}")
            if not value["model_is_returned"]:
                problems.append("self.model is not what generate_model returned")
        if problems:
            result.fail(f"For {env_id} ({observations} observations, {actions} actions): " + " ".join(problems))
        else:
            result.details.append(f"{env_id}: observations {observations}, actions {actions}, model from generate_model")
    if _has_todo(ctx, "__init__") and result.lines:
        result.lines.append("(Agent.__init__ still has its TODO(student) marker.)")
    if not result.lines:
        result.score = result.max_score


# -- generate_model -------------------------------------------------------

MODEL_SIZES = [(4, 2), (6, 3), (2, 3), (8, 5)]


def check_generate_model(ctx: Context, result: Result) -> None:
    """generate_model(d, a): a compiled Keras model, (None, d) -> (None, a), probability rows, trainable."""
    passed = 0
    for num_inputs, num_actions in MODEL_SIZES:
        what = f"generate_model(num_input_dim={num_inputs}, num_output_dim={num_actions})"
        outcome = call(ctx, result, "generate_model", {"num_inputs": num_inputs, "num_actions": num_actions}, 60,
                       what, "generate_model")
        if outcome is None:
            break
        value = outcome.value
        if value["type"] == "NoneType":
            result.fail(f"{what} returned None: not implemented yet (build, compile and return a Keras model).")
            break
        if not value["is_keras"]:
            result.fail(f"{what} returned a {value['type']}, expected a keras.Model (keras.Sequential([...])).")
            break
        problems = []
        expected_shape = [8, num_actions]
        if value.get("output_shape") != expected_shape:
            got = value.get("output_shape")
            hint = " The output layer looks hard-coded: use num_output_dim." if got and got[-1] == 2 else ""
            problems.append(f"on a batch of shape (8, {num_inputs}) it returned shape {tuple(got) if got else got}, "
                            f"expected (8, {num_actions}).{hint}")
        elif value.get("input_shape") not in (None, [None, num_inputs]):
            problems.append(f"its input shape is {tuple(value['input_shape'])}, expected (None, {num_inputs}): "
                            "use keras.Input((num_input_dim,)).")
        else:
            outputs = np.asarray(value["outputs"])
            sums = outputs.sum(axis=1)
            if (outputs < -1e-6).any() or not np.allclose(sums, 1.0, atol=1e-3):
                problems.append(f"its output rows are not probabilities (row sums {np.round(sums[:3], 3).tolist()}..., "
                                "min value {:.3g}): put activation=\"softmax\" on the output layer.".format(outputs.min()))
        if not problems:
            if not value.get("compiled"):
                problems.append("the model is not compiled: call model.compile(optimizer=..., loss=...) before returning it.")
            elif "crossentropy" not in str(value.get("loss", "")).lower().replace("_", ""):
                problems.append(f"its loss is {value.get('loss')!r}; the cross-entropy method needs a cross-entropy loss "
                                "(\"sparse_categorical_crossentropy\" for integer labels, \"categorical_crossentropy\" for one-hot).")
            elif "label_format" not in value:
                errors = "; ".join(f"{k} labels: {v}" for k, v in value.get("fit_errors", {}).items())
                problems.append(f"model.train_on_batch failed with both label formats ({errors}).")
            elif not value["after"] > value["before"] + 0.05:
                problems.append(f"after 30 training steps towards one action its probability went from "
                                f"{value['before']:.2f} to {value['after']:.2f}: the model does not learn "
                                "(a learning rate of 0? trainable=False?).")
        if problems:
            result.fail(f"{what}: " + " ".join(problems))
        else:
            passed += 1
            result.details.append(f"{what}: ok, {value['label_format']} labels, loss {value['loss']}")
    if passed == len(MODEL_SIZES):
        result.score = result.max_score


# -- get_action -----------------------------------------------------------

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
    outcome = call(ctx, result, "get_action", {"calls_per_case": 1000, "time_budget": GET_ACTION_BUDGET}, 90,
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
        if _has_todo(ctx, "get_action"):
            result.fail("(Agent.get_action still has its TODO(student) marker: not implemented yet.)")
        return
    result.details.append(f"{seconds * 1000:.2f} ms per call")
    if seconds > SLOW_CALL:
        result.score = result.max_score * 0.6
        result.fail(f"get_action is correct but takes {seconds * 1000:.0f} ms per call (the limit is "
                    f"{SLOW_CALL * 1000:.0f} ms): solving CartPole needs tens of thousands of calls. " + PREDICT_HINT)
        return
    result.score = result.max_score


# -- get_samples ----------------------------------------------------------

SAMPLE_RUNS = [
    # (env id, time limit, episodes, policy). A short limit makes truncation
    # common; the balancing policy plays full 200-step episodes, so a loop
    # cut at 100 steps shows.
    (ENV_ID, 12, 5, "random"),
    ("MountainCar-v0", 6, 3, "random"),
    (ENV_ID, None, 2, "balance"),
]


def check_get_samples(ctx: Context, result: Result) -> None:
    """get_samples returns the episodes that really happened on self.env.

    The env lives in the grader's process and records every reset and step;
    get_action is replaced by a recorder. Each returned episode must match the
    record: count, length, every (observation, action) pair, the total reward,
    and its end on terminated or truncated, with a time limit short enough
    that ignoring truncated shows.
    """
    for run, (env_id, limit, episodes, policy) in enumerate(SAMPLE_RUNS):
        recorded = RecordedEnv(env_id, ctx.derived_seed(f"get_samples:{run}"), max_episode_steps=limit)
        what = f"get_samples({episodes}) on {env_id} with a {recorded.max_episode_steps}-step time limit"
        outcome = call(ctx, result, "get_samples", {"env_handle": run, "description": recorded.description(),
                                                    "num_episodes": episodes, "policy": policy}, 30, what,
                       "get_samples", envs={run: recorded})
        if outcome is None:
            _add_env_problems(result, recorded)
            return
        problems = compare_samples(outcome.value, recorded, episodes)
        if problems:
            result.fail(f"{what}: " + problems[0])
            result.lines.extend(problems[1:3])
            return
        ends = [("truncated" if e["truncated"] else "terminated") for e in recorded.episodes()]
        result.details.append(f"{what}: {episodes} episodes match the env's record ({', '.join(ends)})")
    result.score = result.max_score


def _add_env_problems(result: Result, recorded: RecordedEnv) -> None:
    for problem in recorded.problems[:1]:
        result.fail("The env recorded: " + problem)


def compare_samples(value: dict, recorded: RecordedEnv, num_episodes: int) -> list[str]:
    """What differs between what get_samples returned and what the env recorded."""
    returned = value["returned"]
    if "error" in returned:
        return [returned["error"]]
    asked = value["asked"]
    bad_observations = [a["observation"]["bad"] for a in asked if isinstance(a["observation"], dict)]
    if bad_observations:
        hint = (" Hint: gymnasium's env.reset() returns (observation, info): write observation, info = env.reset()."
                if "tuple" in bad_observations[0] else "")
        return [f"get_action was called with {bad_observations[0]}, not an observation array.{hint}"]
    if recorded.problems:
        return ["the env recorded: " + recorded.problems[0]]
    episodes = recorded.episodes()
    rewards, steps = returned["rewards"], returned["episodes"]
    if not episodes:
        return ["nothing was played on self.env (no reset, no step): does get_samples use a global env instead of "
                "self.env?"]
    after_end = sum(e["steps_after_end"] for e in episodes)
    if after_end:
        truncated_first = any(e["truncated"] for e in episodes)
        hint = ("truncated is ignored: end the episode when terminated or truncated." if truncated_first else
                "end the episode when step() returns terminated or truncated.")
        return [f"env.step() was called {after_end} times after an episode had ended: {hint}"]
    unfinished = [i for i, e in enumerate(episodes) if not (e["terminated"] or e["truncated"])]
    if unfinished:
        return [f"episode {unfinished[0] + 1} was not played to its end (no terminated or truncated before the next "
                f"reset): play every episode to its end (not range(100): CartPole-v0 episodes last up to 200 steps)."]
    if len(episodes) != num_episodes:
        return [f"the env was reset {len(episodes)} times for {num_episodes} episodes."]
    if len(rewards) != num_episodes or len(steps) != num_episodes:
        hint = (" Hint: only the last episode is returned: is the append (or the while loop) dedented out of the "
                "episode loop?" if len(steps) == 1 or len(rewards) == 1 else "")
        return [f"returned {len(rewards)} rewards and {len(steps)} episodes for {num_episodes} episodes played.{hint}"]
    for index, (episode, returned_steps, reward) in enumerate(zip(episodes, steps, rewards)):
        label = f"episode {index + 1}"
        if len(returned_steps) != len(episode["actions"]):
            return [f"{label} has {len(returned_steps)} steps, but the env played {len(episode['actions'])}."]
        for step_index, (observation, action) in enumerate(returned_steps):
            if isinstance(observation, dict):
                return [f"{label}, step {step_index + 1}: the observation is {observation['bad']}, not an array."]
            if isinstance(action, dict):
                return [f"{label}, step {step_index + 1}: the action is {action['bad']}, not an int."]
            expected = episode["observations"][step_index]
            if observation.shape != expected.shape or not np.allclose(observation, expected, atol=1e-6):
                following = episode["observations"][step_index + 1]
                hint = (" It is the observation returned by that step (the next one): store the observation the "
                        "action was chosen for." if observation.shape == following.shape and np.allclose(
                            observation, following, atol=1e-6) else "")
                return [f"{label}, step {step_index + 1}: observation {np.round(observation, 4).tolist()} but the env "
                        f"showed {np.round(expected, 4).tolist()}.{hint}"]
            if action != episode["actions"][step_index]:
                return [f"{label}, step {step_index + 1}: action {action}, but the env received "
                        f"{episode['actions'][step_index]}: store the action you passed to env.step()."]
        total = float(sum(episode["rewards"]))
        if not math.isclose(reward, total, abs_tol=1e-6):
            return [f"{label}: total reward {reward:g}, but the env paid {total:g} over its {len(episode['actions'])} steps."]
    actions_asked = [a["action"] for a in asked]
    played = [a for e in episodes for a in e["actions"]]
    if actions_asked != played:
        return ["the actions played are not the ones get_action returned: choose every action with self.get_action."]
    return []


# -- filter_episodes ------------------------------------------------------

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
        outcome = call(ctx, result, "filter_episodes",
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


# -- train ----------------------------------------------------------------

TRAIN_ROUNDS = 6
TRAIN_SETTINGS = {"percentile": 70, "num_iterations": 5, "num_episodes": 16}
TRAIN_EVAL_EPISODES = 20
TRAIN_BAR = 50.0
"""The mean a short training must reach over the grader's 20 episodes. A random
policy averages 22.4 (standard deviation 12 per episode, 2.7 for a mean of 20):
50 is ten standard deviations above it."""


def _check_train_return(returned: dict, settings: dict) -> str | None:
    if "error" in returned:
        return "train " + returned["error"]
    means, bounds = returned["means"], returned["bounds"]
    iterations = settings["num_iterations"]
    if len(means) != len(bounds):
        return f"train returned {len(means)} reward means but {len(bounds)} reward bounds: one of each per iteration."
    if not 1 <= len(means) <= iterations:
        return f"train(num_iterations={iterations}) returned {len(means)} entries, expected one per iteration run."
    if len(means) < iterations and means[-1] < SOLVED_BAR:
        return (f"train(num_iterations={iterations}) stopped after {len(means)} iterations at a mean of "
                f"{means[-1]:.1f}, below the threshold {SOLVED_BAR:g}: stop early only when solved (read "
                "env.spec.reward_threshold; 500 is v1's and can never be reached in v0).")
    return None


Checkup = Callable[[int, float], "tuple[bool, str] | None"]
"""After training round N, within a timeout, plays the grader's episodes: (passed, a line for the progress),
or None when get_action failed (the reason is in the result)."""


def train_in_rounds(ctx: Context, result: Result, handle: int, purpose: str, rounds: int | None, time_limit: float,
                    label: str, checkup: Checkup) -> dict | None:
    """Train a fresh agent in rounds of train(), with a check-up on the grader's envs after each.

    Stops once a check-up passes, or the time limit or the rounds run out
    (``rounds=None``: only the time limit). None: the agent could not be built.
    """
    outcome = call(ctx, result, "new_agent", {"handle": handle, "env_id": ENV_ID, "seed": ctx.derived_seed(purpose)},
                   60, "Agent(gymnasium.make('CartPole-v0'))", "__init__")
    if outcome is None:
        return None
    start = time.monotonic()
    iterations = 0
    passed = False
    for round_number in itertools.count(1) if rounds is None else range(1, rounds + 1):
        remaining = time_limit - (time.monotonic() - start)
        if remaining <= 1:
            break
        what = "train(percentile={percentile}, num_iterations={num_iterations}, num_episodes={num_episodes})".format(
            **TRAIN_SETTINGS)
        # The time limit decides whether a round starts; a started round may
        # run over it by a grace period, so the training so far is not lost.
        grace = max(60.0, 0.25 * time_limit)
        outcome = call(ctx, result, "train_round", {"handle": handle, **TRAIN_SETTINGS}, remaining + grace, what,
                       "train")
        if outcome is None:
            return {"crashed": True}
        problem = _check_train_return(outcome.value["returned"], TRAIN_SETTINGS)
        if problem:
            result.fail(problem)
            return {"crashed": True}
        iterations += len(outcome.value["returned"]["means"])
        checked = checkup(round_number, max(60.0, time_limit - (time.monotonic() - start)))
        if checked is None:
            return {"crashed": True}
        passed, line = checked
        ctx.progress(f"  {label} round {round_number}: {iterations} iterations, "
                     f"{time.monotonic() - start:5.1f} s; {line}")
        if passed:
            break
    return {"crashed": False, "passed": passed, "iterations": iterations, "seconds": time.monotonic() - start}


def grader_episodes(ctx: Context, result: Result, handle: int, seeds: list[int], timeout: float, during: str,
                    give_up_below: float | None = None) -> dict | None:
    """The submission's get_action plays the grader's episodes; None (and the reason in result) if it fails."""
    evaluation = play_in_lockstep(ctx.sandbox, handle, ENV_ID, seeds, timeout=timeout, give_up_below=give_up_below)
    if "error_outcome" in evaluation:
        for line in explain_error(evaluation["error_outcome"], f"get_action during {during}", ctx, "get_action"):
            result.fail(line)
        return None
    if "error" in evaluation:
        result.fail(evaluation["error"])
        return None
    return evaluation


def check_train(ctx: Context, result: Result) -> None:
    """A short train() from a fresh agent clearly beats random actions on the grader's own episodes.

    train(percentile=70, num_iterations=5, num_episodes=16) in up to six
    rounds; after each, 20 episodes on the grader's envs, the agent's
    get_action choosing. Passing needs a mean of 50 (random actions: 22.4).
    """
    means: list[float] = []

    def checkup(round_number: int, timeout: float) -> tuple[bool, str] | None:
        seeds = [ctx.derived_seed(f"train:round{round_number}:{i}") for i in range(TRAIN_EVAL_EPISODES)]
        evaluation = grader_episodes(ctx, result, 1, seeds, timeout, "the grader's episodes")
        if evaluation is None:
            return None
        means.append(float(np.mean(evaluation["totals"])))
        return means[-1] >= TRAIN_BAR, f"the grader's {TRAIN_EVAL_EPISODES} episodes average {means[-1]:.1f}"

    outcome = train_in_rounds(ctx, result, 1, "train", TRAIN_ROUNDS, 150.0, "train", checkup)
    if outcome is None or outcome["crashed"]:
        return
    if outcome["passed"]:
        result.score = result.max_score
        result.details.append(f"after {outcome['iterations']} iterations the agent averages {means[-1]:.1f} over the "
                              f"grader's {TRAIN_EVAL_EPISODES} episodes (random actions: {RANDOM_POLICY_MEAN})")
        return
    result.fail(f"after {outcome['iterations']} iterations ({outcome['seconds']:.0f} s) the agent averages "
                f"{means[-1] if means else 0:.1f} over the grader's {TRAIN_EVAL_EPISODES} episodes; random actions "
                f"average {RANDOM_POLICY_MEAN}, and a learning agent passes {TRAIN_BAR:.0f}.")
    result.fail("Hint: each iteration must fit self.model on the elite that filter_episodes returns (x_train, y_train), "
                "and keep the same model between calls. A learning rate of 0.01 learns CartPole in a few dozen steps.")


# -- play -----------------------------------------------------------------

def check_play(ctx: Context, result: Result) -> None:
    """play returns the totals of the episodes that really happened and leaves the model as it was."""
    episodes = 3
    recorded = RecordedEnv(ENV_ID, ctx.derived_seed("play"))
    what = f"play({episodes})"
    outcome = call(ctx, result, "play", {"env_handle": 0, "description": recorded.description(),
                                         "num_episodes": episodes}, 60, what, "play", envs={0: recorded})
    if outcome is None:
        _add_env_problems(result, recorded)
        return
    value = outcome.value
    returned = value["returned"]
    if "error" in returned:
        result.fail(f"{what} {returned['error']}: return the list of the episodes' total rewards.")
        return
    if not value["model_unchanged"]:
        result.fail(f"{what} changed the model: play must not learn (no fit, no train, no new model).")
        return
    played = recorded.episodes()
    totals = [float(sum(e["rewards"])) for e in played]
    if recorded.problems:
        result.fail(f"{what}: the env recorded: {recorded.problems[0]}")
        return
    if len(played) != episodes or any(not (e["terminated"] or e["truncated"]) for e in played):
        result.fail(f"{what} played {len(played)} episodes on self.env (each to its end?), expected {episodes}.")
        return
    rewards = returned["rewards"]
    if len(rewards) != episodes or not all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(rewards, totals)):
        result.fail(f"{what} returned {rewards}, but the env's episodes paid {totals}.")
        return
    if value["get_action_calls"] != sum(len(e["actions"]) for e in played):
        result.fail(f"{what} did not choose every action with self.get_action.")
        return
    result.details.append(f"{what} returned {rewards}, as the env recorded; model unchanged")
    result.score = result.max_score


# -- solved ---------------------------------------------------------------

SOLVED_EPISODES = 100
SOLVED_BAR = 195.0
PARTIAL_SHARE = 0.7
"""Below 195, at most this share of the points, rising linearly from a mean of 25."""


def solved_score(mean: float, points: float) -> float:
    if mean >= SOLVED_BAR:
        return points
    share = PARTIAL_SHARE * min(max((mean - 25.0) / (SOLVED_BAR - 25.0), 0.0), 1.0)
    return math.floor(points * share * 10) / 10


SOLVED_CHECKUP = [(10, 198.0), (30, 199.0), (40, 199.0)]
"""The check-up after each round of the solved check, in stages: 10 episodes averaging 198, then 30 more with
the 40 averaging 199, then 40 more with the 80 averaging 199. A stage stops at the episode that makes its bar
unreachable, so a policy that is not ready costs a few episodes, not 80.

Stricter than 195 on purpose: a policy that learned by sampling still drops an episode now and then, and one
whose check-up averages 195 often averages less over the 100 final episodes. With the old rule (10 episodes
at 195, twice in a row) the solution lost 7.8 points on seed 3 after two check-ups at 200.
``python benchmarks/checkup_rules.py`` replays rules on recorded training runs (the README has its table).
"""


def train_does_not_run(ctx: Context) -> bool:
    """The train check found that train() raises, is not implemented or hangs: solved would only repeat that."""
    train_result = ctx.results.get("train")
    return train_result is not None and train_result.score == 0 and any(
        "raised" in line or "not implemented" in line or "did not finish" in line for line in train_result.lines)


NOT_ATTEMPTED = "not attempted: train() does not run (see the train check); fix it first."


def check_solved(ctx: Context, result: Result) -> None:
    """Training as long as the budget allows, then 100 consecutive episodes on the grader's envs average >= 195.

    The agent is trained by its own train() in rounds of 5 iterations of 16
    episodes (percentile 70). After each round the grader plays a check-up on
    its own envs (SOLVED_CHECKUP); once one passes, or the budget is spent, it
    plays 100 fresh consecutive episodes, seeded from the grader's seed, in its
    own process. The submission only answers get_action for each observation.
    """
    if train_does_not_run(ctx):
        result.fail(NOT_ATTEMPTED)
        return
    budget = ctx.budget

    def checkup(round_number: int, timeout: float) -> tuple[bool, str] | None:
        played: list[float] = []
        parts = []
        passed = True
        for stage, (episodes, bar) in enumerate(SOLVED_CHECKUP):
            seeds = [ctx.derived_seed(f"solved:round{round_number}:{stage}:{i}") for i in range(episodes)]
            count = len(played) + episodes
            # The episodes of this stage must bring the mean of all so far to the bar.
            needed = (bar * count - sum(played)) / episodes
            evaluation = grader_episodes(ctx, result, 2, seeds, timeout, "the grader's check-up", needed)
            if evaluation is None:
                return None
            if evaluation.get("gave_up"):
                parts.append(f"an episode of {evaluation['settled_by']:.0f} steps: {count} can no longer "
                             f"average {bar:g}")
                passed = False
                break
            played += evaluation["totals"]
            mean = float(np.mean(played))
            parts.append(f"{count} episodes average {mean:.1f} (needs {bar:g})")
            if mean < bar:
                passed = False
                break
        return passed, "check-up: " + ", then ".join(parts) + (": solved" if passed else "")

    outcome = train_in_rounds(ctx, result, 2, "solved", None, budget, "solved", checkup)
    if outcome is None or outcome["crashed"]:
        return
    seeds = [ctx.derived_seed(f"solved:final:{i}") for i in range(SOLVED_EPISODES)]
    evaluation = grader_episodes(ctx, result, 2, seeds, 300.0, "the evaluation")
    if evaluation is None:
        return
    totals = np.asarray(evaluation["totals"])
    mean = float(totals.mean())
    summary = (f"{SOLVED_EPISODES} evaluation episodes after {outcome['iterations']} iterations "
               f"({outcome['seconds']:.0f} s of training): mean {mean:.1f}, min {totals.min():.0f}, "
               f"std {totals.std():.1f}")
    scheme = (f"Scheme: a mean of {SOLVED_BAR:.0f} or more earns {result.max_score:g} points; below, up to "
              f"{PARTIAL_SHARE:.0%} of them, rising linearly from a mean of 25.")
    result.score = solved_score(mean, result.max_score)
    if mean >= SOLVED_BAR:
        result.details.append(summary + ": solved")
        result.details.append(scheme)
    else:
        result.fail(summary + f": not solved (needs {SOLVED_BAR:.0f}).")
        result.lines.append(scheme)
        if not outcome["passed"]:
            result.lines.append(f"The training budget of {budget:.0f} s ran out before a check-up passed: learn "
                                "faster (a higher learning rate, a few gradient steps per iteration) or give it "
                                "--budget.")


CHECKS: list[Check] = [
    Check("init", 10, "Agent(env) stores the env and reads the sizes from it, for envs of three sizes", "__init__",
          check_init),
    Check("generate_model", 10, "a compiled softmax Keras model of the right shapes that learns", "generate_model",
          check_generate_model),
    Check("get_action", 10, "samples actions with the model's probabilities (statistical test), fast", "get_action",
          check_get_action),
    Check("get_samples", 15, "returns the episodes that really happened, ended by terminated or truncated",
          "get_samples", check_get_samples),
    Check("filter_episodes", 15, "keeps the episodes at or above the percentile bound, ties included",
          "filter_episodes", check_filter_episodes),
    Check("train", 10, "a short training clearly beats random actions on the grader's episodes", "train", check_train),
    Check("play", 5, "returns the totals of the episodes that happened, without learning", "play", check_play),
    Check("solved", 25, "after training, 100 evaluation episodes on the grader's envs average >= 195", "train",
          check_solved),
]
CHECK_IDS = [check.id for check in CHECKS]
