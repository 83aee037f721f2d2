"""``get_samples``: the returned episodes are the ones that really happened on self.env."""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from grader.check import Check, Context, Result, call
from grader.sandbox.child import Child, ProxyEnv, describe_action, operation, type_text
from grader.messages import Messages, Said, hint, rounded
from grader.sandbox.recorded_env import RecordedEnv, add_env_problems
from kitcore.envs import ENV_ID

SAMPLE_RUNS = [
    # (env id, time limit, episodes, policy). A short limit makes truncation
    # common; the balancing policy plays full 200-step episodes, so a loop
    # cut at 100 steps shows.
    (ENV_ID, 12, 5, "random"),
    ("MountainCar-v0", 6, 3, "random"),
    (ENV_ID, None, 2, "balance"),
]

MESSAGES = Messages(
    "get_samples",
    # what came back is not (rewards, episodes): named in the child (describe_samples), said here
    not_a_pair="{call}: returned {type}, not a tuple (rewards, episodes)",
    rewards_not_numbers="{call}: rewards is {type}, not a sequence of numbers",
    step_not_a_pair="{call}: a step of an episode is {type}, not an (observation, action) pair",
    episodes_not_lists="{call}: episodes is not a list of lists of steps ({error})",
    bad_observation="{call}: get_action was called with {type}, not an observation array.",
    reset_returns_a_pair=hint("gymnasium's env.reset() returns (observation, info): write observation, info = "
                              "env.reset()."),
    env_recorded="{call}: the env recorded: {problem}",
    nothing_played="{call}: nothing was played on self.env (no reset, no step): does get_samples use a global env "
                   "instead of self.env?",
    nothing_at_all="{call}: returned {returned} without playing anything (no reset, no step, no get_action call): "
                   "not written yet? Play the episodes on self.env, each action from self.get_action (play() shows "
                   "the loop).",
    truncated_ignored="{call}: env.step() was called {count} times after an episode had ended: truncated is "
                      "ignored: end the episode when terminated or truncated.",
    steps_after_end="{call}: env.step() was called {count} times after an episode had ended: end the episode when "
                    "step() returns terminated or truncated.",
    never_stepped="{call}: self.env was reset {resets} times but never stepped: is the while loop dedented out of "
                  "the episode loop, or does it call step() on a global env instead of self.env?",
    unfinished_episode="{call}: episode {episode} was not played to its end (no terminated or truncated before the "
                       "next reset): play every episode to its end (not range(100): CartPole-v0 episodes last up to "
                       "200 steps).",
    episode_count="{call}: the env was reset {resets} times for {num_episodes} episodes.",
    returned_count="{call}: returned {rewards} rewards and {episodes} episodes for {num_episodes} episodes played.",
    only_the_last_episode=hint("only the last episode is returned: is the append (or the while loop) dedented out "
                               "of the episode loop?"),
    step_count="{call}: episode {episode} has {returned} steps, but the env played {played}.",
    observation_not_an_array="{call}: episode {episode}, step {step}: the observation is {type}, not an array.",
    action_not_an_int="{call}: episode {episode}, step {step}: the action is {type}, not an int.",
    wrong_observation="{call}: episode {episode}, step {step}: observation {returned} but the env showed {shown}.",
    next_observation=hint("It is the observation returned by that step (the next one): store the observation the "
                          "action was chosen for."),
    wrong_action="{call}: episode {episode}, step {step}: action {returned}, but the env received {received}: store "
                 "the action you passed to env.step().",
    total_reward="{call}: episode {episode}: total reward {returned:g}, but the env paid {paid:g} over its {steps} "
                 "steps.",
    actions_not_from_get_action="{call}: the actions played are not the ones get_action returned: choose every "
                                "action with self.get_action.",
)
TOLERANCE = 1e-6
"""How far a returned observation or total reward may be from the env's (float32 round trips)."""
SAID_AT_MOST = 3
"""Lines of a failing comparison the report shows: the problem and its hints."""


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
        problems = compare_samples(outcome.value, recorded, episodes, what)
        if problems:
            result.fail(*problems[:SAID_AT_MOST])
            return
        ends = [("truncated" if e["truncated"] else "terminated") for e in recorded.episodes()]
        result.details.append(f"{what}: {episodes} episodes match the env's record ({', '.join(ends)})")
    result.score = result.max_score


