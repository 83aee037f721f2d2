"""Training a submission's agent in rounds, and its get_action playing the grader's episodes.

What the ``train`` and ``solved`` checks share: a fresh ``Agent`` kept in the
child between operations, rounds of its own ``train()``, and episodes on envs
that live in the grader's process (``play_in_lockstep``), where the child
only answers with actions. While it trains and while the grader's episodes
are played, the agent's actions are drawn by the grader's own sampler from
the agent's network (``GraderSampler``): what is counted is what the network
learnt, and its get_action (which has its own check) costs nothing here.
"""

from __future__ import annotations

import itertools
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from grader.check import Context, Result, call, explain_error
from grader.child import Child, operation, type_text
from grader.envs import ENV_ID, make_env
from grader.policy import policy_of, sample_actions
from grader.recorded_env import as_action

TRAIN_SETTINGS = {"percentile": 70, "num_iterations": 5, "num_episodes": 16}
"""One round: train(percentile=70, num_iterations=5, num_episodes=16)."""
TRAINING_NEEDS = ("generate_model", "get_samples", "filter_episodes")
"""What train() is made of, in the template's order (get_action is the grader's own while it trains): when one
fails its own check, fix it first."""
STALL_ROUNDS = 10
"""Rounds in a row whose training episodes average no better than the best round before: solved stops there."""
SOLVED_BAR = 195.0
"""CartPole-v0's threshold (env.spec.reward_threshold): an average of 195 over 100 consecutive episodes."""


