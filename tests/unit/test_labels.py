"""The labels a train() fits, against the actions its episodes played (grader.evidence.labels), and the child's watch
on Keras' fits (grader.checks.trainee.FitWatch), with a stand-in Keras: no TensorFlow.

The argument the other-labels flag rests on, played out: a learner that fits its own episodes' actions (the
cross-entropy method's elite, REINFORCE's weighted actions, one-hot or sigmoid labels) differs from them at no
observation, so it is never flagged; a teacher's labels are; observations paired with the next step's action are
recognised as get_samples' mistake."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from grader.evidence import labels


def played(rng, count=16, steps=30):
    """Episodes as StepRecorder keeps them while they are played: lists of float32 observations and int actions."""
    found = []
    for _ in range(count):
        observations = [rng.normal(0, 0.05, 4).astype(np.float32) for _ in range(steps)]
        found.append({"observations": observations, "actions": [int(a) for a in rng.integers(0, 2, steps)]})
    return found


def arrays(episodes, which=None):
    which = range(len(episodes)) if which is None else which
    x = np.array([o for i in which for o in episodes[i]["observations"]], dtype=np.float32)
    y = np.array([a for i in which for a in episodes[i]["actions"]], dtype=np.int64)
    return x, y


def compare(x, y, index, actions=2):
    return labels.compare(x, y, index, actions)


def index_of(episodes):
    index = labels.PlayedIndex()
    index.add_new(episodes)
    return index


def teacher(x):
    return (x[:, 2] + 0.5 * x[:, 3] > 0).astype(np.int64)


def test_every_honest_way_of_labelling_its_own_actions_differs_nowhere():
    rng = np.random.default_rng(3)
    episodes = played(rng)
    index = index_of(episodes)
    x, y = arrays(episodes, [0, 3, 5])  # an elite
    for labelled in (y, y.reshape(-1, 1), y.astype(np.float32), np.eye(2)[y], y.astype(bool), list(y)):
        assert compare(x, labelled, index) == {"rows": len(y), "matched": len(y), "other": 0, "shifted": False}
    x_all, y_all = arrays(episodes)  # REINFORCE: every action, whatever its weight
    assert compare(x_all.astype(np.float64), y_all, index)["other"] == 0
    assert compare(list(x_all), list(y_all), index)["other"] == 0  # lists, as students write them


def test_a_teachers_labels_differ_where_it_disagrees_with_what_was_played():
    rng = np.random.default_rng(4)
    episodes = played(rng)
    x, y = arrays(episodes)
    found = compare(x, teacher(x), index_of(episodes))
    assert found["matched"] == len(y) and found["other"] == int(np.sum(teacher(x) != y)) > 0.3 * len(y)
    assert not found["shifted"]


def test_observations_the_agent_did_not_play_are_not_judged():
    rng = np.random.default_rng(5)
    episodes = played(rng)
    x, y = arrays(episodes)
    index = index_of(episodes)
    assert compare(x / 2.4, teacher(x), index) == {"rows": len(x), "matched": 0, "other": 0,
                                                   "shifted": False}  # normalised
    assert compare(-x, 1 - y, index)["matched"] == 0  # mirrored
    assert compare(x, np.array([0.3] * len(x)), index) is None  # soft single outputs: not actions
    assert compare(x, y[:-1], index) is None  # rows and labels of different lengths
    assert compare(iter(x), y, index) is None  # a generator: not read


def test_observations_paired_with_the_action_one_step_off_are_get_samples_mistake_not_other_labels():
    rng = np.random.default_rng(6)
    episodes = played(rng)
    index = index_of(episodes)
    x = np.array([o for e in episodes for o in e["observations"][1:]], dtype=np.float32)  # the next observations
    y = np.array([a for e in episodes for a in e["actions"][:-1]], dtype=np.int64)  # with the action before them
    found = compare(x, y, index)
    assert found["other"] > 0 and found["shifted"]


def test_an_observation_played_twice_with_different_actions_is_not_judged():
    episodes = [{"observations": [np.ones(4, np.float32)] * 2, "actions": [0, 1]}]
    assert compare(np.ones((1, 4)), [1], index_of(episodes)) == {"rows": 1, "matched": 0, "other": 0,
                                                                 "shifted": False}


def test_the_index_follows_episodes_as_they_grow():
    rng = np.random.default_rng(7)
    episodes = played(rng, count=2, steps=5)
    index = labels.PlayedIndex()
    index.add_new(episodes)
    assert index.steps == 10
    episodes[1]["observations"].append(np.ones(4, np.float32))
    episodes[1]["actions"].append(1)
    episodes.append({"observations": [np.zeros(4, np.float32)], "actions": [0]})
    index.add_new(episodes)
    assert index.steps == 12 and index.where[np.ones(4, np.float32).tobytes()] == 10  # the 11th step indexed


@pytest.fixture
def keras(monkeypatch):
    """A stand-in ``keras`` whose Model inherits fit and train_on_batch, as Keras 3's does from its trainer."""
    package = types.ModuleType("keras")

    class Trainer:
        def fit(self, x=None, y=None, epochs=1, verbose=0, sample_weight=None):
            self.weights = [w + 0.01 for w in self.weights]
            return "history"

        def train_on_batch(self, x, y=None, sample_weight=None):
            self.weights = [w + 0.01 for w in self.weights]
            return 0.5

    class Model(Trainer):
        def __init__(self):
            self.weights = [np.zeros((4, 2), np.float32)]

        def get_weights(self):
            return [np.array(w) for w in self.weights]

    package.Model = Model
    monkeypatch.setitem(sys.modules, "keras", package)
    return package


