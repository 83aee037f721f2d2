"""Training a submission's agent in rounds, and its get_action playing the grader's episodes.

What the ``train`` and ``solved`` checks share: a fresh ``Agent`` kept in the
child between operations, rounds of its own ``train()``, and the grader's
episodes. While it trains, the agent's actions are drawn by the grader's own
sampler from the agent's network (``GraderSampler``), so the network itself
plays the episodes it learns from, whatever get_action does (it has its own
check). Every counted episode (before any training, the check-ups, the final
evaluation) is played in the grader's process by the network rebuilt there
from its configuration and weights (``grader.network``), where no student
code runs.
"""

from __future__ import annotations

import itertools
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from grader import network
from grader.check import Context, Result, call
from grader.child import Child, operation, type_text
from kitcore.envs import ENV_ID, make_env
from kitcore.policy import policy_of, sample_actions
from kitcore.sparkline import sparkline

TRAIN_SETTINGS = {"percentile": 70, "num_iterations": 5, "num_episodes": 16}
"""One round: train(percentile=70, num_iterations=5, num_episodes=16)."""
TRAINING_NEEDS = ("generate_model", "get_samples", "filter_episodes")
"""What train() is made of, in the template's order (get_action is the grader's own while it trains): when one
fails its own check, fix it first."""
STALL_ROUNDS = 10
"""Rounds in a row whose training episodes average no better than the best round before: solved stops there."""
FRESH_EPISODES = 10
"""The grader's episodes a fresh agent plays before its first train(), to see that it starts untrained."""
FRESH_BAR = 150.0
"""Above this mean over FRESH_EPISODES, a fresh agent already balances: it did not learn that by training.
``python benchmarks/fresh_networks.py`` measures untrained networks (the README has its table)."""
UNTRAINED_MEAN = 22
"""About what a fresh network averages (benchmarks/fresh_networks.py: 22.2-24.7 by size; random actions 22.4)."""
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


Checkup = Callable[[int, float], "tuple[bool, str, float | None] | None"]
"""After training round N, within a timeout, plays the grader's episodes: (passed, a line for the progress,
the mean of the episodes it played, or None when it gave up before one ended), or None when the network
could not play them (the reason is in the result)."""


def per_iteration(returns: list[float], settings: dict) -> list[tuple[float, float]]:
    """(mean, reward bound) of each iteration of a round, from the returns the grader's env recorded.

    A round of train() plays num_episodes per iteration: split that way, the
    grader computes each iteration's mean and bound (the percentile) itself,
    whatever train() returns. Returns that do not split evenly (get_samples
    plays another number of episodes: its own check says so) make one point.
    """
    size = settings["num_episodes"]
    if not returns:
        return []
    chunks = [returns[i:i + size] for i in range(0, len(returns), size)] if len(returns) % size == 0 else [returns]
    return [(float(np.mean(chunk)), float(np.percentile(chunk, settings["percentile"]))) for chunk in chunks]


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
    fresh_mean, ended = fresh_measurement(ctx, result, handle, purpose, label)
    if ended is not None:
        return ended
    start = time.monotonic()
    iterations = 0
    played_rounds = 0
    return_problem = None
    passed = cut = False
    best_mean, stalled = float("-inf"), 0
    # What the grader saw of the training, for the report's sparklines and --plot (grader.plots).
    curve: dict = {"iterations": [], "checkups": [], "top": float(gym.spec(ENV_ID).max_episode_steps)}
    for round_number in itertools.count(1) if rounds is None else range(1, rounds + 1):
        remaining = time_limit - (time.monotonic() - start)
        if remaining <= 1:
            break
        what = "train(percentile={percentile}, num_iterations={num_iterations}, num_episodes={num_episodes})".format(
            **TRAIN_SETTINGS)
        # The time limit decides whether a round starts; a started round may
        # run over it by a grace period, so the training so far is not lost,
        # but never into the time the grade keeps for the evaluation.
        grace = max(60.0, 0.25 * time_limit)
        before_reserve = ctx.remaining() - EVALUATION_RESERVE
        cut_off = before_reserve <= remaining + grace
        lines_before = len(result.lines)
        outcome = call(ctx, result, train_round, {"handle": handle, **TRAIN_SETTINGS},
                       max(1.0, min(remaining + grace, before_reserve)), what, "train")
        if outcome is None:
            if cut_off and any("did not finish within" in line for line in result.lines[lines_before:]):
                del result.lines[lines_before:]  # the grade's time limit, not the round's own, cut it off
                if played_rounds:
                    result.lines.append(f"Round {round_number} of train() was stopped at the grade's time limit; "
                                        "the network as it was after the round before is evaluated.")
                    cut = True
                    break
                result.fail(f"{what} did not finish within the time left before the grade's time limit (120 s, "
                            "plus the training budget with solved, or train's 150 s without it): an endless loop, "
                            "or the checks above took that time.")
            return {"crashed": True}
        played_rounds += 1
        problem = check_train_return(outcome.value["returned"], TRAIN_SETTINGS)
        return_problem = return_problem or problem
        if "means" in outcome.value["returned"]:
            iterations += len(outcome.value["returned"]["means"])
        returns = outcome.value["episode_returns"]
        round_mean = float(np.mean(returns)) if returns else 0.0
        points = per_iteration(returns, TRAIN_SETTINGS)
        curve["iterations"] += points
        checked = checkup(round_number, max(60.0, time_limit - (time.monotonic() - start)))
        if checked is None:
            return {"crashed": True}
        passed, line, checkup_mean = checked
        curve["checkups"].append({"iteration": len(curve["iterations"]), "mean": checkup_mean, "passed": passed})
        shape = sparkline([mean for mean, _bound in points], curve["top"]) or "-"
        ctx.progress(f"  {label} round {round_number}: {trained_for(iterations, played_rounds, return_problem)}, "
                     f"{time.monotonic() - start:5.1f} s; training {shape} (its {len(returns)} episodes average "
                     f"{round_mean:.1f}); {line}")
        if passed:
            break
        if returns:  # a train() that played none on self.env tells nothing of a stall (get_samples says more)
            stalled = 0 if round_mean > best_mean else stalled + 1
            best_mean = max(best_mean, round_mean)
        if rounds is None and stalled >= STALL_ROUNDS:
            break
    return {"crashed": False, "passed": passed, "seconds": time.monotonic() - start, "return_problem": return_problem,
            "fresh_mean": fresh_mean, "cut": cut, "curve": curve,
            "trained_for": trained_for(iterations, played_rounds, return_problem),
            "stalled": not passed and stalled >= STALL_ROUNDS and rounds is None, "best_mean": best_mean}