def check_train_return(returned: dict, settings: dict) -> str | None:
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
    What train() returns does not stop the rounds: whether it learns is read
    from the grader's own episodes, and a wrong return value is reported as
    ``return_problem`` for the train check alone to charge.
    """
    outcome = call(ctx, result, new_agent, {"handle": handle, "env_id": ENV_ID, "seed": ctx.derived_seed(purpose)},
                   60, "Agent(gymnasium.make('CartPole-v0'))", "__init__")
    if outcome is None:
        if not any(line.startswith("It went wrong inside") for line in result.lines):
            result.fail("Without an agent there is nothing to train: fix __init__ first (the init check).")
        return None
    start = time.monotonic()
    iterations = 0
    played_rounds = 0
    return_problem = None
    passed = False
    best_mean, stalled = float("-inf"), 0
    for round_number in itertools.count(1) if rounds is None else range(1, rounds + 1):
        remaining = time_limit - (time.monotonic() - start)
        if remaining <= 1:
            break
        what = "train(percentile={percentile}, num_iterations={num_iterations}, num_episodes={num_episodes})".format(
            **TRAIN_SETTINGS)
        # The time limit decides whether a round starts; a started round may
        # run over it by a grace period, so the training so far is not lost.
        grace = max(60.0, 0.25 * time_limit)
        outcome = call(ctx, result, train_round, {"handle": handle, **TRAIN_SETTINGS}, remaining + grace, what,
                       "train")
        if outcome is None:
            return {"crashed": True}
        played_rounds += 1
        problem = check_train_return(outcome.value["returned"], TRAIN_SETTINGS)
        return_problem = return_problem or problem
        if "means" in outcome.value["returned"]:
            iterations += len(outcome.value["returned"]["means"])
        returns = outcome.value["episode_returns"]
        round_mean = float(np.mean(returns)) if returns else 0.0
        checked = checkup(round_number, max(60.0, time_limit - (time.monotonic() - start)))
        if checked is None:
            return {"crashed": True}
        passed, line = checked
        ctx.progress(f"  {label} round {round_number}: {trained_for(iterations, played_rounds, return_problem)}, "
                     f"{time.monotonic() - start:5.1f} s; its {len(returns)} training episodes average "
                     f"{round_mean:.1f}; {line}")
        if passed:
            break
        if returns:  # a train() that played none on self.env tells nothing of a stall (get_samples says more)
            stalled = 0 if round_mean > best_mean else stalled + 1
            best_mean = max(best_mean, round_mean)
        if rounds is None and stalled >= STALL_ROUNDS:
            break
    return {"crashed": False, "passed": passed, "seconds": time.monotonic() - start, "return_problem": return_problem,
            "trained_for": trained_for(iterations, played_rounds, return_problem),
            "stalled": not passed and stalled >= STALL_ROUNDS and rounds is None, "best_mean": best_mean}


def trained_for(iterations: int, rounds: int, return_problem: str | None) -> str:
    """How much training was done: the iterations train() reported, or the rounds when it reported none."""
    if return_problem is None or iterations:
        return f"{iterations} iterations"
    return f"{rounds} round{'s' if rounds != 1 else ''} of train(num_iterations={TRAIN_SETTINGS['num_iterations']})"


def grader_episodes(ctx: Context, result: Result, handle: int, seeds: list[int], timeout: float, during: str,
                    give_up_below: float | None = None) -> dict | None:
    """The submission's get_action plays the grader's episodes; None (and the reason in result) if it fails."""
    evaluation = play_in_lockstep(ctx.sandbox, handle, ENV_ID, seeds, timeout=timeout, give_up_below=give_up_below)
    if "error_outcome" in evaluation:
        for line in explain_error(evaluation["error_outcome"], f"playing {during} with self.model", ctx, None):
            result.fail(line)
        return None
    if "error" in evaluation:
        result.fail(evaluation["error"])
        return None
    return evaluation


def play_in_lockstep(sandbox, handle: int, env_id: str, seeds: list[int], timeout: float,
                     give_up_below: float | None = None) -> dict:
    """Play one episode per seed on the grader's envs, the submission's get_action choosing.

    The envs live here; the child sees only observations and answers with
    actions. All episodes advance together, one message per time step.
    With ``give_up_below``, play stops as soon as the finished episodes make a
    mean of that much impossible, even if every running episode reached the
    env's best total (its time limit, at one point per step): the result then
    has ``gave_up`` and the total of the episode that settled it.
    """
    envs = [make_env(env_id) for _ in seeds]
    try:
        return _play(sandbox, handle, envs, seeds, timeout, give_up_below)
    finally:
        for env in envs:
            env.close()


def _play(sandbox, handle: int, envs: list, seeds: list[int], timeout: float,
          give_up_below: float | None) -> dict:
    observations = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds)]
    best_total = float(envs[0].spec.max_episode_steps or 0)
    allowed_shortfall = None if give_up_below is None else len(seeds) * (best_total - give_up_below)
    shortfall = 0.0
    totals = [0.0 for _ in seeds]
    running = list(range(len(envs)))
    deadline = time.monotonic() + timeout
    calls = 0
    seconds_in_child = 0.0
    while running:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return {"error": f"the evaluation did not finish within {timeout:.0f} s "
                             f"({calls} get_action calls answered)", "totals": totals}
        outcome = sandbox.call(act, {"handle": handle, "observations": [observations[i] for i in running]},
                               timeout=remaining)
        if not outcome.ok:
            return {"error_outcome": outcome, "totals": totals}
        seconds_in_child += outcome.seconds
        actions = outcome.value["actions"]
        calls += len(actions)
        still_running = []
        for index, action in zip(running, actions):
            valid = as_action(action, int(envs[index].action_space.n))
            if valid is None:
                return {"error": f"get_action returned {action['bad'] if isinstance(action, dict) else action!r}; "
                                 f"an action is one int in range({int(envs[index].action_space.n)})",
                        "totals": totals}
            observation, reward, terminated, truncated, _info = envs[index].step(valid)
            totals[index] += float(reward)
            observations[index] = observation
            if not (terminated or truncated):
                still_running.append(index)
            elif allowed_shortfall is not None:
                shortfall += best_total - totals[index]
                if shortfall > allowed_shortfall + 1e-9:
                    return {"gave_up": True, "settled_by": totals[index], "totals": totals, "calls": calls}
        running = still_running
    return {"totals": totals, "calls": calls, "seconds_per_call": seconds_in_child / max(calls, 1)}


class GraderSampler:
    """The grader's get_action for train and solved: an action drawn from ``agent.model``'s probabilities.

    It stands in for the agent's own get_action (which has its own check)
    while train() runs and while the grader's episodes are played, so that
    the network itself plays what is counted, whatever get_action does, and
    at the cost of a NumPy forward pass for a network of Dense layers
    (grader.policy). A model that is not a Keras model cannot be sampled:
    the contract says it is one, and get_action never stands in for it.
    """

    def __init__(self, agent, rng: np.random.Generator):
        self.agent = agent
        self.rng = rng
        self.kept: tuple | None = None
        """(model, optimizer steps, policy): the weights read at that step of the optimizer."""

    def probabilities(self, observations, fresh: bool) -> np.ndarray:
        """The agent's network on these observations; ``fresh``: read its weights now, whatever was kept."""
        import keras

        model = getattr(self.agent, "model", None)
        if not isinstance(model, keras.Model):
            raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader draws the "
                                 "actions of train and solved from self.model's probabilities")
        # Reading the weights costs ~0.12 ms, ten times the forward pass. Within train() they change when the
        # optimizer steps, so they are kept until its step count moves or the model is swapped.
        optimizer = getattr(model, "optimizer", None)
        steps = int(optimizer.iterations.numpy()) if optimizer is not None and not fresh else None
        if fresh or steps is None or self.kept is None or self.kept[:2] != (model, steps):
            self.kept = (model, steps, policy_of(model))
        return self.kept[2](np.asarray(observations, dtype=np.float32).reshape(len(observations), -1))

    def __call__(self, observation):
        return int(sample_actions(self.probabilities([observation], fresh=False), self.rng)[0])

    def act(self, observations) -> list:
        return [int(action) for action in sample_actions(self.probabilities(observations, fresh=True), self.rng)]


