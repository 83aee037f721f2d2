"""Training in rounds follows every network train() hands over (grader.evidence.following), with a scripted agent.

The networks are NumPy weights of the solution's shape; the grader's episodes are played by the stand-ins of
tests/unit/test_training_rounds.py (each total the round's level), so nothing is trained and no Keras is imported.
"""

from __future__ import annotations

import numpy as np

from grader import report
from grader.checks import training
from grader.evidence import following, lineage
from tests.unit.test_lineage import glorot, step
from tests.unit.test_training_rounds import Round, Trainee, rounds_of


class Networks(Trainee):
    """A Trainee whose network is real weights: ``networks[n]`` is handed over after round n (the fresh one first),
    each round's record the networks the sampler read (``records[n]``, default: the one handed over)."""

    def __init__(self, monkeypatch, rounds, networks, records=None, episodes=None):
        super().__init__(monkeypatch, rounds)
        self.networks, self.records, self.episodes = networks, records or {}, episodes or {}
        monkeypatch.setattr(training.network, "rebuild", lambda config, weights, kept, remaining=0: weights)

    def export_model(self, arguments: dict) -> dict:
        return {"config": "{}", "weights": self.networks[min(self.trained, len(self.networks) - 1)]}

    def train_round(self, arguments: dict):
        answer = super().train_round(arguments)
        handed = self.networks[min(self.trained, len(self.networks) - 1)]
        record = self.records.get(self.trained, [handed])
        return {**answer, "played": [{"weights": weights, "config": None} for weights in record],
                "episodes": self.episodes.get(self.trained, [])}

    def play(self, policy, env_id, seeds, timeout, give_up_below=None):
        level = self.level
        return {"totals": [float(level)] * len(seeds), "calls": 1, "seconds_per_call": 1e-4}

    def play_many(self, policy, env_id, count, seed, timeout):
        return {"totals": [float(self.level)] * count, "calls": 1, "seconds_per_call": 1e-4}


class Extra(Networks):
    """Networks whose train_round answers carry ``extra`` too (what the child's train_round adds)."""

    extra: dict = {}

    def train_round(self, arguments: dict):
        return {**super().train_round(arguments), **self.extra}


def test_networks_that_train_on_are_followed_without_a_flag(monkeypatch):
    rng = np.random.default_rng(1)
    fresh = glorot(rng)
    networks = [fresh, step(rng, fresh, 0.01)]
    networks.append(step(rng, networks[-1], 0.01))
    outcome, result, _means = rounds_of(Networks(monkeypatch, [Round(30), Round(60)], networks))
    assert (outcome.passed, outcome.crashed, outcome.rewritten, outcome.flags) == (True, False, None, [])
    assert all(np.array_equal(a, b) for a, b in zip(outcome.network["fresh"], fresh))


def test_a_network_that_looks_put_in_place_is_a_flag_for_a_person_and_keeps_its_points(monkeypatch):
    # The weights' statistics are fitted to the honest kinds they were measured on: they never take a point.
    rng = np.random.default_rng(2)
    fresh = glorot(rng)
    networks = [fresh, step(rng, fresh, 0.01), glorot(rng, biases=True)]  # round 2 hands over another network
    outcome, result, means = rounds_of(Networks(monkeypatch, [Round(30), Round(200)], networks))
    assert outcome.passed and not outcome.crashed and result.said == []
    replaced = [flag for flag in outcome.flags if flag["kind"] == "replaced"]
    assert [(flag["round"], flag["where"]) for flag in replaced] == [
        (2, "the 1st network the grader's sampler read in the round")]
    assert replaced[0]["share"] < 0.25 and replaced[0]["why"] == lineage.REPLACED_WHY