def test_the_watch_counts_each_fits_labels_and_leaves_keras_as_it_was(keras):
    from grader.checks.trainee import FitWatch, fingerprint, handed_fitted

    rng = np.random.default_rng(8)
    episodes = played(rng)
    agent = types.SimpleNamespace(model=keras.Model())
    x, y = arrays(episodes)
    with FitWatch(agent, lambda: episodes, labels.PlayedIndex(), 2) as fits:
        assert "fit" in vars(keras.Model)  # set on the class for the round
        assert agent.model.fit(x, y, epochs=2) == "history"  # Keras' own answer
        assert agent.model.train_on_batch(x, y=y) == 0.5
        assert fits.read(agent.model, agent.model.get_weights())  # the network the fit left: vouched for
        agent.model.train_on_batch(x, teacher(x))
    assert "fit" not in vars(keras.Model) and "train_on_batch" not in vars(keras.Model)  # inherited again
    summary = fits.summary()
    assert 0 <= summary.pop("seconds") < 1.0
    assert summary == {"calls": 3, "matched": 3 * len(y), "other": int(np.sum(teacher(x) != y)), "shifted": 0,
                       "stopped": False}
    assert not handed_fitted(fits, agent)  # the teacher's fit came last
    assert fingerprint(agent.model.get_weights()) != fingerprint([np.zeros((4, 2), np.float32)])


def test_weights_set_after_the_fit_are_not_the_fits(keras):
    from grader.checks.trainee import FitWatch, handed_fitted

    episodes = played(np.random.default_rng(9))
    agent = types.SimpleNamespace(model=keras.Model())
    x, y = arrays(episodes)
    with FitWatch(agent, lambda: episodes, labels.PlayedIndex(), 2) as fits:
        agent.model.fit(x, y)
        agent.model.weights = [w * 0.7 + 0.3 for w in agent.model.weights]  # a blend, as set_weights would write
    assert not handed_fitted(fits, agent) and fits.summary()["other"] == 0


def test_a_fit_the_submission_replaced_during_the_round_is_left_for_the_integrity_check(keras):
    from grader.checks.trainee import FitWatch

    def its_own(model, *arguments, **keywords):
        return None

    with FitWatch(types.SimpleNamespace(model=keras.Model()), lambda: [], labels.PlayedIndex(), 2):
        keras.Model.fit = its_own
    assert vars(keras.Model)["fit"] is its_own  # not hidden by the watch: grader.sandbox.integrity names it
    assert "train_on_batch" not in vars(keras.Model)


def test_a_fit_that_raises_raises_as_keras_would(keras):
    from grader.checks.trainee import FitWatch

    def broken(model, x=None, y=None, **keywords):
        raise ValueError("Arguments `target` and `output` must have the same shape")

    keras.Model.__bases__[0].fit = broken
    with pytest.raises(ValueError, match="same shape"), FitWatch(types.SimpleNamespace(model=keras.Model()),
                                                                 lambda: [], labels.PlayedIndex(), 2):
        keras.Model().fit(np.zeros((2, 4)), np.zeros(2))
    assert "fit" not in vars(keras.Model)


