"""What get_samples and filter_episodes returned, against what really happened: the comparisons alone.

The student's side is played here, in-process, on the grader's own
recorded env (no child process, no TensorFlow), so each comparison's
verdict, message id and words are tested on exactly the data the checks
see. Each predicate is shown failing on the mistake it names and passing on
the correct submission.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.checks import filter_episodes, get_samples
from grader.checks.filter_episodes import compare_filter, filter_cases
from grader.checks.get_samples import compare_samples, describe_samples, sample_episodes
from grader.sandbox.recorded_env import RecordedEnv
from tests.unit.test_check_get_samples import InProcessChild, student

CALL = "get_samples(4)"


def played(mistake=None, num_episodes=4, limit=12, env_id="CartPole-v0", before=None):
    """What sample_episodes reports for a student's get_samples, and the env's record of it."""
    recorded = RecordedEnv(env_id, seed=5, max_episode_steps=limit)
    if before is not None:
        before(recorded)
    value = sample_episodes(InProcessChild(student(mistake), {0: recorded}), env_handle=0,
                            description=recorded.description(), num_episodes=num_episodes)
    return value, recorded


def compared(mistake=None, num_episodes=4, **keywords):
    value, recorded = played(mistake, num_episodes, **keywords)
    return compare_samples(value, recorded, num_episodes, CALL)


def test_the_episodes_that_happened_match():
    assert compared() == []
    assert compared(limit=None) == []  # long random CartPole episodes, ended by the pole
    assert compared(env_id="MountainCar-v0", limit=6) == []


SAMPLE_MISTAKES = [
    # (the student's mistake, the ids of what is said, words it must say)
    ("no_tuple", ["not-a-pair"], "returned NoneType: None, not a tuple (rewards, episodes)"),
    ("old_gym_reset", ["bad-observation", "reset-returns-a-pair"], "(observation, info)"),
    ("ignore_truncated", ["truncated-ignored"], "truncated is ignored"),
    ("never_stepped", ["never-stepped"], "self.env was reset 4 times but never stepped"),
    ("extra_episode", ["episode-count"], "the env was reset 5 times for 4 episodes."),
    ("dedented", ["returned-count", "only-the-last-episode"], "only the last episode is returned"),
    ("reward_too_many", ["returned-count"], "returned 5 rewards and 4 episodes for 4 episodes played."),
    ("one_step_short", ["step-count"], "episode 1 has"),
    ("text_observation", ["observation-not-an-array"], "the observation is str: 'observation', not an array."),
    ("float_action", ["action-not-an-int"], "episode 1, step 1: the action is a float"),
    ("store_next", ["wrong-observation", "next-observation"], "the next one"),
    ("zero_observation", ["wrong-observation"], "episode 1, step 1: observation [0.0, 0.0, 0.0, 0.0] but the env "
                                                "showed"),
    ("other_action", ["wrong-action"], "store the action you passed to env.step()"),
    ("last_reward_only", ["total-reward"], "total reward 1, but the env paid"),
    ("own_actions", ["actions-not-from-get-action"], "choose every action with self.get_action"),
]


@pytest.mark.parametrize("mistake, ids, words", SAMPLE_MISTAKES, ids=[row[0] for row in SAMPLE_MISTAKES])
def test_each_mistake_is_named_by_its_message(mistake, ids, words):
    problems = compared(mistake)
    assert [said.id for said in problems] == [f"get_samples.{name}" for name in ids]
    assert problems[0].text.startswith(CALL + ": ")
    assert words in " ".join(said.line for said in problems), problems


def test_a_bad_observation_that_is_no_tuple_gets_no_reset_hint():
    value, recorded = played()
    value["asked"][0]["observation"] = {"bad": "list: [0.0, 0.0, 0.0, 0.0]", "type": "list"}
    problems = compare_samples(value, recorded, 4, CALL)
    assert [said.id for said in problems] == ["get_samples.bad-observation"]


def test_a_step_past_the_end_of_an_episode_that_ended_by_the_pole():
    problems = compared("one_step_too_many", limit=None)
    assert [said.id for said in problems] == ["get_samples.steps-after-end"]
    assert problems[0].text == (f"{CALL}: env.step() was called 4 times after an episode had ended: end the "
                                "episode when step() returns terminated or truncated.")


def test_an_episode_cut_short_is_not_played_to_its_end():
    value, recorded = played(num_episodes=2, limit=None)
    recorded.handle("reset", [None])  # a reset with no step: the episode before it never ended
    problems = compare_samples(value, recorded, 2, CALL)
    assert [said.id for said in problems] == ["get_samples.unfinished-episode"]
    assert "episode 3 was not played to its end" in problems[0].text


def test_nothing_played_on_self_env_points_at_a_global_env():
    recorded = RecordedEnv("CartPole-v0", seed=5)
    asked = [{"observation": np.zeros(4, dtype=np.float32), "action": 0}]  # get_action asked, on another env
    problems = compare_samples({"returned": describe_samples(([], [])), "asked": asked}, recorded, 2, CALL)
    assert [said.id for said in problems] == ["get_samples.nothing-played"]
    assert "global env instead of self.env" in problems[0].text


def test_an_empty_stub_is_told_it_is_not_written_yet_not_asked_about_a_global_env():
    recorded = RecordedEnv("CartPole-v0", seed=5)
    problems = compare_samples({"returned": describe_samples(([], [])), "asked": []}, recorded, 2, CALL)
    assert [said.id for said in problems] == ["get_samples.nothing-at-all"]
    assert "returned no episodes without playing anything" in problems[0].text and "global" not in problems[0].text


def test_what_the_env_refused_is_said_even_when_the_student_went_on():
    value, recorded = played()
    recorded.handle("step", [5])
    problems = compare_samples(value, recorded, 4, CALL)
    assert [said.id for said in problems] == ["get_samples.env-recorded"]
    assert problems[0].text == f"{CALL}: the env recorded: env.step() got int 5; an action is one int in range(2)"


@pytest.mark.parametrize("returned, name, words", [
    (([None], []), "rewards-not-numbers", "rewards is list: [None], not a sequence of numbers"),
    (([1.0], [[(np.zeros(4),)]]), "step-not-a-pair", "a step of an episode is a tuple of 1 (ndarray), not an "
                                                     "(observation, action) pair"),
    (([1.0], 7), "episodes-not-lists", "episodes is not a list of lists of steps ('int' object is not iterable)"),
], ids=["rewards", "step", "episodes"])
def test_a_return_value_that_cannot_be_read_is_named(returned, name, words):
    value, recorded = played()
    problems = compare_samples({**value, "returned": describe_samples(returned)}, recorded, 4, CALL)
    assert [said.id for said in problems] == [f"get_samples.{name}"]
    assert problems[0].text == f"{CALL}: {words}"


@pytest.mark.parametrize("predicate", get_samples.PREDICATES, ids=lambda predicate: predicate.__name__)
def test_each_get_samples_predicate_holds_for_the_episodes_that_happened(predicate):
    value, recorded = played()
    sampled = get_samples.Sampled(CALL, 4, value["returned"], value["asked"], recorded, recorded.episodes())
    assert predicate(sampled) == []


# -- filter_episodes --------------------------------------------------------

def filtered(case, keep=lambda reward, bound: reward >= bound, bound_of=np.percentile, one_hot=False,
             modify=False, labels_of=None, x_of=None):
    """What filter_elite reports for a student's filter_episodes on this case."""
    rewards, episodes, percentile = case["rewards"], case["episodes"], case["percentile"]
    bound = float(bound_of(rewards, percentile)) if bound_of is np.percentile else float(bound_of(rewards))
    kept = [steps for reward, steps in zip(rewards, episodes) if keep(reward, bound)]
    x_train = np.asarray([o for steps in kept for o, _a in steps], dtype=np.float64).reshape(-1, case["num_inputs"])
    labels = np.asarray([a for steps in kept for _o, a in steps], dtype=np.int64)
    y_train = np.eye(case["num_actions"])[labels] if one_hot else labels.astype(np.float64)
    return {"x_train": x_of(x_train) if x_of else x_train, "y_train": labels_of(y_train) if labels_of else y_train,
            "bound": bound, "bound_type": "float", "x_train_type": "ndarray", "y_train_type": "ndarray",
            "unchanged": not modify}


