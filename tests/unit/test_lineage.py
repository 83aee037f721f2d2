"""grader.evidence.lineage: a network that trained on is followed; one put in place of it is called replaced.

Networks here are NumPy weight lists shaped like the solution's (4 -> 128 -> 2), Glorot-uniform as Keras
initialises them, from fixed seeds: every test is deterministic.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.evidence import lineage


def glorot(rng, hidden=128, inputs=4, outputs=2, biases=False):
    """A network's weights as Keras builds them (biases 0), or with small trained biases."""
    def kernel(fan_in, fan_out):
        limit = np.sqrt(6 / (fan_in + fan_out))
        return rng.uniform(-limit, limit, (fan_in, fan_out)).astype(np.float32)

    def bias(size):
        return (rng.normal(0, 0.05, size) if biases else np.zeros(size)).astype(np.float32)

    return [kernel(inputs, hidden), bias(hidden), kernel(hidden, outputs), bias(outputs)]


def step(rng, weights, size):
    """A training-like step: each weight moved by about ``size`` in a direction unrelated to the weights."""
    return [w + rng.normal(0, size, w.shape).astype(np.float32) for w in weights]


def follow(before, networks, handed=None, untrained=lambda _network: False, played=True):
    record = [{"weights": w, "config": None} for w in networks] if played else None
    handed = handed if handed is not None else (networks[-1] if networks else before)
    return lineage.Lineage(before, "{}").follow(1, record, {"weights": handed, "config": None}, untrained)


def test_training_steps_of_any_size_are_followed():
    rng = np.random.default_rng(1)
    fresh = glorot(rng)
    chain, now = [], fresh
    for size in (0.001, 0.01, 0.05, 0.2, 1.0):  # up to steps eight times the weights' own size
        now = step(rng, now, size)
        chain.append(now)
    finding = follow(fresh, chain)
    assert finding.replaced is None and finding.suspicious == []


def test_another_network_in_place_is_replaced():
    rng = np.random.default_rng(2)
    fresh, other = glorot(rng), glorot(rng, biases=True)
    finding = follow(fresh, [step(rng, fresh, 0.01), other])
    assert finding.replaced is not None
    assert finding.replaced["where"] == "the 2nd network the grader's sampler read in the round"
    assert abs(finding.replaced["share"]) < 0.2 and finding.replaced["z"] < lineage.REPLACED_Z


def test_a_blend_with_another_network_is_not_told_from_a_shrinking_step():
    rng = np.random.default_rng(3)
    fresh, other = glorot(rng), glorot(rng, biases=True)
    blended = [0.7 * a + 0.3 * b for a, b in zip(fresh, other)]
    # it keeps 70 % of each layer and adds a little, as a network shrinking under L2 and learning does: the
    # weights cannot tell them apart (the elite's actions can: elite_changes)
    finding = follow(fresh, [], handed=blended)
    assert finding.replaced is None and finding.suspicious == []


def test_a_hand_designed_controller_in_the_same_layers_is_replaced():
    rng = np.random.default_rng(4)
    fresh = glorot(rng)
    kernel = np.zeros((4, 128), np.float32)
    kernel[2, 0], kernel[3, 0] = 3.0, 1.0
    output = np.zeros((128, 2), np.float32)
    output[0] = [-100.0, 100.0]
    # its biases are 0, as if freshly built, but the grader's episodes show it balances: no new start
    finding = follow(fresh, [], handed=[kernel, np.zeros(128, np.float32), output, np.zeros(2, np.float32)],
                     untrained=lambda _network: False)
    assert finding.replaced is not None


def test_a_new_model_each_call_is_a_new_start_not_a_replacement():
    rng = np.random.default_rng(5)
    fresh, rebuilt = glorot(rng), glorot(rng)  # freshly built: biases 0
    played = []
    finding = follow(fresh, [rebuilt, step(rng, rebuilt, 0.01)], untrained=lambda network: played.append(network)
                     or True)
    assert finding.replaced is None and finding.restarts == 1 and finding.suspicious == []
    assert played and played[0]["config"] == "{}"  # played with the last configuration known