def training_shape(curve: dict) -> str:
    """One line of a report: the mean reward of every training iteration, a sparkline per round (a plateau
    shows at once)."""
    rounds, start = [], 0
    for checkup in curve["checkups"]:
        rounds.append(sparkline([mean for mean, _bound in curve["iterations"][start:checkup["iteration"]]],
                                curve["top"]))
        start = checkup["iteration"]
    return (f"Training, the mean reward of each iteration by round (▁ 0 to █ {curve['top']:g}): "
            + " ".join(shape for shape in rounds if shape))


def fresh_measurement(ctx: Context, result: Result, handle: int, purpose: str,
                      label: str) -> tuple[float | None, dict | None]:
    """The fresh agent's network plays FRESH_EPISODES of the grader's episodes before any training.

    (its mean, None) when it plays like an untrained network; else (its mean
    or None, the outcome that ends the check): a network that already
    balances did not learn it by training.
    """
    seeds = [ctx.derived_seed(f"{purpose}:fresh:{i}") for i in range(FRESH_EPISODES)]
    evaluation = grader_episodes(ctx, result, handle, seeds, 60.0, "the grader's episodes before any training",
                                 method="train")
    if evaluation is None:
        return None, {"crashed": True}
    mean = float(np.mean(evaluation["totals"]))
    ctx.progress(f"  {label}: before any training, the network averages {mean:.1f} over the grader's "
                 f"{FRESH_EPISODES} episodes")
    if mean <= FRESH_BAR:
        return mean, None
    result.fail(f"before any training your agent averaged {mean:.1f} over the grader's {FRESH_EPISODES} episodes; "
                f"an untrained network averages about {UNTRAINED_MEAN:g}, and none of the 500,000 fresh networks the "
                f"grader was tested with passed {FRESH_BAR:g}. Points are for what train() learns, so there are none "
                "here.")
    result.fail("Likely causes: generate_model starts from hand-set or loaded weights, or __init__ already "
                "trains the network. Build it from Keras' own initialisation and let train() do the learning.")
    return mean, {"crashed": True, "balances_untrained": mean}


def fresh_detail(mean: float) -> str:
    """The line of a train or solved report that says what the network scored before any training."""
    return f"before any training the network averaged {mean:.1f} over the grader's {FRESH_EPISODES} episodes"


def trained_for(iterations: int, rounds: int, return_problem: str | None) -> str:
    """How much training was done: the iterations train() reported, or the rounds when it reported none."""
    if return_problem is None or iterations:
        return f"{iterations} iterations"
    return f"{rounds} round{'s' if rounds != 1 else ''} of train(num_iterations={TRAIN_SETTINGS['num_iterations']})"


EVALUATION_RESERVE = 30.0
"""Seconds kept free before the grade's deadline for the evaluation after the last round."""


