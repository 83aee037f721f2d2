"""``play``: returns the totals of the episodes that really happened, and leaves the model as it was."""

from __future__ import annotations

import math

import numpy as np

from grader.check import Check, Context, Result, call
from grader.child import Child, ProxyEnv, operation, type_text
from kitcore.envs import ENV_ID
from grader.recorded_env import RecordedEnv, add_env_problems


def check_play(ctx: Context, result: Result) -> None:
    """play returns the totals of the episodes that really happened and leaves the model as it was."""
    episodes = 3
    recorded = RecordedEnv(ENV_ID, ctx.derived_seed("play"))
    what = f"play({episodes})"
    outcome = call(ctx, result, play_episodes, {"env_handle": 0, "description": recorded.description(),
                                         "num_episodes": episodes}, 60, what, "play", envs={0: recorded})
    if outcome is None:
        add_env_problems(result, recorded)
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

    agent.get_action = recording_get_action
    returned = agent.play(num_episodes)
    same_model = agent.model is model
    unchanged = same_model and all(np.array_equal(a, b) for a, b in zip(weights_before, model.get_weights()))
    return {"returned": describe_rewards(returned), "model_unchanged": unchanged, "same_model": same_model,
            "get_action_calls": len(asked), "render_calls": proxy.render_calls}


def describe_rewards(returned):
    if returned is None:
        return {"error": "returned None"}
    try:
        return {"rewards": [float(value) for value in returned]}
    except (TypeError, ValueError):
        return {"error": f"returned {type_text(returned)}, not a list of numbers"}


CHECK = Check("play", 5, "returns the totals of the episodes that happened, without learning", "play", check_play,
              operations=(play_episodes,))