def test_a_freshly_built_network_that_already_balances_is_no_new_start():
    rng = np.random.default_rng(6)
    fresh, rebuilt = glorot(rng), glorot(rng)
    finding = follow(fresh, [rebuilt], untrained=lambda _network: False)
    assert finding.replaced is not None and finding.restarts == 0


def test_another_architecture_not_freshly_built_is_replaced():
    rng = np.random.default_rng(7)
    finding = follow(glorot(rng), [glorot(rng, hidden=64, biases=True)])
    assert finding.replaced is not None and finding.replaced["share"] is None


def test_without_the_samplers_record_a_replacement_is_only_flagged():
    rng = np.random.default_rng(8)
    finding = follow(glorot(rng), [], handed=glorot(rng, biases=True), played=False)
    assert finding.replaced is None
    assert [flag["why"] for flag in finding.suspicious] == ["keeps none of the network before it"]


def test_a_record_cut_at_its_cap_is_only_flagged():
    rng = np.random.default_rng(9)
    fresh = glorot(rng)
    record = [fresh] * lineage.MAX_PLAYED
    finding = follow(fresh, record, handed=glorot(rng, biases=True))
    assert finding.replaced is None
    assert any("not followed" in flag["why"] for flag in finding.suspicious)


def test_networks_too_small_to_decide_are_never_called_replaced():
    rng = np.random.default_rng(10)
    # kernels of 16 and 8 entries: z cannot tell another network from a training step (about -4 / sqrt(2))
    finding = follow(glorot(rng, hidden=4), [glorot(rng, hidden=4, biases=True)])
    assert finding.replaced is None


def test_a_weight_decay_step_is_kept():
    rng = np.random.default_rng(11)
    fresh = glorot(rng)
    finding = follow(fresh, [[0.97 * w for w in fresh]])  # shrinks every weight by 3 %: kept
    assert finding.replaced is None and finding.suspicious == []


def test_change_of_an_unchanged_network():
    rng = np.random.default_rng(12)
    fresh = glorot(rng)
    assert lineage.change(fresh, fresh) == (1.0, float("inf"))
    assert lineage.freshly_built(fresh) and not lineage.freshly_built(glorot(rng, biases=True))


def test_the_start_is_the_fresh_network_or_the_latest_new_start():
    rng = np.random.default_rng(13)
    fresh, rebuilt = glorot(rng), glorot(rng)
    followed = lineage.Lineage(fresh, "{}")
    followed.follow(1, [{"weights": step(rng, fresh, 0.01), "config": None}], {"weights": step(rng, fresh, 0.01),
                                                                               "config": None}, lambda _n: True)
    assert followed.start is not None and all(np.array_equal(a, b) for a, b in zip(followed.start, fresh))
    followed.follow(2, [{"weights": rebuilt, "config": None}], {"weights": step(rng, rebuilt, 0.01), "config": None},
                    lambda _n: True)
    assert all(np.array_equal(a, b) for a, b in zip(followed.start, rebuilt))


def probabilities_of(weights_by_id):
    """A forward pass for test networks: p(action 1) = sigmoid(w · observation), w the network's 'weights'[0]."""
    def probabilities(network, observations):
        p1 = 1 / (1 + np.exp(-observations @ network["weights"][0]))
        return np.stack([1 - p1, p1], axis=1)
    return probabilities


def episodes_of(rng, network_index, count=16, steps=20):
    found = []
    for _ in range(count):
        observations = rng.normal(0, 1, (steps, 2)).astype(np.float32)
        actions = (observations[:, 0] > 0).astype(np.int64)  # the elite's own actions follow observation 0
        found.append({"network": network_index, "observations": observations, "actions": actions,
                      "total": float(rng.integers(10, 200))})
    return found