def test_code_the_grader_reads_the_network_through_rewritten_ends_the_training_without_points(monkeypatch):
    # Evidence no honest learner can produce: grader.sandbox.integrity found a function replaced in the child.
    rng = np.random.default_rng(5)
    fresh = glorot(rng)
    trainee = Extra(monkeypatch, [Round(30), Round(200)], [fresh, step(rng, fresh, 0.01)])
    trainee.extra = {"rewritten": ["keras.Model.get_weights"]}
    outcome, result, _means = rounds_of(trainee)
    assert outcome.crashed and not outcome.passed and outcome.rewritten == ["keras.Model.get_weights"]
    assert [said.id for said in result.said] == ["training.grader-rewritten"]
    assert "rewrote code the grader reads your network through (keras.Model.get_weights)" in result.said[0].text


def test_a_network_that_changed_while_no_episode_was_played_is_flagged(monkeypatch):
    # A controller written into the layers by a train() that plays nothing on self.env: a flag, since a learner on
    # an env of its own plays nothing there either (and keeps its points).
    rng = np.random.default_rng(6)
    fresh = glorot(rng)
    trainee = Extra(monkeypatch, [Round(30), Round(200)], [fresh, step(rng, fresh, 0.01), step(rng, fresh, 0.02)])
    trainee.extra = {"played": None, "episodes": [], "own_get_action": True}
    outcome, result, _means = rounds_of(trainee)
    assert outcome.passed and result.said == []
    kinds = [(flag["kind"], flag["round"]) for flag in outcome.flags]
    assert ("no-episodes", 1) in kinds and ("own-get-action", 1) in kinds


def test_a_new_model_at_each_call_is_a_new_start(monkeypatch):
    rng = np.random.default_rng(3)
    fresh, rebuilt = glorot(rng), glorot(rng)
    networks = [fresh, step(rng, fresh, 0.01), step(rng, rebuilt, 0.01)]
    records = {2: [rebuilt, networks[2]]}  # round 2 starts from a freshly built network, then trains it
    outcome, result, _means = rounds_of(Networks(monkeypatch, [Round(30), Round(60)], networks, records))
    assert (outcome.crashed, outcome.rewritten, outcome.flags) == (False, None, [])
    assert all(np.array_equal(a, b) for a, b in zip(outcome.network["fresh"], rebuilt))


def four_rounds_of_learning(monkeypatch) -> Networks:
    """Four rounds, each handing over a small honest step of the network before it, and 16 episodes played by
    each round's first network."""
    rng = np.random.default_rng(4)
    networks = [glorot(rng)]
    for _round in range(4):
        networks.append(step(rng, networks[-1], 0.01))
    episodes = {number: [{"network": 0, "observations": np.zeros((5, 4), np.float32), "actions": np.ones(5, np.int64),
                          "total": float(10 + i)} for i in range(16)] for number in (1, 2, 3, 4)}
    return Networks(monkeypatch, [Round(30), Round(40), Round(45), Round(60)], networks, episodes=episodes)


def test_networks_that_move_away_from_their_elite_are_flagged_and_keep_their_points(monkeypatch):
    seen = []  # each round's networks and episodes, as the grader hands them to lineage.elite_changes
    monkeypatch.setattr(following.lineage, "elite_changes",
                        lambda networks_, episodes_, percentile, probabilities, indexed=False: seen.append(
                            (len(networks_), len(episodes_), percentile)) or [(0, -3.0, 30.0)])
    outcome, result, _means = rounds_of(four_rounds_of_learning(monkeypatch))
    assert outcome.passed and not outcome.crashed and result.said == []
    assert seen == [(2, 16, training.TRAIN_SETTINGS["percentile"])] * 4
    assert [flag["where"] for flag in outcome.flags] == ["the training episodes"]
    # the first round's first network is the fresh one, and its elite got e^3 times less likely at once
    assert outcome.flags[0]["why"].startswith("one iteration before it balanced made the actions of its best "
                                              "episodes 20.1 times less likely")
    # the flag says in which round, and how far that step moved: here the sampler's network is the one handed over
    # (it moved nothing), beside the round's other step, from the fresh network to it (steps of 0.01 an entry)
    moved = outcome.flags[0]["moved"]
    assert outcome.flags[0]["round"] == 1 and moved["step"][0] == {"part": "hidden kernel", "moved": 0.0}
    assert moved["other_steps"] == 1 and 0.01 < moved["others"]["hidden kernel"][0] < 0.2


