"""What the class built: the design read from what the grader recorded, and the class's designs grouped, drawn and
said, on fake results (no grading, no TensorFlow)."""

from __future__ import annotations

import io
import json

import pytest

from grader import registry
from grader.check import Result
from grader.evidence.design import design_of, network_design, steps_per_iteration
from grader.hosting import batch, class_report, designs

ADAM = {"module": "keras.optimizers", "class_name": "Adam", "config": {"name": "adam", "learning_rate": 0.009999999776}}


def keras_config(units: list[int], rate=0.01, loss="categorical_crossentropy", optimizer=None) -> str:
    """A model.to_json() as Keras 3 writes it: an InputLayer, Dense layers, the compile config."""
    layers = [{"class_name": "InputLayer", "config": {"batch_shape": [None, 4]}}]
    layers += [{"class_name": "Dense", "config": {"units": u, "activation": "relu"}} for u in units]
    layers += [{"class_name": "Dense", "config": {"units": 2, "activation": "softmax"}}]
    compiled = {"optimizer": optimizer or {**ADAM, "config": {**ADAM["config"], "learning_rate": rate}}, "loss": loss}
    return json.dumps({"class_name": "Sequential", "config": {"layers": layers}, "compile_config": compiled})


def curve(solved_after: int | None, units=(32,), rate=0.01, steps_per=3, rounds=4) -> dict:
    """The solved check's curve: rounds of 5 iterations, a check-up after each, passing after ``solved_after``
    iterations (None: never), the optimizer counting ``steps_per`` steps an iteration."""
    count = rounds if solved_after is None else solved_after // 5
    checkups = [{"iteration": 5 * (n + 1), "mean": 100.0 + n, "passed": solved_after == 5 * (n + 1)}
                for n in range(count)]
    return {"iterations": [(50.0, 60.0)] * (5 * count), "top": 200.0, "checkups": checkups,
            "rounds": [{"iteration": 5 * (n + 1), "agent": 1, "seconds": 2.5 * (n + 1),
                        "optimizer_steps": steps_per * 5 * (n + 1)} for n in range(count)],
            "network_config": keras_config(list(units), rate), "final": 198.4, "final_half": 1.2,
            "final_episodes": 100, "bar": 195.0}


def results_with(found: dict) -> list:
    return [Result("train", 10, score=10), Result("solved", 25, score=25, facts={"curve": found})]


def test_the_design_is_read_from_the_networks_configuration_and_the_training_the_grader_ran():
    design = design_of(results_with(curve(15, units=(64, 32), rate=0.005, steps_per=6)))
    assert design["layers"] == [{"kind": "Dense", "units": 64, "activation": "relu"},
                                {"kind": "Dense", "units": 32, "activation": "relu"},
                                {"kind": "Dense", "units": 2, "activation": "softmax"}]
    assert design["hidden_units"] == 96 and design["optimizer"] == "Adam" and design["learning_rate"] == 0.005
    assert design["loss"] == "categorical_crossentropy" and design["steps_per_iteration"] == 6
    assert (design["iterations_to_solve"], design["seconds_to_solve"]) == (15, 7.5)
    assert design["evaluation"] == {"mean": 198.4, "half": 1.2, "episodes": 100}
    # float32's 0.009999999776 is the 0.01 the student wrote
    assert network_design(keras_config([8]))["learning_rate"] == 0.01


def test_what_was_not_recorded_reads_as_nothing_and_never_raises():
    bare = {"iterations": [(20.0, 30.0)], "checkups": [{"iteration": 1, "mean": 40.0, "passed": False}]}
    design = design_of(results_with(bare))
    assert design["optimizer"] is None and design["layers"] is None and design["steps_per_iteration"] is None
    assert design["iterations_to_solve"] is None and design["best_checkup"] == 40.0 and "evaluation" not in design
    assert design_of([Result("solved", 25, facts={"curve": "not a curve"})]) == {}
    assert design_of(None) == {} and design_of([Result("init", 5)]) == {}
    assert network_design("{not json")["loss"] is None
    schedule = network_design(keras_config([8], rate={"class_name": "ExponentialDecay", "config": {}}))
    assert schedule["learning_rate"] is None and schedule["schedule"] == "ExponentialDecay"
    table = "\n".join(designs.table(designs.labelled([{"name": "a", "total": 3, "max": 100, "design": design}])))
    assert "not read" in table and "no check-up passed in 1 iterations (best 40)" in table


def test_gradient_steps_per_iteration_start_again_with_a_fresh_agent_and_an_unmoved_counter_is_not_read():
    rounds = [{"iteration": 5, "agent": 1, "optimizer_steps": 10}, {"iteration": 10, "agent": 1, "optimizer_steps": 20},
              {"iteration": 15, "agent": 2, "optimizer_steps": 40}]  # the fresh agent: 40 steps in its 5 iterations
    assert steps_per_iteration(rounds) == pytest.approx(2.0)  # median of 2, 2, 8
    assert steps_per_iteration([{"iteration": 5, "agent": 1, "optimizer_steps": 0}]) is None  # its own optimizer
    assert steps_per_iteration([{"iteration": 5, "agent": 1, "optimizer_steps": None}]) is None


def class_rows(specs: list[tuple[str, int | None, int, float]]) -> list[dict]:
    """Batch rows of (name, iterations to solve, hidden units, learning rate)."""
    return [{"name": name, "total": 100.0 if solved else 80.0, "max": 100.0,
             "design": design_of(results_with(curve(solved, units=(units,), rate=rate)))}
            for name, solved, units, rate in specs]


