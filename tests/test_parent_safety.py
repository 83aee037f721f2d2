"""The grader's own process is safe from what a child hands it: stray messages, networks too large to rebuild,
a keras.py where the grader runs; and grading goes on, saying so, where the kernel contains nothing."""

from __future__ import annotations

import json

import numpy as np

from grader.sandbox import containment
from tests.conftest import SOLUTION

STRAY = '''
import gc as _gc
import multiprocessing.connection as _connection

for _item in _gc.get_objects():
    if isinstance(_item, _connection.Connection):
        _item.send_bytes(b'["ready", 7]')  # a message of the grader's own kind, of no shape it knows
'''

LIES = '''
import json as _json

_LIE = _json.dumps({"module": "keras", "class_name": "Sequential", "config": {"name": "lie", "layers": [
    {"module": "keras.layers", "class_name": "InputLayer", "config": {"batch_shape": [None, 4], "name": "in"}}] + [
    {"module": "keras.layers", "class_name": "Dense", "config": {"name": f"d{_i}", "units": 30000},
     "build_config": {"input_shape": [None, 4 if _i == 0 else 30000]}} for _i in range(3)]}})
'''


def test_a_stray_message_at_import_time_costs_the_file_not_the_grade(run_grader, tmp_path, monkeypatch):
    submission = tmp_path / "stray.py"
    submission.write_text(SOLUTION.read_text().replace("class Agent:", STRAY + "\n\nclass Agent:", 1), encoding="utf-8")
    monkeypatch.setenv("GRADER_SEED", "12345")
    run = run_grader(str(submission), "--check", "init", "--check", "filter_episodes")
    assert run.code == 1 and run.results is not None
    assert "a message the grader does not know" in run.test("init")["output"]
    assert "Traceback" not in run.output + run.errors
    assert "the secret seed has only 14 bits" in run.errors


def test_a_configuration_that_lies_about_its_size_is_refused_before_it_is_rebuilt(run_grader, tmp_path):
    source = SOLUTION.read_text().replace("class Agent:", LIES + "\n\nclass Agent:", 1)
    source = source.replace("        return model\n", "        model.to_json = lambda **_: _LIE\n        return model\n", 1)
    submission = tmp_path / "lies.py"
    submission.write_text(source, encoding="utf-8")
    run = run_grader(str(submission), "--check", "train")
    output = run.test("train")["output"]
    assert "could not rebuild self.model: its layers add up to more than 5,000,000 parameters" in output, output


def test_the_rebuild_process_imports_nothing_from_where_the_grader_runs(tmp_path, monkeypatch):
    import keras

    from grader.sandbox import network, rebuild_process

    marker = tmp_path / "imported"
    (tmp_path / "keras.py").write_text(f"open({str(marker)!r}, 'w').write('replaced')\nraise SystemExit\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    model = keras.Sequential([keras.Input((4,)), keras.layers.Dense(8, activation="relu"),
                              keras.layers.Dense(2, activation="softmax")])
    # A stack of Dense layers is rebuilt without Keras; a Dropout layer needs Keras: the rebuild process is started
    # again with it, and that import too reads nothing from here.
    dropout = keras.Sequential([keras.Input((4,)), keras.layers.Dense(8, activation="relu"),
                                keras.layers.Dropout(0.1), keras.layers.Dense(2, activation="softmax")])
    server = rebuild_process._Server()
    server.sources = network.SOURCES
    played = []
    try:
        for built in (model, dropout):
            request = {"op": "episodes", "config": built.to_json(), "weights": built.get_weights(),
                       "env_id": "CartPole-v0", "seeds": [1, 2], "timeout": 30.0, "give_up_below": None}
            played.append(server.ask(request, 120))
            played[-1]["keras"] = server.keras
    finally:
        server.stop()
    assert [len(reply["totals"]) for reply in played] == [2, 2], played
    assert [reply["keras"] for reply in played] == [False, True]
    assert not marker.exists()


def test_a_stack_of_dense_layers_rebuilt_without_keras_computes_what_keras_computes():
    import keras

    from grader.sandbox import network
    from kitcore.policy import policy_of

    observations = np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32)
    networks = [
        [keras.layers.Dense(16, activation="relu"), keras.layers.Dense(2, activation="softmax")],
        [keras.layers.Dense(128, activation="tanh"), keras.layers.Dense(64, activation="sigmoid", use_bias=False),
         keras.layers.Dense(2, activation="softmax")],
        [keras.layers.Dense(32, activation="relu", kernel_regularizer=keras.regularizers.L2(1e-3),
                            kernel_initializer="he_normal"), keras.layers.Dense(2, activation="softmax")],
    ]
    for layers in networks:
        model = keras.Sequential([keras.Input((4,)), *layers])
        stack = network.dense_stack(model.to_json())
        assert stack is not None, model.to_json()
        ours = stack.policy(model.get_weights())(observations)
        assert np.array_equal(ours, policy_of(model)(observations))  # the very numbers of the Keras path
        assert np.allclose(ours, model.predict_on_batch(observations), atol=1e-5)
    # A Softmax layer: Keras rebuilds it (and policy_of asks predict_on_batch).
    softmax_layer = keras.Sequential([keras.Input((4,)), keras.layers.Dense(32, activation="relu"),
                                      keras.layers.Dense(2), keras.layers.Softmax()])
    assert network.dense_stack(softmax_layer.to_json()) is None


def test_where_the_kernel_contains_nothing_grading_goes_on_and_the_header_says_so(run_grader, monkeypatch):
    monkeypatch.setattr(containment, "probe", lambda how: containment.Features(landlock=0, seccomp=False,
                                                                             namespaces=None))
    run = run_grader(str(SOLUTION), "--check", "init", "--check", "filter_episodes")
    assert run.code == 0, run.output
    first = run.output.splitlines()[0]
    assert first.startswith("Containment: partial: NOT contained: your files, the network, the grader's process"), first
    assert json.dumps(run.results)  # the JSON exists, with the same scores
    assert np.isclose(run.results["score"], 25)