@dataclasses.dataclass
class Sampled:
    """One call of get_samples: what it returned, what it asked get_action, and what the env recorded."""

    call: str
    num_episodes: int
    returned: dict
    """describe_samples of the return value: rewards and episodes, or the name of why they cannot be read."""
    asked: list[dict]
    """Every get_action call: the observation it was given (described) and the action it answered."""
    recorded: RecordedEnv
    episodes: list[dict]
    """The env's record cut into episodes (RecordedEnv.episodes)."""


def compare_samples(value: dict, recorded: RecordedEnv, num_episodes: int, what: str) -> list[Said]:
    """What differs between what get_samples returned and what the env recorded: the first problem, with its hint.

    Each predicate proves one property, in an order where every one may
    rely on those before it (a readable return value, real observations, a
    finished record of the right length). Empty when every property holds.
    """
    sampled = Sampled(what, num_episodes, value["returned"], value["asked"], recorded, recorded.episodes())
    for predicate in PREDICATES:
        problems = predicate(sampled)
        if problems:
            return problems
    return []


def readable_return(sampled: Sampled) -> list[Said]:
    """What get_samples returned reads as (rewards, episodes) of (observation, action) steps."""
    error = sampled.returned.get("error")
    if error is None:
        return []
    return [getattr(MESSAGES, error["message"])(call=sampled.call, **error["values"])]


def bad_observations(sampled: Sampled) -> list[Said]:
    """get_action was only ever given observation arrays."""
    bad = [asked["observation"] for asked in sampled.asked if isinstance(asked["observation"], dict)]
    if not bad:
        return []
    said = [MESSAGES.bad_observation(call=sampled.call, type=bad[0]["bad"])]
    if bad[0]["type"] == "tuple":  # what the old gym's reset() returned, (observation, info), kept whole
        said.append(MESSAGES.reset_returns_a_pair())
    return said


def env_refusals(sampled: Sampled) -> list[Said]:
    """The env refused nothing (an invalid action, a step before reset)."""
    if not sampled.recorded.refused:
        return []
    return [MESSAGES.env_recorded(call=sampled.call, problem=sampled.recorded.refused[0].text)]


def played_on_self_env(sampled: Sampled) -> list[Said]:
    """self.env was reset at least once: the episodes were not played on another env (where get_action was asked
    or episodes came back, that is the question; where nothing at all happened, the method is not written yet)."""
    if sampled.episodes:
        return []
    if not sampled.asked and not sampled.returned.get("episodes"):
        shown = "no episodes" if not sampled.returned.get("rewards") else "rewards but no episodes"
        return [MESSAGES.nothing_at_all(call=sampled.call, returned=shown)]
    return [MESSAGES.nothing_played(call=sampled.call)]


def steps_after_end(sampled: Sampled) -> list[Said]:
    """No step was taken after terminated or truncated: every episode ended when the env said so."""
    count = sum(episode["steps_after_end"] for episode in sampled.episodes)
    if not count:
        return []
    # an episode cut by the time limit before the overrun: truncated was not read
    message = MESSAGES.truncated_ignored if any(e["truncated"] for e in sampled.episodes) else MESSAGES.steps_after_end
    return [message(call=sampled.call, count=count)]


def never_stepped(sampled: Sampled) -> list[Said]:
    """self.env was stepped, not only reset."""
    if any(episode["actions"] for episode in sampled.episodes):
        return []
    return [MESSAGES.never_stepped(call=sampled.call, resets=len(sampled.episodes))]


def unfinished_episode(sampled: Sampled) -> list[Said]:
    """Every episode was played until terminated or truncated, before the next reset."""
    unfinished = [index for index, episode in enumerate(sampled.episodes)
                  if not (episode["terminated"] or episode["truncated"])]
    if not unfinished:
        return []
    return [MESSAGES.unfinished_episode(call=sampled.call, episode=unfinished[0] + 1)]


def episode_count(sampled: Sampled) -> list[Said]:
    """The env was reset once per episode asked for."""
    if len(sampled.episodes) == sampled.num_episodes:
        return []
    return [MESSAGES.episode_count(call=sampled.call, resets=len(sampled.episodes), num_episodes=sampled.num_episodes)]


def returned_count(sampled: Sampled) -> list[Said]:
    """One total reward and one list of steps came back for each episode played."""
    rewards, steps = len(sampled.returned["rewards"]), len(sampled.returned["episodes"])
    if rewards == steps == sampled.num_episodes:
        return []
    said = [MESSAGES.returned_count(call=sampled.call, rewards=rewards, episodes=steps,
                                    num_episodes=sampled.num_episodes)]
    if rewards == 1 or steps == 1:  # appended once, after the episode loop
        said.append(MESSAGES.only_the_last_episode())
    return said