CASES = filter_cases(seed=11)
LECTORIAL, TIES = CASES[0], CASES[1]
RANDOM_3_ACTIONS = CASES[4]


def test_the_cases_are_the_lectorials_ties_all_equal_and_random_ones():
    assert [case["name"][:20] for case in CASES[:3]] == ["the lectorial's exam", "ties at the bound: r",
                                                         "all episodes equal: "]
    assert (RANDOM_3_ACTIONS["num_inputs"], RANDOM_3_ACTIONS["num_actions"]) == (6, 3)


@pytest.mark.parametrize("case", CASES, ids=[case["name"][:30] for case in CASES])
def test_a_correct_filter_passes_every_case_with_either_label_format(case):
    assert compare_filter(filtered(case), case, "filter_episodes") == []
    assert compare_filter(filtered(case, one_hot=True), case, "filter_episodes") == []


@pytest.mark.parametrize("case, mistake, ids, words", [
    (TIES, {"keep": lambda reward, bound: reward > bound}, ["x-train-shape", "strictly-above"],
     "keep ties, reward >= reward_bound"),
    (LECTORIAL, {"bound_of": np.mean}, ["wrong-bound", "bound-is-the-mean"], "That is the mean"),
    (RANDOM_3_ACTIONS, {"bound_of": lambda rewards: np.percentile(rewards, 20)},
     ["wrong-bound", "bound-is-the-other-percentile"], "(100 - percentile)th percentile"),
    (LECTORIAL, {"bound_of": lambda rewards: 55.0}, ["wrong-bound"],
     "reward_bound is 55, expected np.percentile(rewards, 50) = 50."),
    (LECTORIAL, {"keep": lambda reward, bound: reward <= bound}, ["x-train-shape", "at-or-below"], "below the bound"),
    (TIES, {"keep": lambda reward, bound: True}, ["x-train-shape", "every-step"], "every step of every episode"),
    (TIES, {"x_of": lambda x: x[:1]}, ["x-train-shape"], "x_train has shape (1, 4), expected (10, 4): the 4 "
                                                         "episodes with reward >= 20 have 10 steps."),
    (TIES, {"x_of": lambda x: x[::-1]}, ["x-train-row"], "x_train row 0 is"),
    (TIES, {"labels_of": lambda y: 1 - y}, ["y-train-row"], "y_train row 0 means action"),
    (TIES, {"labels_of": lambda y: np.eye(2)[y.astype(int)] * 0.5}, ["not-one-hot"], "its rows are not one-hot"),
    (RANDOM_3_ACTIONS, {"labels_of": lambda y: np.eye(2)[np.minimum(y, 1).astype(int)]},
     ["y-train-shape", "two-classes"], "not a hard-coded 2"),
    (TIES, {"labels_of": lambda y: y[:, None]}, ["y-train-shape"], "expected (10,) integer labels or (10, 2) one-hot"),
    (TIES, {"modify": True}, ["inputs-modified"], "were modified"),
], ids=["strictly-above", "mean-bound", "other-percentile", "wrong-bound", "keeps-the-worst", "keeps-everything",
        "too-few-rows", "rows-reordered", "wrong-labels", "not-one-hot", "two-classes", "column-of-labels",
        "inputs-modified"])
