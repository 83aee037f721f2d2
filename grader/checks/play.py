"""``play``: returns the totals of the episodes that really happened, and leaves the model as it was."""

from __future__ import annotations

import math

import numpy as np

from grader.check import Check, Context, Result, call
from grader.sandbox.child import Child, ProxyEnv, operation, type_text
from grader.messages import Messages, Said
from grader.sandbox.recorded_env import RecordedEnv, add_env_problems
from kitcore.envs import ENV_ID

EPISODES = 3
"""Episodes play is asked for: each must have happened on self.env, to its end."""

MESSAGES = Messages(
    "play",
    not_a_list="{call} {returned}: return the list of the episodes' total rewards.",
    changed_model="{call} changed the model: play must not learn (no fit, no train, no new model).",
    env_recorded="{call}: the env recorded: {problem}",
    episode_count="{call} played {played} episodes on self.env (each to its end?), expected {expected}.",
    wrong_totals="{call} returned {rewards}, but the env's episodes paid {totals}.",
    not_get_action="{call} did not choose every action with self.get_action.",
)


def check_play(ctx: Context, result: Result) -> None:
    """play returns the totals of the episodes that really happened and leaves the model as it was."""
    recorded = RecordedEnv(ENV_ID, ctx.derived_seed("play"))
    what = f"play({EPISODES})"
    outcome = call(ctx, result, play_episodes, {"env_handle": 0, "description": recorded.description(),
                                                "num_episodes": EPISODES}, 60, what, "play", envs={0: recorded})
    if outcome is None:
        add_env_problems(result, recorded)
        return
    problem = play_problem(outcome.value, recorded, what)
    if problem is not None:
        result.fail(problem)
        return
    result.details.append(f"{what} returned {outcome.value['returned']['rewards']}, as the env recorded; model "
                          "unchanged")
    result.score = result.max_score


def play_problem(value: dict, recorded: RecordedEnv, what: str) -> Said | None:
    """The first way play fell short (None: it did not): what it returned, the model, the env's record."""
    returned = value["returned"]
    if "error" in returned:
        return MESSAGES.not_a_list(call=what, returned=returned["error"])
    if not value["model_unchanged"]:
        return MESSAGES.changed_model(call=what)
    if recorded.refused:
        return MESSAGES.env_recorded(call=what, problem=recorded.refused[0].text)
    played = recorded.episodes()
    if len(played) != EPISODES or not all(episode["terminated"] or episode["truncated"] for episode in played):
        return MESSAGES.episode_count(call=what, played=len(played), expected=EPISODES)
    totals = [float(sum(episode["rewards"])) for episode in played]
    rewards = returned["rewards"]
    if len(rewards) != EPISODES or not all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(rewards, totals)):
        return MESSAGES.wrong_totals(call=what, rewards=rewards, totals=totals)
    if value["get_action_calls"] != sum(len(episode["actions"]) for episode in played):
        return MESSAGES.not_get_action(call=what)
    return None


@operation
def play_episodes(child: Child, env_handle: int, description: dict, num_episodes: int) -> dict:
    """play on the grader's env, with a recording get_action and a model whose weights are compared after."""
    proxy = ProxyEnv(child.channel, env_handle, description)
    num_actions = int(description["n"])
    num_inputs = int(description["low"].shape[0])
    model = child.known_model(num_inputs, num_actions, np.log(np.full(num_actions, 1.0 / num_actions)),
                             logits_per_input=np.linspace(-1, 1, num_actions))
    agent = child.prepared_agent(num_inputs, num_actions, model, env=proxy)
    weights_before = [w.copy() for w in model.get_weights()]
    rng = np.random.default_rng(child.seed)
    asked = []

    def recording_get_action(observation):
        action = int(rng.integers(num_actions))
        asked.append(action)
        return action

    recording_get_action.__qualname__ = "Agent.get_action"  # what a wrong call's TypeError names
    agent.get_action = recording_get_action
    returned = agent.play(num_episodes)
    unchanged = agent.model is model and all(np.array_equal(a, b) for a, b in zip(weights_before, model.get_weights()))
    return {"returned": describe_rewards(returned), "model_unchanged": unchanged, "get_action_calls": len(asked)}


def describe_rewards(returned) -> dict:
    """The totals play returned, as floats, or what it returned instead."""
    if returned is None:
        return {"error": "returned None"}
    try:
        return {"rewards": [float(value) for value in returned]}
    except (TypeError, ValueError):
        return {"error": f"returned {type_text(returned)}, not a list of numbers"}


CHECK = Check("play", 5, "returns the totals of the episodes that happened, without learning", "play", check_play,
              operations=(play_episodes,), messages=MESSAGES)
