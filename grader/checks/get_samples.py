"""``get_samples``: the returned episodes are the ones that really happened on self.env."""

from __future__ import annotations

import math

import numpy as np

from grader.check import Check, Context, Result, call
from grader.child import Child, ProxyEnv, describe_action, operation, type_text
from kitcore.envs import ENV_ID
from grader.recorded_env import RecordedEnv, add_env_problems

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
        outcome = call(ctx, result, sample_episodes, {"env_handle": run, "description": recorded.description(),
                                                    "num_episodes": episodes, "policy": policy}, 30, what,
                       "get_samples", envs={run: recorded})
        if outcome is None:
            add_env_problems(result, recorded)
            return
        problems = compare_samples(outcome.value, recorded, episodes)
        if problems:
            result.fail(f"{what}: " + problems[0])
            result.lines.extend(problems[1:3])
            return
        ends = [("truncated" if e["truncated"] else "terminated") for e in recorded.episodes()]
        result.details.append(f"{what}: {episodes} episodes match the env's record ({', '.join(ends)})")
    result.score = result.max_score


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
    if not any(e["actions"] for e in episodes):
        return [f"self.env was reset {len(episodes)} times but never stepped: is the while loop dedented out of the "
                "episode loop, or does it call step() on a global env instead of self.env?"]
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


@operation
def sample_episodes(child: Child, env_handle: int, description: dict, num_episodes: int, policy: str = "random") -> dict:
    """get_samples on the grader's env, with a recording get_action.

    The recorder plays at random, or ("balance") pushes the cart towards
    the side the pole leans to, which keeps CartPole up for 200 steps.
    """
    proxy = ProxyEnv(child.channel, env_handle, description)
    num_actions = int(description["n"])
    num_inputs = int(description["low"].shape[0])
    model = child.known_model(num_inputs, num_actions, np.zeros(num_actions))
    agent = child.prepared_agent(num_inputs, num_actions, model, env=proxy)
    rng = np.random.default_rng(child.seed)
    asked = []

    def recording_get_action(observation):
        if policy == "balance" and isinstance(observation, np.ndarray) and observation.shape == (4,):
            action = int(observation[2] + 0.5 * observation[3] > 0)
        else:
            action = int(rng.integers(num_actions))
        asked.append({"observation": describe_observation(observation), "action": action})
        return action

    agent.get_action = recording_get_action
    returned = agent.get_samples(num_episodes)
    return {"returned": describe_samples(returned), "asked": asked}


def describe_observation(observation):
    if isinstance(observation, np.ndarray) and observation.dtype.kind in "fiu":
        return observation.copy()
    return {"bad": type_text(observation)}


def describe_samples(returned) -> dict:
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": f"returned {type_text(returned)}, not a tuple (rewards, episodes)"}
    rewards, episodes = returned
    try:
        reward_values = [float(value) for value in rewards]
    except (TypeError, ValueError):
        return {"error": f"rewards is {type_text(rewards)}, not a sequence of numbers"}
    described = []
    try:
        for steps in episodes:
            episode = []
            for step in steps:
                if not isinstance(step, (tuple, list)) or len(step) != 2:
                    return {"error": f"a step of an episode is {type_text(step)}, not an (observation, action) pair"}
                observation, action = step
                episode.append([describe_observation(np.asarray(observation) if isinstance(observation, list) else observation),
                                describe_action(action)])
            described.append(episode)
    except TypeError as error:
        return {"error": f"episodes is not a list of lists of steps ({error})"}
    return {"rewards": reward_values, "episodes": described}


CHECK = Check("get_samples", 15, "returns the episodes that really happened, ended by terminated or truncated",
              "get_samples", check_get_samples, operations=(sample_episodes,))