def test_filter_mistakes_are_named_by_their_message(case, mistake, ids, words):
    problems = compare_filter(filtered(case, **mistake), case, "filter_episodes on x")
    assert [said.id for said in problems] == [f"filter_episodes.{name}" for name in ids]
    assert problems[0].text.startswith("filter_episodes on x: ")
    assert words in " ".join(said.line for said in problems), problems


@pytest.mark.parametrize("value, name, words", [
    ({"shape_error": "a tuple of 2 (ndarray, ndarray)", "unchanged": True}, "not-a-triple",
     "returned a tuple of 2 (ndarray, ndarray), expected a tuple (x_train, y_train, reward_bound)."),
    ({"bound": None, "bound_type": "str"}, "bound-not-a-number", "reward_bound is a str, expected a number (50)."),
    ({"x_train": None, "x_train_type": "list (setting an array element with a sequence.)"}, "not-arrays",
     "x_train is a list (setting an array element with a sequence.) and y_train a ndarray: expected arrays."),
], ids=["not-a-triple", "bound-not-a-number", "not-arrays"])
def test_a_return_value_of_the_wrong_kind_is_named(value, name, words):
    problems = compare_filter({**filtered(LECTORIAL), **value}, LECTORIAL, "f")
    assert [said.id for said in problems] == [f"filter_episodes.{name}"]
    assert problems[0].text == f"f: {words}"


@pytest.mark.parametrize("predicate", filter_episodes.PREDICATES, ids=lambda predicate: predicate.__name__)
@pytest.mark.parametrize("one_hot", [False, True], ids=["labels", "one-hot"])
def test_each_filter_predicate_holds_for_a_correct_filter(predicate, one_hot):
    bound = float(np.percentile(TIES["rewards"], TIES["percentile"]))
    expected = filter_episodes.elite(TIES["rewards"], TIES["episodes"], lambda reward: reward >= bound)
    checked = filter_episodes.Filtered("f", TIES, filtered(TIES, one_hot=one_hot), bound, *expected)
    assert predicate(checked) == []