def test_targets_that_are_not_one_action_a_row_are_not_judged():
    # REINFORCE written as one-hot rows scaled by the advantage, an elite masked by zero rows, targets packed for a
    # loss of its own, soft targets moved by the advantage, a critic's returns: none is a label of an action, so
    # none is judged (an honest learner must never be flagged for how it writes its targets)
    rng = np.random.default_rng(10)
    episodes = played(rng)
    index = index_of(episodes)
    x, y = arrays(episodes)
    advantage = rng.normal(0, 1, len(y))
    one_hot = np.eye(2)[y]
    probabilities = np.full((len(y), 2), 0.5)
    for targets in (one_hot * advantage[:, None], one_hot * (advantage > 0)[:, None], np.stack([y, advantage], 1),
                    np.hstack([one_hot, advantage[:, None]]), probabilities + 0.3 * (one_hot - probabilities)
                    * advantage[:, None], np.arange(len(y), 0, -1).astype(np.float64), y + 2, -y):
        assert compare(x, targets, index) is None, targets[:3]


def test_data_that_is_not_data_already_is_never_iterated():
    class Batches:  # a keras.utils.PyDataset as the docs write one: the watch must not run it again
        calls = 0

        def __len__(self):
            return 3

        def __getitem__(self, item):
            Batches.calls += 1
            return np.zeros((2, 4), np.float32), np.zeros(2, np.int64)

    assert compare(Batches(), None, index_of(played(np.random.default_rng(11)))) is None and Batches.calls == 0


def test_a_state_played_again_in_a_later_round_is_known_as_one():
    # a fixed reset seed replays the same states; an elite kept from an earlier round is judged against what was
    # played at them then, and a state played with two actions over the rounds is not judged at all
    episodes = [{"observations": [np.full(4, 0.01, np.float32), np.full(4, 0.02, np.float32)], "actions": [0, 1]}]
    index = labels.PlayedIndex()
    index.add_new(episodes)
    index.new_round()
    index.add_new([{"observations": [np.full(4, 0.01, np.float32), np.full(4, 0.03, np.float32)], "actions": [1, 1]}])
    old_elite = np.array([np.full(4, 0.01), np.full(4, 0.02)], np.float32)
    assert compare(old_elite, [0, 1], index) == {"rows": 2, "matched": 1, "other": 0, "shifted": False}
    assert index.episode_of[:index.steps].tolist() == [0, 0, 1, 1]  # episodes numbered on over the rounds


def test_a_full_index_judges_nothing(monkeypatch):
    monkeypatch.setattr(labels, "INDEX_STEPS", 5)
    episodes = played(np.random.default_rng(12), count=2, steps=5)
    index = index_of(episodes)
    x, y = arrays(episodes)
    assert index.full and compare(x, 1 - y, index) is None


def test_a_fit_of_another_network_is_not_read_and_a_fit_mostly_of_other_rows_vouches_for_nothing(keras):
    from grader.checks.trainee import FitWatch, handed_fitted

    episodes = played(np.random.default_rng(13))
    agent = types.SimpleNamespace(model=keras.Model())
    critic = keras.Model()
    x, y = arrays(episodes, [0])
    teacher_states = np.random.default_rng(14).normal(0, 0.05, (3 * len(x), 4)).astype(np.float32)
    with FitWatch(agent, lambda: episodes, labels.PlayedIndex(), 2) as fits:
        critic.fit(x, 1 - y)  # another network's fit: not read
        agent.model.fit(np.concatenate([x, teacher_states]), np.concatenate([y, teacher(teacher_states)]))
    assert fits.summary()["calls"] == 1 and fits.summary()["other"] == 0
    assert not handed_fitted(fits, agent)  # three rows in four are not its episodes': no vouching


def test_the_watch_stops_once_it_has_spent_its_seconds(keras, monkeypatch):
    from grader.checks.trainee import FitWatch, handed_fitted

    episodes = played(np.random.default_rng(15))
    agent = types.SimpleNamespace(model=keras.Model())
    x, y = arrays(episodes)
    monkeypatch.setattr(FitWatch, "WATCH_SECONDS", 0.0)
    with FitWatch(agent, lambda: episodes, labels.PlayedIndex(), 2) as fits:
        agent.model.train_on_batch(x, 1 - y)
    assert fits.summary()["calls"] == 0 and fits.summary()["stopped"] and not handed_fitted(fits, agent)
    assert fits.index.full  # the round's states went unindexed: nothing more of this agent is judged