def grader_episodes(ctx: Context, result: Result, handle: int, seeds: list[int], timeout: float, during: str,
                    give_up_below: float | None = None, reuse_last: bool = False,
                    method: str | None = None) -> dict | None:
    """The agent's network plays the grader's episodes, rebuilt in the grader's process (grader.network).

    The child sends only the network's configuration and weights; no student
    code runs while the episodes are played. None (and the reason in result)
    when the network cannot be read or rebuilt. ``reuse_last``: play the
    network as it was read last (the child is gone, cut off by the grade's
    time limit in the middle of a round). ``ctx.networks`` keeps the rebuilt
    models ("rebuilt", by configuration), the last network read of each
    handle (("last", handle)) and the slowest step measured ("seconds_per_call").
    """
    if reuse_last:
        exported = ctx.networks[("last", handle)]  # read by the check-up after the round before
    else:
        outcome = call(ctx, result, export_model, {"handle": handle}, 60,
                       f"reading self.model (its configuration and weights) to play {during}", method)
        if outcome is None:
            return None
        exported = ctx.networks[("last", handle)] = outcome.value
    try:
        policy = network.rebuild(exported["config"], exported["weights"], ctx.networks.setdefault("rebuilt", {}))
    except network.NetworkRefused as refusal:
        result.fail(f"The grader plays {during} with self.model rebuilt in its own process, from its configuration "
                    f"and weights, so that no code of yours runs while they are counted; it could not rebuild "
                    f"self.model: {refusal}.")
        return None
    evaluation = network.play(policy, ENV_ID, seeds, min(timeout, ctx.remaining()), give_up_below)
    if "error" in evaluation:
        result.fail(f"playing {during} with self.model: {evaluation['error']}")
        return None
    ctx.networks["seconds_per_call"] = max(ctx.networks.get("seconds_per_call", 0.0),
                                           evaluation.get("seconds_per_call", 0.0))
    return evaluation


def evaluation_timeout(ctx: Context) -> float:
    """Seconds for episodes played together, from the network's slowest measured step: 60 s plus ten times that
    for each step of the longest episode the env allows (its time limit)."""
    max_steps = gym.spec(ENV_ID).max_episode_steps
    return 60.0 + 10.0 * max_steps * ctx.networks.get("seconds_per_call", 0.01)


class GraderSampler:
    """The grader's get_action for train and solved: an action drawn from ``agent.model``'s probabilities.

    It stands in for the agent's own get_action (which has its own check)
    while train() runs, so that the network itself plays the episodes it
    learns from, whatever get_action does, and at the cost of a NumPy
    forward pass for a network of Dense layers (kitcore.policy). A model that is not a Keras model cannot be sampled:
    the contract says it is one, and get_action never stands in for it.
    """

    def __init__(self, agent, rng: np.random.Generator):
        self.agent = agent
        self.rng = rng
        self.kept: tuple | None = None
        """(model, optimizer steps, policy): the weights read at that step of the optimizer."""

    def probabilities(self, observations) -> np.ndarray:
        """The agent's network on these observations, with the weights of the optimizer's current step."""
        import keras

        model = getattr(self.agent, "model", None)
        if not isinstance(model, keras.Model):
            raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader draws the "
                                 "actions of train and solved from self.model's probabilities")
        # Reading the weights costs ~0.12 ms, ten times the forward pass. Within train() they change when the
        # optimizer steps, so they are kept until its step count moves or the model is swapped.
        optimizer = getattr(model, "optimizer", None)
        steps = int(optimizer.iterations.numpy()) if optimizer is not None else None
        if steps is None or self.kept is None or self.kept[:2] != (model, steps):
            self.kept = (model, steps, policy_of(model))
        return self.kept[2](np.asarray(observations, dtype=np.float32).reshape(len(observations), -1))

    def __call__(self, observation):
        return int(sample_actions(self.probabilities([observation]), self.rng)[0])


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
def export_model(child: Child, handle: int) -> dict:
    """The agent's network as data: its Keras configuration (JSON) and its weights, for the grader to rebuild."""
    import keras

    model = getattr(child.agents[handle], "model", None)
    if not isinstance(model, keras.Model):
        raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader plays its "
                             "episodes with self.model")
    return {"config": model.to_json(), "weights": [np.asarray(weight) for weight in model.get_weights()]}


def describe_train_result(returned) -> dict:
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": f"returned {type_text(returned)}, not a tuple (reward_means, reward_bounds)"}
    try:
        return {"means": [float(v) for v in returned[0]], "bounds": [float(v) for v in returned[1]]}
    except (TypeError, ValueError):
        return {"error": "reward_means and reward_bounds must be sequences of numbers"}


OPERATIONS = (new_agent, train_round, export_model)
"""What train_in_rounds and grader_episodes ask the child to run."""
