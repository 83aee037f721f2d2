"""The picture of a student's training: iterations from the grader's own record, the sparklines, the PNG."""

from __future__ import annotations

from grader import plots
from grader.check import Result
from grader.checks.training import TRAIN_SETTINGS, per_iteration, training_shape

PNG = b"\x89PNG\r\n\x1a\n"


def test_each_iteration_is_its_episodes_mean_and_percentile_as_the_grader_recorded_them():
    size = TRAIN_SETTINGS["num_episodes"]
    returns = [10.0] * size + [float(i) for i in range(size)]
    (first, second) = per_iteration(returns, TRAIN_SETTINGS)
    assert first == (10.0, 10.0)
    assert second[0] == (size - 1) / 2 and 10.0 < second[1] < 11.0  # the 70th percentile of 0..15 is 10.5
    # a get_samples that plays another number of episodes: one point for the round, not made-up iterations
    assert len(per_iteration([5.0] * (size + 3), TRAIN_SETTINGS)) == 1
    assert per_iteration([], TRAIN_SETTINGS) == []


CURVE = {"iterations": [(20.0 + 30 * i, 30.0 + 30 * i) for i in range(5)] + [(150.0, 190.0)] * 5 + [(30.0, 40.0)],
         "checkups": [{"iteration": 5, "mean": 61.0, "passed": False}, {"iteration": 10, "mean": None, "passed": False},
                      {"iteration": 11, "mean": 200.0, "passed": True}],
         "top": 200.0, "final": 197.5, "final_episodes": 100, "bar": 195.0}


def test_the_report_line_has_a_sparkline_per_round():
    said = training_shape(CURVE)
    assert (said.id, said.kind) == ("training.shape", "note")
    assert said.line == ("Training, the mean reward of each iteration by round (▁ 0 to █ 200): ▁▃▄▅▆ ▇▇▇▇▇ ▂")
    # 20, 50, 80, 110, 140; five of 150; 30 (of 200, 8 levels)


def test_the_picture_is_drawn_only_when_solved_trained(tmp_path):
    solved = Result("solved", 25, facts={"curve": CURVE})
    assert plots.plot_training_of([Result("init", 10), solved], str(tmp_path / "a.png"), "a") == str(tmp_path / "a.png")
    assert (tmp_path / "a.png").read_bytes()[:8] == PNG
    assert plots.plot_training_of([Result("init", 10)], str(tmp_path / "b.png"), "b") is None
    assert not (tmp_path / "b.png").exists()
    plots.plot_totals(str(tmp_path / "totals.png"), [1, 0, 0, 0, 0, 1, 0, 0, 0, 2], list(range(0, 101, 10)), 100,
                      "totals")
    assert (tmp_path / "totals.png").read_bytes()[:8] == PNG
