"""What get_samples and filter_episodes returned, against what really happened: the comparisons alone.

The student's side is played here, in-process, on the grader's own
recorded env (no child process, no TensorFlow), so each comparison's
verdict and words are tested on exactly the data the checks see.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.checks.filter_episodes import compare_filter, filter_cases
from grader.checks.get_samples import compare_samples, describe_samples, describe_observation
from grader.recorded_env import RecordedEnv


class StudentSideEnv:
    """The env as a submission sees it (the child's ProxyEnv), answered by the grader's RecordedEnv."""

    def __init__(self, recorded: RecordedEnv):
        self.recorded = recorded

    def reset(self, seed=None):
        _kind, (observation, info) = self.recorded.handle("reset", [seed])
        return observation, info

    def step(self, action):
        _kind, reply = self.recorded.handle("step", [action])
        return reply


def get_samples(env, get_action, num_episodes, *, ignore_truncated=False, store_next=False, dedent=False,
                last_reward_only=False):
    """A student's get_samples: correct, or with one of the catalogue's mistakes."""
    rewards, episodes = [], []
    steps, total = [], 0.0
    for _ in range(num_episodes):
        observation, _info = env.reset()
        steps, total = [], 0.0
        while True:
            action = get_action(observation)
            following, reward, terminated, truncated, _info = env.step(action)
            steps.append((following if store_next else observation, action))
            total = float(reward) if last_reward_only else total + float(reward)
            observation = following
            if terminated or (truncated and not ignore_truncated) or len(steps) > 40:
                break
        if not dedent:
            rewards.append(total)
            episodes.append(steps)
    if dedent:
        rewards.append(total)
        episodes.append(steps)
    return rewards, episodes


def graded(num_episodes=4, limit=12, **mistake):
    recorded = RecordedEnv("CartPole-v0", seed=5, max_episode_steps=limit)
    rng = np.random.default_rng(0)
    asked = []

    def recording_get_action(observation):
        action = int(rng.integers(2))
        asked.append({"observation": describe_observation(observation), "action": action})
        return action

    returned = get_samples(StudentSideEnv(recorded), recording_get_action, num_episodes, **mistake)
    return compare_samples({"returned": describe_samples(returned), "asked": asked}, recorded, num_episodes)


def test_the_episodes_that_happened_match():
    assert graded() == []


@pytest.mark.parametrize("mistake, words", [
    ({"ignore_truncated": True}, "truncated is ignored"),
    ({"store_next": True}, "the next one"),
    ({"dedent": True}, "only the last episode is returned"),
    ({"last_reward_only": True}, "total reward 1, but the env paid"),
], ids=["truncated-ignored", "next-observation", "dedented-loop", "reward-not-summed"])
def test_each_mistake_is_named(mistake, words):
    problems = graded(**mistake)
    assert problems and words in problems[0], problems


def test_nothing_played_on_self_env_points_at_a_global_env():
    recorded = RecordedEnv("CartPole-v0", seed=5)
    problems = compare_samples({"returned": describe_samples(([], [])), "asked": []}, recorded, 2)
    assert "global env instead of self.env" in problems[0]


def test_old_gym_reset_is_named():
    recorded = RecordedEnv("CartPole-v0", seed=5)
    observation_and_info = StudentSideEnv(recorded).reset()
    asked = [{"observation": describe_observation(observation_and_info), "action": 0}]
    problems = compare_samples({"returned": describe_samples(([1.0], [[]])), "asked": asked}, recorded, 1)
    assert "observation, info = env.reset()" in problems[0]


def filtered(case, keep=lambda reward, bound: reward >= bound, bound_of=np.percentile, one_hot=False,
             modify=False):
    """What filter_elite reports for a student's filter_episodes on this case."""
    rewards, episodes, percentile = case["rewards"], case["episodes"], case["percentile"]
    bound = float(bound_of(rewards, percentile)) if bound_of is np.percentile else float(bound_of(rewards))
    kept = [steps for reward, steps in zip(rewards, episodes) if keep(reward, bound)]
    x_train = np.asarray([o for steps in kept for o, _a in steps], dtype=np.float64).reshape(-1, case["num_inputs"])
    labels = np.asarray([a for steps in kept for _o, a in steps], dtype=np.int64)
    y_train = np.eye(case["num_actions"])[labels] if one_hot else labels.astype(np.float64)
    return {"x_train": x_train, "y_train": y_train, "bound": bound, "bound_type": "float",
            "x_train_type": "ndarray", "y_train_type": "ndarray", "unchanged": not modify}


CASES = filter_cases(seed=11)


@pytest.mark.parametrize("case", CASES, ids=[case["name"][:30] for case in CASES])
def test_a_correct_filter_passes_every_case_with_either_label_format(case):
    assert compare_filter(filtered(case), case) is None
    assert compare_filter(filtered(case, one_hot=True), case) is None


@pytest.mark.parametrize("case_name, mistake, words", [
    ("ties", {"keep": lambda reward, bound: reward > bound}, "keep ties, reward >= reward_bound"),
    ("the lectorial's", {"bound_of": np.mean}, "That is the mean"),
    ("ties", {"keep": lambda reward, bound: True}, "every step of every episode"),
    ("ties", {"modify": True}, "were modified"),
], ids=["strictly-above", "mean-bound", "keeps-everything", "inputs-modified"])
def test_filter_mistakes_are_named(case_name, mistake, words):
    case = next(case for case in CASES if case["name"].startswith(case_name))
    problem = compare_filter(filtered(case, **mistake), case)
    assert problem is not None and words in problem, problem