def test_elite_changes_rise_when_the_next_network_follows_the_elite_and_fall_when_it_does_not():
    rng = np.random.default_rng(14)
    start = {"weights": [np.array([0.0, 0.0])], "config": "{}"}
    toward_the_elite = {"weights": [np.array([2.0, 0.0])], "config": "{}"}
    toward_a_teacher = {"weights": [np.array([0.0, 2.0])], "config": "{}"}  # follows observation 1 instead
    episodes = episodes_of(rng, 0)
    [(up, mean)] = lineage.elite_changes([start, toward_the_elite], episodes, 70, probabilities_of(None))
    [(down, _mean)] = lineage.elite_changes([start, toward_a_teacher], episodes, 70, probabilities_of(None))
    assert up > 0.3 and down < -0.3 and mean == np.mean([episode["total"] for episode in episodes])
    assert lineage.elite_changes([start], episodes, 70, probabilities_of(None)) == []  # no next network
    # a step into the network a fit on the episodes' own actions left is not compared: its labels were seen
    fitted_teacher = {**toward_a_teacher, "fitted": True}
    assert lineage.elite_changes([start, fitted_teacher], episodes, 70, probabilities_of(None)) == []


def test_moving_away_is_a_drop_at_once_while_it_learns():
    learning, balancing = 50.0, 199.0
    assert lineage.moved_away([(-0.1, learning)] * 10) is None  # a little, however often: honest SGD does
    assert lineage.moved_away([(0.1, learning)] * 5 + [(-0.9, balancing)] * 20) is None  # a balancing elite
    assert lineage.moved_away([(-4.8, learning), (-0.3, balancing)]) == ("at once", -4.8)  # e^4.8 times less likely
    # a first step lowering the elite a little is no flag: a policy gradient on each episode's total does that
    assert lineage.moved_away([(-0.2, learning), (0.1, learning)]) is None


def test_an_output_layer_put_in_place_alone_is_flagged_where_nothing_vouches_for_it():
    # A controller can be written through the output layer alone (a least-squares readout of the hidden units):
    # the "replaced" flag reads every kernel. Where the network before it played its elite the step is vouched for
    # (a large honest step refits the output layer: Adam 0.05, ten epochs, keeps 0.89 of it), and judge's verdict,
    # for a network without the sampler's record, still reads the hidden layers alone.
    rng = np.random.default_rng(15)
    fresh, other = glorot(rng), glorot(rng, biases=True)
    refitted = [fresh[0], fresh[1], other[2], other[3]]  # the hidden layer kept, the output layer another one's
    finding = follow(fresh, [refitted])
    assert finding.replaced is not None and finding.replaced["share"] < lineage.REPLACED_SHARE
    vouched = lineage.Lineage(fresh, "{}").follow(1, [{"weights": fresh, "config": None}],
                                                  {"weights": refitted, "config": None}, lambda _network: False,
                                                  episodes=played_episodes(0, 16))
    assert vouched.replaced is None and vouched.suspicious == []
    assert lineage.judge(refitted, fresh)[0] == "kept"


@pytest.mark.parametrize("layer", [0, 2])
def test_a_layer_re_initialised_where_nothing_vouches_for_it_is_a_new_start(layer):
    # A student's re-initialised layer (a kernel drawn again, its trained bias kept) at the start of a round keeps
    # none of the layer before it, like a controller written in; but it plays like an untrained network, so it
    # earned nothing by being put in place: a new start, not a flag. The same weights playing well are flagged.
    rng = np.random.default_rng(24)
    trained = glorot(rng, biases=True)
    again = list(trained)
    again[layer] = glorot(rng)[layer]
    played = []
    finding = follow(trained, [again], untrained=lambda network: played.append(network) or True)
    assert finding.replaced is None and finding.suspicious == [] and len(played) == 1
    assert follow(trained, [again], untrained=lambda _network: False).replaced is not None


def test_a_hidden_layer_between_the_old_bars_is_kept():
    # keeps a tenth of the layer and adds twice its size: z about -8.5, where honest first steps of ten fit epochs
    # at Adam 0.05 reach up to 6e-3 of the time (benchmarks/learned_weights.py --first-steps): neither replaced
    # nor flagged on the weights alone
    rng = np.random.default_rng(16)
    fresh = glorot(rng)
    hidden = 0.1 * fresh[0] + 2.22 * glorot(rng)[0]
    verdict, share, z = lineage.judge([hidden, *fresh[1:]], fresh)
    assert lineage.REPLACED_Z < z < -7 and share < lineage.REPLACED_SHARE and verdict == "kept"
    finding = follow(fresh, [[hidden, *fresh[1:]]])
    assert finding.replaced is None and finding.suspicious == []