CLASS = [("alice", 10, 128, 0.01), ("bob", 15, 64, 0.01), ("carol", 20, 64, 0.001), ("dave", 30, 16, 0.001),
         ("erin", None, 8, 0.001), ("frank", 25, 16, 0.01)]


def test_the_sentences_are_the_class_own_numbers_grouped_at_its_median():
    said = designs.sentences(designs.labelled(class_rows(CLASS)))
    # hidden units 8, 16, 16, 64, 64, 128: split at 64; 64 or more: 10, 15, 20 (median 15); fewer: 30, 25, none
    assert said[0] == ("The 3 submissions with 64 or more hidden units needed a median of 15 iterations; the 3 with "
                       "fewer, a median of 27.5 iterations (2 of 3 passed a check-up).")
    assert said[1] == ("The 3 submissions with a learning rate of 0.01 or more needed a median of 15 iterations; the 3 "
                       "with a lower one, a median of 25 iterations (2 of 3 passed a check-up).")
    # one other class, other numbers: the sentence follows the data
    other = designs.sentences(designs.labelled(class_rows([("a", 40, 8, 0.01), ("b", 5, 256, 0.01)])))
    assert other[0] == ("The 1 submission with 256 or more hidden units needed a median of 5 iterations; the 1 with "
                        "fewer, a median of 40 iterations.")
    assert other[1] == "All 2 submissions share one value of learning rate, 0.01: a median of 22.5 iterations."


def test_the_section_is_anonymous_in_a_stable_order_unless_names_are_asked_for(tmp_path):
    rows = class_rows(CLASS)
    lines, picture = designs.section(rows, str(tmp_path / "class.md"))
    text = "\n".join(lines)
    assert not any(name in text for name, *_rest in CLASS)
    assert text.index("| submission 1 | Dense 128 relu") < text.index("| submission 2 | Dense 64 relu")
    assert "| submission 6 | Dense 8 relu, Dense 2 softmax | Adam, learning rate 0.001 |" in text  # erin, unsolved last
    assert "![Iterations to solve against the design](class-designs.png)" in text
    with open(picture, "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"
    again, _picture = designs.section(list(reversed(rows)), str(tmp_path / "again.md"))
    assert [line for line in again if line.startswith("| submission")] == [
        line for line in lines if line.startswith("| submission")]
    named, _picture = designs.section(rows, str(tmp_path / "named.md"), names=True)
    assert any(line.startswith("| alice | Dense 128 relu") for line in named)


def test_a_batch_records_each_design_and_the_report_shows_what_the_class_built_also_when_resumed(tmp_path,
                                                                                                monkeypatch):
    folder = tmp_path / "class"
    folder.mkdir()
    for name, *_rest in CLASS[:3]:
        (folder / f"{name}.py").write_text("class Agent:\n    pass\n", encoding="utf-8")
    by_name = {name: spec for name, *spec in [(s[0], s) for s in CLASS]}

    def grade(path, checks, *arguments, **keywords):
        _name, solved, units, rate = by_name[path.rsplit("/", 1)[-1][:-3]][0]
        results = [Result(check.id, check.points, score=check.points) for check in checks]
        next(r for r in results if r.id == "solved").facts["curve"] = curve(solved, units=(units,), rate=rate)
        return results, 0.5

    monkeypatch.setattr(batch.engine, "grade", grade)
    report = tmp_path / "report.md"
    for resume in (False, True):
        out = io.StringIO()
        batch.grade_batch([str(folder)], registry.CHECKS, 1, 10.0, 1, None, str(tmp_path / "json"), resume, out,
                          str(report), extras=class_report.Extras(leaderboard=True))
        text = report.read_text(encoding="utf-8")
        assert "## What the class built" in text and "| submission 1 | Dense 128 relu, Dense 2 softmax | Adam, " \
                                                      "learning rate 0.01 |" in text
        assert "| submission 3 | your 20 iterations to solve: 3rd fastest of 3 submissions" in text
        assert (tmp_path / "report-designs.png").is_file() and "report-designs.png" in out.getvalue()
    saved = json.loads((tmp_path / "json" / "bob.json").read_text(encoding="utf-8"))
    assert saved["extra_data"]["design"]["hidden_units"] == 64
    assert saved["leaderboard"][0] == {"name": "Iterations to solve", "value": 15, "order": "asc"}
    values = json.loads((tmp_path / "report-leaderboard.json").read_text(encoding="utf-8"))
    assert values["iterations_to_solve"] == [10, 15, 20] and "alice" not in json.dumps(values)


def test_the_histogram_of_totals_counts_whole_submissions(monkeypatch):
    """Its y axis once counted in 0.2 steps for a small class: a submission is never a fraction."""
    import contextlib

    from matplotlib.figure import Figure

    from grader import plots

    drawn = {}

    @contextlib.contextmanager
    def kept(_path, width, height, **grid):
        figure = Figure(figsize=(width, height))
        drawn["axes"] = figure.subplots(**grid)
        yield figure, drawn["axes"]

    monkeypatch.setattr(plots, "picture", kept)
    plots._plot_totals(io.BytesIO(), [1, 0, 2, 0, 0, 0, 0, 0, 0, 1], [10.0 * i for i in range(11)], 100, "t")
    ticks = drawn["axes"].get_yticks()
    assert len(ticks) > 1 and all(float(tick).is_integer() for tick in ticks)