def episode_matches(sampled: Sampled) -> list[Said]:
    """Each returned episode is the env's: its length, every (observation, action) pair, its total reward."""
    returned = zip(sampled.episodes, sampled.returned["episodes"], sampled.returned["rewards"])
    for number, (episode, steps, reward) in enumerate(returned, start=1):
        played = len(episode["actions"])
        if len(steps) != played:
            return [MESSAGES.step_count(call=sampled.call, episode=number, returned=len(steps), played=played)]
        for step_number, (observation, action) in enumerate(steps, start=1):
            problems = step_matches(sampled.call, episode, number, step_number, observation, action)
            if problems:
                return problems
        paid = float(sum(episode["rewards"]))
        if not math.isclose(reward, paid, abs_tol=TOLERANCE):
            return [MESSAGES.total_reward(call=sampled.call, episode=number, returned=reward, paid=paid, steps=played)]
    return []


def step_matches(what: str, episode: dict, number: int, step_number: int, observation, action) -> list[Said]:
    """One returned step is the env's: the observation the action was chosen for, and the action it received."""
    where = {"call": what, "episode": number, "step": step_number}
    if isinstance(observation, dict):
        return [MESSAGES.observation_not_an_array(**where, type=observation["bad"])]
    if isinstance(action, dict):
        return [MESSAGES.action_not_an_int(**where, type=action["bad"])]
    shown = episode["observations"][step_number - 1]
    if not same_observation(observation, shown):
        said = [MESSAGES.wrong_observation(**where, returned=rounded(observation, 4),
                                           shown=rounded(shown, 4))]
        if same_observation(observation, episode["observations"][step_number]):
            said.append(MESSAGES.next_observation())
        return said
    received = episode["actions"][step_number - 1]
    if action != received:
        return [MESSAGES.wrong_action(**where, returned=action, received=received)]
    return []


def same_observation(observation: np.ndarray, shown: np.ndarray) -> bool:
    return observation.shape == shown.shape and bool(np.allclose(observation, shown, atol=TOLERANCE))


def actions_from_get_action(sampled: Sampled) -> list[Said]:
    """The actions played are the ones get_action answered, in order: every action was chosen by get_action."""
    answered = [asked["action"] for asked in sampled.asked]
    played = [action for episode in sampled.episodes for action in episode["actions"]]
    return [] if answered == played else [MESSAGES.actions_not_from_get_action(call=sampled.call)]


PREDICATES: tuple[Callable[[Sampled], list[Said]], ...] = (
    readable_return, bad_observations, env_refusals, played_on_self_env, steps_after_end, never_stepped,
    unfinished_episode, episode_count, returned_count, episode_matches, actions_from_get_action)
"""The properties compare_samples proves, in order: the first that fails is reported."""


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

    recording_get_action.__qualname__ = "Agent.get_action"  # what a wrong call's TypeError names
    agent.get_action = recording_get_action
    returned = agent.get_samples(num_episodes)
    return {"returned": describe_samples(returned), "asked": asked}


def describe_observation(observation):
    """An observation as data: a copy of the array when it is one, else what it was."""
    if isinstance(observation, np.ndarray) and observation.dtype.kind in "fiu":
        return observation.copy()
    return {"bad": type_text(observation), "type": type(observation).__name__}


def unreadable(message: str, **values) -> dict:
    """Why get_samples' return value cannot be read: the name of its message (not_a_pair...) and its values."""
    return {"error": {"message": message, "values": values}}


def describe_samples(returned) -> dict:
    """get_samples' (rewards, episodes) as data, or why it cannot be read as such."""
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return unreadable("not_a_pair", type=type_text(returned))
    rewards, episodes = returned
    try:
        reward_values = [float(value) for value in rewards]
    except (TypeError, ValueError):
        return unreadable("rewards_not_numbers", type=type_text(rewards))
    described = []
    try:
        for steps in episodes:
            episode = []
            for step in steps:
                if not isinstance(step, (tuple, list)) or len(step) != 2:
                    return unreadable("step_not_a_pair", type=type_text(step))
                observation, action = step
                episode.append([describe_observation(np.asarray(observation) if isinstance(observation, list)
                                                     else observation), describe_action(action)])
            described.append(episode)
    except TypeError as error:
        return unreadable("episodes_not_lists", error=str(error))
    return {"rewards": reward_values, "episodes": described}


CHECK = Check("get_samples", 15, "returns the episodes that really happened, ended by terminated or truncated",
              "get_samples", check_get_samples, operations=(sample_episodes,), messages=MESSAGES)