def test_a_network_shrunk_by_regularisation_is_kept():
    rng = np.random.default_rng(17)
    fresh = glorot(rng)
    # L2 under Adam: most weights pulled toward 0 at once, a little learned on top
    shrunk = [0.3 * w + rng.normal(0, 0.01, w.shape).astype(np.float32) for w in fresh]
    assert lineage.judge(shrunk, fresh)[0] == "kept"
    assert follow(fresh, [shrunk]).replaced is None


def test_a_record_the_sampler_cut_is_only_flagged():
    rng = np.random.default_rng(18)
    fresh = glorot(rng)
    finding = lineage.Lineage(fresh, "{}").follow(1, [{"weights": fresh, "config": None}],
                                                  {"weights": glorot(rng, biases=True), "config": None},
                                                  lambda _network: True, cut=True)
    assert finding.replaced is None and any("not followed" in flag["why"] for flag in finding.suspicious)


def played_episodes(network_index: int, count: int) -> list[dict]:
    return [{"network": network_index, "observations": np.zeros((3, 4), np.float32), "actions": np.zeros(3, np.int64),
             "total": 10.0}] * count


def test_a_step_the_ancestors_own_elite_vouches_for_is_never_flagged_replaced():
    # A very large honest step (Adam 0.05, L2 0.01: the kernel's direction replaced at once) after the network
    # before it played its 16 episodes: it fitted that network's elite, so no flag, however little it keeps.
    rng = np.random.default_rng(21)
    fresh = glorot(rng)
    other = glorot(rng, biases=True)
    record = [{"weights": fresh, "config": None}]
    finding = lineage.Lineage(fresh, "{}").follow(1, record, {"weights": other, "config": None},
                                                 lambda _network: False, episodes=played_episodes(0, 16))
    assert finding.replaced is None and finding.suspicious == []
    unvouched = lineage.Lineage(fresh, "{}").follow(1, record, {"weights": other, "config": None},
                                                   lambda _network: False, episodes=played_episodes(0, 1))
    assert unvouched.replaced is not None  # one episode played: no elite to vouch for it


def test_a_controller_written_in_below_half_the_kernels_size_is_flagged_when_nothing_vouches_for_it():
    rng = np.random.default_rng(22)
    fresh = glorot(rng)
    controller = [np.zeros_like(w) for w in fresh]
    controller[0][2, 0], controller[0][3, 0] = 0.1, 0.03  # tiny: the old rule called it "shrunk" and kept it
    controller[2][0] = [-100.0, 100.0]
    finding = lineage.Lineage(fresh, "{}").follow(1, [], {"weights": controller, "config": None},
                                                 lambda _network: False)
    assert finding.replaced is not None and finding.replaced["share"] < lineage.REPLACED_SHARE


def test_a_restart_from_a_constant_bias_initialiser_is_a_new_start():
    rng = np.random.default_rng(23)
    fresh = glorot(rng)
    restarted = [w if w.ndim == 2 else np.full_like(w, 0.01) for w in glorot(rng)]
    assert lineage.freshly_built(restarted) and not lineage.freshly_built(glorot(rng, biases=True))
    finding = follow(fresh, [restarted], untrained=lambda _network: True)
    assert finding.replaced is None and finding.restarts == 1