class NotAKerasModel(TypeError):
    """self.model is not a Keras model, so the grader cannot draw actions from it."""


@operation(reseed=False)
def new_agent(child: Child, handle: int, env_id: str, seed: int) -> dict:
    """A fresh Agent(env) on a local env, kept for train rounds and evaluation.

    The env counts every episode's return itself (RecordEpisodeStatistics),
    so the grader knows what the training episodes scored whatever train()
    returns.
    """
    child.seed_everything(seed)
    env = gym.wrappers.RecordEpisodeStatistics(make_env(env_id), buffer_length=100_000)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    child.agents[handle] = agent = child.agent_class()(env)
    child.samplers[handle] = GraderSampler(agent, np.random.default_rng(seed))
    child.recorders[handle] = env
    return {"model": type(getattr(agent, "model", None)).__name__}


@operation(reseed=False)
def train_round(child: Child, handle: int, percentile: float, num_iterations: int, num_episodes: int) -> dict:
    """One call of the agent's own train(), continuing from where the last one left it, the grader sampling."""
    agent, sampler, recorder = child.agents[handle], child.samplers[handle], child.recorders[handle]
    episodes_before = recorder.episode_count
    agent.get_action = sampler  # an instance attribute: it shadows the class's get_action for this agent only
    start = time.perf_counter()
    try:
        returned = agent.train(percentile=percentile, num_iterations=num_iterations, num_episodes=num_episodes)
    finally:
        if agent.__dict__.get("get_action") is sampler:
            del agent.__dict__["get_action"]
    seconds = time.perf_counter() - start
    played = recorder.episode_count - episodes_before
    returns = [float(value) for value in list(recorder.return_queue)[-played:]] if played else []
    return {"returned": describe_train_result(returned), "seconds": seconds, "episode_returns": returns}


@operation(reseed=False)
def act(child: Child, handle: int, observations) -> dict:
    """An action for each observation of a batch of the grader's episodes, drawn from the agent's network."""
    return {"actions": child.samplers[handle].act(observations)}


def describe_train_result(returned) -> dict:
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": f"returned {type_text(returned)}, not a tuple (reward_means, reward_bounds)"}
    try:
        return {"means": [float(v) for v in returned[0]], "bounds": [float(v) for v in returned[1]]}
    except (TypeError, ValueError):
        return {"error": "reward_means and reward_bounds must be sequences of numbers"}


OPERATIONS = (new_agent, train_round, act)
"""What train_in_rounds and grader_episodes ask the child to run."""