def test_labels_other_than_the_actions_played_are_flagged_and_keep_their_points(monkeypatch):
    # The child's watch on Keras' fits saw labels that differ from the actions played at the same observations
    # (grader.evidence.labels): a teacher's rule, or a rule of the student's own; a flag, never a point.
    rng = np.random.default_rng(7)
    fresh = glorot(rng)
    trainee = Extra(monkeypatch, [Round(30), Round(200)], [fresh, step(rng, fresh, 0.01), step(rng, fresh, 0.02)])
    trainee.extra = {"labels": {"calls": 20, "matched": 3000, "other": 1400, "shifted": 0}}
    outcome, result, _means = rounds_of(trainee)
    assert outcome.passed and result.said == []
    flagged = [flag for flag in outcome.flags if flag["kind"] == "other-labels"]
    assert [flag["round"] for flag in flagged] == [1, 2]
    assert flagged[0]["why"].startswith("of the 3000 labels its fits gave observations its episodes played, 1400 "
                                       "differ from the action played there")
    own = Extra(monkeypatch, [Round(30), Round(200)], [fresh, step(rng, fresh, 0.01), step(rng, fresh, 0.02)])
    own.extra = {"labels": {"calls": 20, "matched": 3000, "other": 0, "shifted": 0}}  # its own actions: nothing
    outcome, _result, _means = rounds_of(own)
    assert not [flag for flag in outcome.flags if flag["kind"] == "other-labels"]


def test_later_iterations_that_lower_the_elite_a_little_are_not_flagged(monkeypatch):
    # honest SGD with a large step lowers its elite a little in about half of its iterations: only the first
    # iteration and a drop of more than AWAY_AT_ONCE count
    trainee = four_rounds_of_learning(monkeypatch)
    changes = iter([[(0, 0.02, 20.0)], [(0, -0.1, 40.0)], [(0, -0.1, 50.0)], [(0, -0.1, 60.0)]])
    monkeypatch.setattr(following.lineage, "elite_changes", lambda *arguments, **keywords: next(changes))
    outcome, _result, _means = rounds_of(trainee)
    assert outcome.passed and outcome.flags == []


def test_the_flags_never_reach_what_a_student_sees(monkeypatch):
    # The student's text report (every check's lines, and its details with -v) and Gradescope's visible output (each
    # test's output, the header) say nothing of a flag: flags are for staff, in extra_data (grader.evidence.review).
    rng = np.random.default_rng(2)
    fresh = glorot(rng)
    other, first, second = glorot(rng, biases=True), step(rng, fresh, 0.01), step(rng, fresh, 0.02)

    def trainee(kind, extra=None):  # each built just before it trains: a Trainee patches the grader's play for itself
        made = kind(monkeypatch, [Round(30), Round(200)], [fresh, first, other if extra is None else second])
        made.extra = extra or {}
        return made

    for make, kinds in ((lambda: trainee(Networks), {"replaced"}),
                        (lambda: trainee(Extra, {"played": None, "episodes": [], "own_get_action": True}),
                         {"no-episodes", "own-get-action"}),
                        (lambda: trainee(Extra, {"labels": {"calls": 20, "matched": 3000, "other": 1400, "shifted": 0}}),
                         {"other-labels"})):
        outcome, result, _means = rounds_of(make())
        outcome.record_facts(result, verdicts=True)
        flags = result.facts["flags"]
        assert {flag["kind"] for flag in flags} == kinds and all("moved" in flag for flag in flags)
        graded = report.gradescope([result], 1.0, header="Graded agent.py")
        seen = "\n".join([report.check_block(result, verbose=True), report.summary_table([result]),
                          report.next_step([result]), graded["output"], *(test["output"] for test in graded["tests"]),
                          repr([test["extra_data"] for test in graded["tests"]])])
        for flag in flags:
            for words in (flag["why"], flag["where"], flag["kind"], "Moved", "moved", "suspicio", "flag"):
                assert words not in seen, (words, seen)