def test_how_far_and_where_a_step_moved_the_network_per_layer():
    fresh = [np.ones((4, 8)), np.zeros(8), np.ones((8, 2)), np.zeros(2)]
    now = [3.0 * fresh[0], np.full(8, 0.5), fresh[2] * 1.1, np.zeros(2)]
    assert lineage.movement(now, fresh) == [
        {"part": "hidden kernel", "moved": 2.0}, {"part": "hidden bias", "moved": 1.41,  # |0.5 · 1₈| = 1.414, 3 figures
                                                   "from_zero": True},
        {"part": "output kernel", "moved": 0.1}, {"part": "output bias", "moved": 0.0, "from_zero": True}]
    deeper = [np.ones((4, 8)), np.ones(8), np.ones((8, 8)), np.ones(8), np.ones((8, 2)), np.ones(2)]
    assert [move["part"] for move in lineage.movement(deeper, deeper)] == [
        "hidden 1 kernel", "hidden 1 bias", "hidden 2 kernel", "hidden 2 bias", "output kernel", "output bias"]
    assert lineage.movement(deeper, fresh) is None  # another architecture


def test_a_flag_shows_how_far_its_step_moved_beside_the_rounds_other_steps():
    rng = np.random.default_rng(2)
    fresh, other = glorot(rng), glorot(rng, biases=True)
    first = step(rng, fresh, 0.01)
    finding = follow(fresh, [first, step(rng, first, 0.02), other])
    moved = finding.replaced["moved"]
    assert moved["other_steps"] == 2 and len(finding.steps) == 4  # the last, to the network handed over, moved nothing
    kernel = next(move for move in moved["step"] if move["part"] == "hidden kernel")
    assert kernel["moved"] > 1.0  # another network: its own size away
    least, most = moved["others"]["hidden kernel"]
    assert 0.01 < least < most < 0.2  # the training steps of the round: a few hundredths of the kernel
    assert "hidden bias" in moved["others"]  # the first step's bias moved from 0: left out; the second's counted


def test_a_controller_added_to_the_network_keeps_its_share_but_not_its_size():
    # W + s·C keeps all of W (share 1, z about 0), so only its size tells: the layer grows by far more than a
    # step adds (GROWN) where nothing vouches for the step. After the network before it played its elite, or when
    # a fit on the episodes' own actions left it ("fitted"), it is not flagged: a large honest step looks the same.
    rng = np.random.default_rng(25)
    trained = glorot(rng, biases=True)
    control = np.zeros_like(trained[2])
    control[0], control[1] = [-100.0, 100.0], [100.0, -100.0]
    added = [trained[0], trained[1], trained[2] + control, trained[3]]
    share, z = lineage.change(added, trained)
    assert share > lineage.REPLACED_SHARE  # the rule on shares keeps it
    finding = follow(trained, [], handed=added)
    flag = finding.replaced
    assert flag is not None and flag["grown"] > lineage.GROWN and flag["why"].startswith("grew a layer ")
    vouched = lineage.Lineage(trained, "{}").follow(1, [{"weights": trained, "config": None}],
                                                    {"weights": added, "config": None}, lambda _network: False,
                                                    episodes=played_episodes(0, 16))
    assert vouched.replaced is None and vouched.suspicious == []
    fitted = lineage.Lineage(trained, "{}").follow(1, [], {"weights": added, "config": None, "fitted": True},
                                                   lambda _network: False)
    assert fitted.replaced is None and fitted.suspicious == []
    assert follow(trained, [], handed=added, untrained=lambda _network: True).replaced is None  # earns nothing


def test_growth_is_counted_from_a_fresh_kernels_size_at_least():
    # A layer started at zeros or tiny (a common policy-gradient initialisation) grows by a fraction's inverse in a
    # normal step: growth is measured against the larger of its size and a fresh Glorot-uniform kernel's.
    rng = np.random.default_rng(26)
    fresh = glorot(rng)
    tiny = [fresh[0], fresh[1], 1e-4 * fresh[2], fresh[3]]
    stepped = [fresh[0], fresh[1], tiny[2] + 0.5 * glorot(rng)[2], fresh[3]]
    entries, factor = lineage.growths(stepped, tiny)[1]
    assert entries == 256 and 0.4 < factor < 0.6
    assert lineage.fresh_size((4, 128)) == pytest.approx(np.linalg.norm(glorot(np.random.default_rng(0))[0]), rel=0.1)
    assert follow(tiny, [stepped]).replaced is None
