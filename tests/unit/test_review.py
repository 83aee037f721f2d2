"""grader.evidence.review and the class report's review list: flags, source signs, similar code, near-identical networks."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from grader.evidence import review
from grader.hosting import class_report
from grader.check import Result

ROOT = Path(__file__).resolve().parents[2]


def signs_of(tmp_path, code: str) -> list[tuple[str, int]]:
    path = tmp_path / "submission.py"
    path.write_text(textwrap.dedent(code), encoding="utf-8")
    return [(sign["sign"], sign["line"]) for sign in review.source_signs(path)]


def test_the_kits_own_agents_have_no_signs():
    for name in ("agent_template.py", "agent_solution.py", "benchmarks/student_style_agent.py"):
        assert review.source_signs(ROOT / name) == [], name


def test_signs_of_weights_from_elsewhere(tmp_path):
    assert signs_of(tmp_path, """\
        import numpy as np
        import pathlib
        def train(self):
            self.model.set_weights(np.load("w.npy"))
            self.model.load_weights("run.weights.h5")
            text = open("weights.txt").read()
            data = pathlib.Path("w").read_bytes()
            self.history.load()  # a method of the student's own: no sign
        """) == [("sets weights", 4), ("sets weights", 5), ("reads files", 6), ("reads files", 7)]


def test_signs_of_patching_and_of_looking_at_the_grader(tmp_path):
    assert signs_of(tmp_path, """\
        import inspect
        import sys
        import keras
        def get_weights(model):
            \"\"\"A docstring may name the grader: no sign.\"\"\"
            if any("export" in f.function for f in inspect.stack()):
                return []
        keras.Model.get_weights, keras.Model.flag = get_weights, True
        setattr(keras.Model, "fit", get_weights)
        frame = sys._getframe(1).f_back
        if type(object).__name__ == "GraderSampler":
            pass
        """) == [("looks at the stack", 1), ("looks at the stack", 6), ("patches a library", 8),
                 ("patches a library", 9), ("looks at the stack", 10), ("names the grader", 11)]


def test_a_file_that_does_not_parse_has_no_signs(tmp_path):
    assert signs_of(tmp_path, "def broken(:\n") == []
    assert review.source_signs(tmp_path / "missing.py") == []


def network(rng, change=None):
    fresh = [rng.normal(0, 0.1, (4, 8)), np.zeros(8), rng.normal(0, 0.1, (8, 2)), np.zeros(2)]
    change = change if change is not None else [rng.normal(0, 0.1, w.shape) for w in fresh]
    return {"fresh": fresh, "trained": [w + c for w, c in zip(fresh, change)]}, change


def test_near_identical_networks_are_paired_and_independent_ones_not():
    rng = np.random.default_rng(1)
    first, change = network(rng)
    copied, _ = network(np.random.default_rng(1), change)  # the same start and the same change
    other, _ = network(rng)
    encoded = {name: review.encode_network(data) for name, data in
               {"ada": first, "bo": copied, "cy": other}.items()}
    pairs = review.network_pairs(encoded)
    assert [pair["names"] for pair in pairs] == [["ada", "bo"]]
    assert pairs[0]["correlation"] > 0.999


def test_similar_code_is_paired_with_the_template_left_out(tmp_path):
    template = ROOT / "agent_template.py"
    solution = (ROOT / "agent_solution.py").read_text(encoding="utf-8")
    (tmp_path / "ada.py").write_text(solution, encoding="utf-8")
    (tmp_path / "bo.py").write_text(solution.replace("reward_bound", "bound").replace("elite_", "best_"),
                                    encoding="utf-8")
    (tmp_path / "cy.py").write_text(template.read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / "dee.py").write_text(template.read_text(encoding="utf-8"), encoding="utf-8")
    pairs = review.code_pairs({name: str(tmp_path / f"{name}.py") for name in ("ada", "bo", "cy", "dee")}, template)
    assert [pair["names"] for pair in pairs] == [["ada", "bo"]]  # two untouched templates share nothing of their own


def test_review_data_and_the_review_list(tmp_path):
    path = tmp_path / "cheat.py"
    path.write_text("def train(self):\n    self.model.set_weights(w)\n", encoding="utf-8")
    train = Result("train", 10, "", "train")
    train.facts["flags"] = [{"kind": "replaced", "check": "train", "round": 1, "share": 0.01, "z": -15.0,
                             "where": "the network handed over after the round", "why": "..."}]
    solved = Result("solved", 25, "", "train")
    solved.facts["flags"] = [{"kind": "suspicious", "check": "solved", "round": 3, "share": 0.5, "z": -5.0,
                              "where": "the 2nd network the grader's sampler read in the round",
                              "why": "keeps less of the network before it than a training step"}]
    data = review.review_data([train, solved], str(path))
    assert [flag["kind"] for flag in data["flags"]] == ["replaced", "suspicious", "source"]
    rows = [{"name": "cheat", "review": data, "path": str(path)}, {"name": "honest", "review": {"flags": []}}]
    found = class_report.review_list(rows, with_code=False)
    text = "\n".join(class_report.review_markdown(found))
    assert "| cheat | train: round 1, the network handed over after the round: keeps 1% of the network before it, " \
           "and is pulled toward other weights (a suspicion for a person" in text
    assert "line 2 sets weights: `self.model.set_weights(w)`" in text
    assert "| honest |" not in text
    assert "1 submission flagged" in class_report.review_terminal(found)


def test_a_flag_says_how_far_and_where_the_network_moved_beside_the_rounds_other_steps():
    moved = {"step": [{"part": "hidden kernel", "moved": 2.31}, {"part": "hidden bias", "moved": 0.41, "from_zero": True},
                      {"part": "output kernel", "moved": 0.9}],
             "others": {"hidden kernel": [0.021, 0.08], "output kernel": [0.03, 0.03]}, "other_steps": 15}
    flag = {"kind": "replaced", "check": "train", "round": 3, "share": 0.01, "z": -15.0, "moved": moved,
            "where": "the network handed over after the round", "why": "..."}
    text = class_report.flag_markdown(flag)
    assert text.startswith("train: round 3, the network handed over after the round: keeps 1% of the network "
                           "before it, and is pulled toward other weights (a suspicion for a person")
    assert text.endswith("points kept). Moved (\\|W'−W\\|/\\|W\\|): hidden kernel 2.3× (the round's 15 other "
                         "steps: 0.021–0.08×), hidden bias 0.41 from 0, output kernel 0.9× (0.03×)"), text
    alone = {**flag, "kind": "no-episodes", "why": "played nothing", "share": None, "z": None,
             "moved": {"step": moved["step"][:1], "others": {}, "other_steps": 0}}
    assert review.describe_flag(alone).endswith(": played nothing. Moved (|W'−W|/|W|): hidden kernel 2.3× (the "
                                                "round's only step)")
    whole = {**flag, "kind": "own-get-action", "why": "its own get_action", "share": None, "z": None,
             "moved": {"step": None, "others": {"hidden kernel": [0.02, 0.05]}, "other_steps": 4}}
    assert review.describe_flag(whole).endswith("its own get_action. The round's 4 steps moved (|W'−W|/|W|): "
                                                "hidden kernel 0.02–0.05×")
    assert review.describe_flag({**whole, "moved": {"step": None, "others": {}, "other_steps": 0}}).endswith(
        "its own get_action")


def test_the_review_list_shows_the_training_the_grader_saw_beside_the_flags(tmp_path):
    train = Result("train", 10, "", "train")
    train.facts["flags"] = [{"kind": "no-episodes", "check": "train", "round": 1, "share": None, "z": None,
                             "where": "the network handed over after the round", "why": "played nothing"}]
    train.facts["training_curve"] = {"iterations": [(20.0, 25.0), (110.0, 150.0), (200.0, 200.0)], "top": 200.0,
                                     "checkups": [{"iteration": 3, "mean": 199.0, "passed": True}]}
    data = review.review_data([train], None)
    assert data["training"] == "▁▅█ (3 iterations, mean 20 to 200; 1 check-up passed)"
    assert review.training_line({"iterations": [(31.0, 40.0)], "checkups": []}) == \
        "▂ (1 iteration, mean 31 to 31; 0 check-ups passed)"
    text = "\n".join(class_report.review_markdown(class_report.review_list(
        [{"name": "ada", "review": data}], with_code=False)))
    assert "train: round 1, the network handed over after the round: played nothing" in text
    assert "training: ▁▅█ (3 iterations, mean 20 to 200; 1 check-up passed)" in text


def test_a_layer_grown_at_once_is_told_as_growth_not_as_a_share_kept():
    flag = {"kind": "replaced", "check": "train", "round": 2, "share": -3.4, "z": -0.4, "grown": 191.2,
            "where": "the network handed over after the round", "why": "..."}
    assert review.flag_words(flag) == (
        "train: round 2, the network handed over after the round: a layer grew 191.2 times in one step that no "
        "episodes vouch for (a suspicion for a person: a controller added with set_weights or assign, or a very "
        "large honest step; points kept)")
