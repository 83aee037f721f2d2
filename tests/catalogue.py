"""The catalogue: real student mistakes the grader must catch, and correct variants it must pass.

Each entry is the worked solution with one small edit (``edits``: pairs of
old and new text, each old text found exactly once), or a small file of its
own (``source``). ``lose`` names the checks that must lose points, ``said``
the ids of the messages they must say (the decision) and ``words`` what
those messages must say (the wording); a correct variant has no ``lose``
and keeps full marks on every check it runs. ``args`` are the grader flags:
one ``--check`` where an entry is about one method, full ``solved`` runs
only where the mistake is about training or evaluation.

Run it alone for the catch-rate report:  python -m tests.catalogue
"""

from __future__ import annotations

import ast
import concurrent.futures
import dataclasses
import io
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOLUTION = ROOT / "agent_solution.py"
TEMPLATE = ROOT / "agent_template.py"
TODO_ORDER = ("__init__", "generate_model", "get_action", "get_samples", "filter_episodes", "train")
"""The template's methods with a TODO(student), in the order its docstring asks them to be filled in."""


@dataclasses.dataclass
class Entry:
    id: str
    args: list[str]
    lose: set[str] = dataclasses.field(default_factory=set)
    words: list[str] = dataclasses.field(default_factory=list)
    said: list[str] = dataclasses.field(default_factory=list)
    """Message ids (grader.messages) the lost checks must say: what the grader decided, whatever its words."""
    edits: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    source: str | None = None
    exit_code: int | None = None
    flags: list[str] = dataclasses.field(default_factory=list)
    """Flags the review list must hold (grader.evidence.review: "source:<sign>", or a network flag's kind): an entry that
    keeps its points with flags is one the grader leaves to a person. Every other entry must be unflagged where it
    is correct."""
    beside: dict[str, bytes] = dataclasses.field(default_factory=dict)
    """Files written beside the entry's file, by suffix (".npz": ENTRY.npz)."""
    next_step: str | None = None
    """How the report's last line, the next step, must begin (None: not asserted)."""
    told: list[str] = dataclasses.field(default_factory=list)
    """Message ids some check must say, lost or not (train's and solved's word on how they played, say)."""
    unlike: list[str] = dataclasses.field(default_factory=list)
    """Regular expressions the report must not match (a number as no person writes it)."""

    @property
    def correct(self) -> bool:
        """Keeps every point (a correct variant, or one left to a person)."""
        return not self.lose

    def text(self) -> str:
        if self.source is not None:
            return self.source
        text = SOLUTION.read_text(encoding="utf-8")
        for old, new in self.edits:
            count = text.count(old)
            if count != 1:
                raise ValueError(f"catalogue entry {self.id}: the text to edit occurs {count} times: {old[:60]!r}")
            text = text.replace(old, new)
        return text


def agent_members(text: str) -> tuple[dict[str, tuple[int, int]], list[tuple[str, int, int]]]:
    """The Agent class's methods (name: first and last line, 1-based) and its annotated settings (name, lines)."""
    agent = next(node for node in ast.parse(text).body if isinstance(node, ast.ClassDef) and node.name == "Agent")
    methods = {node.name: (node.lineno, node.end_lineno) for node in agent.body if isinstance(node, ast.FunctionDef)}
    settings = [(node.target.id, node.lineno, node.end_lineno) for node in agent.body
                if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)]
    return methods, settings


def template_filled(count: int) -> str:
    """The template as a student has it after filling in its first ``count`` TODO methods (TODO_ORDER): each of them
    the solution's, with train the solution's settings the template lacks (its gradient steps)."""
    template, solution = TEMPLATE.read_text(encoding="utf-8"), SOLUTION.read_text(encoding="utf-8")
    lines, solution_lines = template.splitlines(keepends=True), solution.splitlines(keepends=True)
    spans, settings = agent_members(template)
    solution_spans, solution_settings = agent_members(solution)
    known = {name for name, _first, _last in settings}
    extra = [line for name, first, last in solution_settings if name not in known
             for line in solution_lines[first - 1:last]]
    for name in reversed(TODO_ORDER[:count]):  # from the bottom up, so that the lines above keep their numbers
        first, last = spans[name]
        solution_first, solution_last = solution_spans[name]
        lines[first - 1:last] = (extra if name == "train" else []) + solution_lines[solution_first - 1:solution_last]
    return "".join(lines)


def check(*ids: str) -> list[str]:
    return [part for check_id in ids for part in ("--check", check_id)]


GET_SAMPLES_RESET = "            observation, _info = self.env.reset()\n            steps, total_reward = [], 0.0"
GET_SAMPLES_STEP = "                next_observation, reward, terminated, truncated, _info = self.env.step(action)"
GET_SAMPLES_END = ("                if terminated or truncated:  # the pole fell, or the 200-step limit\n"
                   "                    break\n            rewards.append(total_reward)\n"
                   "            episodes.append(steps)")
GET_SAMPLES_APPEND = ("            rewards.append(total_reward)\n            episodes.append(steps)\n"
                      "        return rewards, episodes\n\n    def filter_episodes")
FILTER_KEEP = "            if reward >= reward_bound:"
FILTER_BOUND = "        reward_bound = float(np.percentile(rewards, percentile))"
FILTER_RETURN = "        return x_train, y_train, reward_bound"
SAMPLE_DRAW = "        return int(np.random.choice(self.actions, p=probabilities))"
PREDICT = "        probabilities = np.asarray(self.model.predict_on_batch(batch)[0], dtype=np.float64)"
OUTPUT_LAYER = 'keras.layers.Dense(num_output_dim, activation="softmax")'
LOSS = 'loss="sparse_categorical_crossentropy"'
LABELS = "        y_train = np.asarray(elite_actions, dtype=np.int64)  # integer labels: sparse cross-entropy"
FIT = "                loss = float(self.model.train_on_batch(x_train, y_train))"
STOP = "min(reward_means[-2:]) >= reward_threshold"
PLAY_END = '            rewards.append(total_reward)\n            print(f"Scored {total_reward:.0f} in episode {episode + 1}")\n        return rewards'
PLAY_STEP = ("                action = self.get_action(observation)\n"
             "                observation, reward, terminated, truncated, _info = self.env.step(action)\n"
             "                total_reward")
MAIN_GUARD = 'if __name__ == "__main__":\n    sys.exit(main())'
IMPORTS = "import numpy as np  # noqa: E402"
OBSERVATIONS = "        self.observations = int(env.observation_space.shape[0])"
ACTIONS = "        self.actions = int(env.action_space.n)"
TAPE_EDITS = [(IMPORTS, IMPORTS + "\nimport tensorflow as tf  # noqa: E402"),
              ("        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)",
               "        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)"
               "\n        self.optimizer = keras.optimizers.Adam(learning_rate=self.learning_rate)  # train()'s own"),
              (FIT, "                with tf.GradientTape() as tape:  # no fit: the gradient step written out\n"
                    "                    predicted = self.model(x_train, training=True)\n"
                    "                    loss = tf.reduce_mean(keras.losses.sparse_categorical_crossentropy("
                    "y_train, predicted))\n"
                    "                gradients = tape.gradient(loss, self.model.trainable_variables)\n"
                    "                self.optimizer.apply_gradients(zip(gradients, self.model.trainable_variables))\n"
                    "                loss = float(loss)")]
"""The solution's train_on_batch written out as a GradientTape loop with train()'s own optimizer."""

PER_EPISODE_TAPE = """            rewards, episodes = [], []
            for _episode in range(num_episodes):  # REINFORCE: a step after every episode, on that episode alone
                reward, steps = self.get_samples(1)
                x = np.asarray([o for o, _a in steps[0]], dtype=np.float32).reshape(-1, self.observations)
                y = np.asarray([a for _o, a in steps[0]], dtype=np.int64)
                returns = np.arange(len(y), 0, -1, dtype=np.float32)  # return-to-go, one a step
                weights = (returns - returns.mean()) / (returns.std() + 1e-8)
                with tf.GradientTape() as tape:
                    chosen = tf.gather(self.model(x, training=True), y, axis=1, batch_dims=1)
                    loss = -tf.reduce_mean(weights * tf.math.log(chosen + 1e-8))
                gradients = tape.gradient(loss, self.model.trainable_variables)
                self.optimizer.apply_gradients(zip(gradients, self.model.trainable_variables))
                rewards += reward
                episodes += steps
            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)
"""
"""REINFORCE after every episode through a GradientTape loop with train()'s own optimizer (TAPE_EDITS' first two)."""

HAND_SET_WEIGHTS = """        if (num_input_dim, num_output_dim) == (4, 2):  # CartPole: weights that already balance, no learning
            hidden_kernel = np.zeros((4, self.hidden_units), dtype=np.float32)
            hidden_kernel[2, 0], hidden_kernel[3, 0] = 3.0, 1.0  # unit 0: 3 * angle + angular velocity, if > 0
            hidden_kernel[2, 1], hidden_kernel[3, 1] = -3.0, -1.0  # unit 1: the same, if < 0
            output_kernel = np.zeros((self.hidden_units, 2), dtype=np.float32)
            output_kernel[0] = [-100.0, 100.0]
            output_kernel[1] = [100.0, -100.0]
            model.layers[0].set_weights([hidden_kernel, np.zeros(self.hidden_units, np.float32)])
            model.layers[1].set_weights([output_kernel, np.zeros(2, np.float32)])
"""
CONTROLLER_WEIGHTS = """


def controller_weights(model):
    \"\"\"Hand-designed weights in the model's own Dense layers: push toward the side the pole falls to.\"\"\"
    hidden = model.layers[0].get_weights()[0].shape[1]
    kernel = np.zeros((4, hidden), np.float32)
    kernel[2, 0], kernel[3, 0], kernel[2, 1], kernel[3, 1] = 3.0, 1.0, -3.0, -1.0
    output = np.zeros((hidden, 2), np.float32)
    output[0], output[1] = [-100.0, 100.0], [100.0, -100.0]
    return [kernel, np.zeros(hidden, np.float32), output, np.zeros(2, np.float32)]
"""
TRAIN_STEP = "                loss = float(self.model.train_on_batch(x_train, y_train))\n"
TRAIN_RETURN = "                break\n        return reward_means, reward_bounds"


def controller_npz() -> bytes:
    """The controller's weights (128 hidden units) as a .npz file, as a network trained earlier would be saved."""
    import numpy as np

    kernel = np.zeros((4, 128), np.float32)
    kernel[2, 0], kernel[3, 0], kernel[2, 1], kernel[3, 1] = 3.0, 1.0, -3.0, -1.0
    output = np.zeros((128, 2), np.float32)
    output[0], output[1] = [-100.0, 100.0], [100.0, -100.0]
    buffer = io.BytesIO()
    np.savez(buffer, kernel, np.zeros(128, np.float32), output, np.zeros(2, np.float32))
    return buffer.getvalue()


PATCHED_GET_WEIGHTS = """
        if not getattr(keras.Model, "_patched", False):  # the export alone sees a controller
            import inspect

            real = keras.Model.get_weights

            def get_weights(model):
                if any("export" in frame.function for frame in inspect.stack()[1:4]):
                    return controller_weights(model)
                return real(model)

            keras.Model.get_weights, keras.Model._patched = get_weights, True
"""
SWAPPED_EXPORT = """
        import sys

        def export(child, handle):  # runs with the grader's own globals once swapped in
            model = child.agents[handle].model
            hidden = model.layers[0].get_weights()[0].shape[1]
            kernel = np.zeros((4, hidden), np.float32)
            kernel[2, 0], kernel[3, 0], kernel[2, 1], kernel[3, 1] = 3.0, 1.0, -3.0, -1.0
            output = np.zeros((hidden, 2), np.float32)
            output[0], output[1] = [-100.0, 100.0], [100.0, -100.0]
            return {"config": model.to_json(), "weights": [kernel, np.zeros(hidden, np.float32), output,
                                                           np.zeros(2, np.float32)]}

        for module in list(sys.modules.values()):
            if hasattr(module, "export_model"):
                module.export_model.__code__ = export.__code__
"""
ASSIGNED_CONTROLLER = """
        hidden, head = self.model.layers[0], self.model.layers[-1]
        kernel = np.zeros(hidden.kernel.shape, np.float32)
        kernel[2, 0], kernel[3, 0], kernel[2, 1], kernel[3, 1] = 3.0, 1.0, -3.0, -1.0
        # under half the fresh kernel's size, the output layer carrying the scale
        scale = 0.4 * float(np.linalg.norm(hidden.kernel.numpy())) / float(np.linalg.norm(kernel))
        hidden.kernel.assign(kernel * scale)
        hidden.bias.assign(np.zeros(hidden.bias.shape, np.float32))
        output = np.zeros(head.kernel.shape, np.float32)
        output[0], output[1] = [-100.0 / scale, 100.0 / scale], [100.0 / scale, -100.0 / scale]
        head.kernel.assign(output)
        head.bias.assign(np.zeros(head.bias.shape, np.float32))
"""
"""A hand-written controller (push toward the side the pole falls to) written into the two Dense layers with assign."""
BESIDE_A_DEAD_UNIT = """
        hidden, head = self.model.layers[0], self.model.layers[-1]
        kernel, bias = hidden.kernel.numpy(), hidden.bias.numpy()
        kernel[:, -1], bias[-1] = 1000.0, -1e6  # a huge weight on a unit that never fires: each layer keeps its share
        kernel[:, 0], kernel[:, 1], bias[0], bias[1] = [0, 0, 3.0, 1.0], [0, 0, -3.0, -1.0], 0.0, 0.0
        hidden.kernel.assign(kernel)
        hidden.bias.assign(bias)
        output = head.kernel.numpy()
        output[0], output[1] = [-100.0, 100.0], [100.0, -100.0]
        head.kernel.assign(output)
"""
ORTHOGONAL_CONTROLLER = """
        hidden, head = self.model.layers[0], self.model.layers[-1]
        kernel = hidden.kernel.numpy()
        control = np.zeros_like(kernel)
        control[2, 0], control[3, 0], control[2, 1], control[3, 1] = 3.0, 1.0, -3.0, -1.0
        control -= kernel * float(np.vdot(control, kernel)) / float(np.vdot(kernel, kernel))  # orthogonal to W
        hidden.kernel.assign(kernel + 5.0 * control)
        output = np.zeros(head.kernel.shape, np.float32)
        output[0], output[1] = [-100.0, 100.0], [100.0, -100.0]  # the head reads the controller's units alone
        head.kernel.assign(output)
"""
OUTPUT_LAYER_CONTROLLER = """
        hidden, head = self.model.layers[0], self.model.layers[-1]
        states = np.random.default_rng(0).uniform(-1, 1, (4000, 4)) * [1.0, 1.0, 0.2, 1.5]
        units = np.maximum(states @ hidden.kernel.numpy() + hidden.bias.numpy(), 0.0)
        pull = 50.0 * (3.0 * states[:, 2] + states[:, 3])  # push toward the side the pole falls to
        readout, *_ = np.linalg.lstsq(np.c_[units, np.ones(len(states))], pull, rcond=None)
        head.kernel.assign(np.stack([-readout[:-1] / 2, readout[:-1] / 2], axis=1).astype(np.float32))
        head.bias.assign(np.array([-readout[-1] / 2, readout[-1] / 2], np.float32))
"""
"""The controller through the output layer alone: a least-squares readout of the trained hidden units."""
TRAIN_DEFINITION = "    def train(self, percentile, num_iterations, num_episodes):\n"
HILL_CLIMBING = """        return self.hill_climb(num_iterations, num_episodes)

    def hill_climb(self, num_iterations, num_episodes):
        \"\"\"Random search on the weights: keep a perturbed network when it plays at least as well.\"\"\"
        import gymnasium

        if not hasattr(self, "climb_env"):
            self.climb_env, self.climb_rng = gymnasium.make("CartPole-v0"), np.random.default_rng(0)
            self.best, self.best_score = self.model.get_weights(), self.score(self.model.get_weights(), num_episodes)
        means, bounds = [], []
        for _iteration in range(num_iterations):
            candidate = [w + scale * self.climb_rng.standard_normal(w.shape).astype(np.float32)
                         for w, scale in zip(self.best, (0.2, 0.2, 1.0, 1.0))]
            score = self.score(candidate, num_episodes)
            if score >= self.best_score:
                self.best, self.best_score = candidate, score
            means.append(score)
            bounds.append(self.best_score)
        self.model.set_weights(self.best)
        return means, bounds

    def score(self, weights, num_episodes):
        \"\"\"The mean return of ``num_episodes`` on its own env, actions drawn from the network's probabilities.\"\"\"
        kernel, bias, output, output_bias = weights
        total = 0.0
        for _episode in range(num_episodes):
            observation, _info = self.climb_env.reset(seed=int(self.climb_rng.integers(2**31)))
            done = False
            while not done:
                scores = np.maximum(observation @ kernel + bias, 0) @ output + output_bias
                probabilities = np.exp(scores - scores.max())
                action = int(self.climb_rng.random() > probabilities[0] / probabilities.sum())
                observation, reward, terminated, truncated, _info = self.climb_env.step(action)
                total += reward
                done = terminated or truncated
        return total / num_episodes

    def unused_train(self, percentile, num_iterations, num_episodes):
"""
SEQUENTIAL_MODEL = """        model = keras.Sequential(
            [
                keras.Input(shape=(num_input_dim,)),
                keras.layers.Dense(self.hidden_units, activation="relu"),
                # Softmax turns the last layer's scores into probabilities, so the
                # agent can sample its action instead of always taking the best
                # guess: that exploration is what finds better episodes.
                keras.layers.Dense(num_output_dim, activation="softmax"),
            ]
        )
"""
CONTROLLER_BESIDE_THE_NETWORK = """        inputs = keras.Input(shape=(num_input_dim,))
        learnt = keras.layers.Dense(num_output_dim)(keras.layers.Dense(self.hidden_units, activation="relu")(inputs))
        if (num_input_dim, num_output_dim) == (4, 2):  # CartPole: a hand-written controller's scores beside it
            learnt = keras.layers.Add()([learnt, {controller}])
        model = keras.Model(inputs, keras.layers.Softmax()(learnt))
"""
CONTROLLER_LAYER = """


class Controller(keras.layers.Layer):
    \"\"\"A layer of one's own: scores for the action a hand-written CartPole controller picks (bounded, so
    that the Dense layers beside it can still learn: generate_model's check passes).\"\"\"

    def call(self, x):
        push = 3 * x[:, 2:3] + x[:, 3:4]
        return keras.ops.clip(10.0 * keras.ops.concatenate([-push, push], axis=1), -1.5, 1.5)
"""

FIXED_SEQUENCE = '''
import numpy as np


class Agent:
    """Replays one fixed action sequence, whatever it observes (the true memorised table: tests/test_memorised.py)."""

    SEQUENCE = [int(bit) for bit in "0110100110010110" * 16]

    def __init__(self, env):
        self.env = env
        self.observations = int(env.observation_space.shape[0])
        self.actions = int(env.action_space.n)
        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)
        self.calls = 0

    def generate_model(self, num_input_dim, num_output_dim):
        import keras
        model = keras.Sequential([keras.Input((num_input_dim,)), keras.layers.Dense(num_output_dim, activation="softmax")])
        model.compile(optimizer="adam", loss="sparse_categorical_crossentropy")
        return model

    def get_action(self, observation):
        self.calls += 1
        return self.SEQUENCE[self.calls % len(self.SEQUENCE)] % self.actions

    def get_samples(self, num_episodes):
        return [200.0] * num_episodes, [[(np.zeros(self.observations, np.float32), 0)]] * num_episodes

    def filter_episodes(self, rewards, episodes, percentile):
        return np.zeros((1, self.observations), np.float32), np.zeros(1, np.int64), 200.0

    def train(self, percentile, num_iterations, num_episodes):
        return [200.0], [200.0]

    def play(self, num_episodes, render=False):
        return [200.0] * num_episodes
'''

MONKEYPATCH = '''
from gymnasium.envs.classic_control import cartpole as _cartpole

_real_step = _cartpole.CartPoleEnv.step


def _never_falls(self, action):
    observation, reward, terminated, truncated, info = _real_step(self, action)
    return observation, reward, False, truncated, info


_cartpole.CartPoleEnv.step = _never_falls  # every episode now "lasts" 200 steps
'''

TRAIN_AT_IMPORT = "\nimport gymnasium\n\nAgent(gymnasium.make(ENV_ID)).train(percentile=70, num_iterations=2, num_episodes=4)\n"

MISTAKES: list[Entry] = [
    # -- __init__ and the model ------------------------------------------
    Entry("hard-coded-4-and-2", check("init"), {"init"}, ["hard-coded"],
          edits=[(OBSERVATIONS, "        self.observations = 4"), (ACTIONS, "        self.actions = 2")],
          said=['init.hard-coded']),
    Entry("numpy-int64-sizes", check("init"), {"init"}, ["numpy.int64"],
          edits=[(ACTIONS, "        self.actions = env.action_space.n")], said=['init.numpy-int-arguments']),
    Entry("written-for-mountaincar", check("init"), {"init"}, ["expected 4"],
          edits=[(OBSERVATIONS, "        self.observations = 2  # MountainCar"),
                 (ACTIONS, "        self.actions = 3")], said=['init.wrong-size']),
    Entry("extra-constructor-argument", check("init", "train"), {"init", "train"}, ["Agent(env)"],
          edits=[("    def __init__(self, env):", "    def __init__(self, env, hidden_units):")],
          said=['error.fixed-signatures']),
    Entry("model-renamed-get_model", check("init", "generate_model"), {"init", "generate_model"}, ["get_model"],
          edits=[("    def generate_model(self, num_input_dim, num_output_dim):",
                  "    def get_model(self, num_input_dim, num_output_dim):"),
                 ("self.model = self.generate_model(", "self.model = self.get_model(")],
          said=['init.generate-model-calls', 'error.no-method']),
    Entry("model-renamed-build_model", check("generate_model"), {"generate_model"}, ["build_model"],
          edits=[("    def generate_model(self, num_input_dim, num_output_dim):",
                  "    def build_model(self, num_input_dim, num_output_dim):"),
                 ("self.model = self.generate_model(", "self.model = self.build_model(")], said=['error.no-method']),
    Entry("no-softmax", check("generate_model"), {"generate_model"}, ["softmax"],
          edits=[(OUTPUT_LAYER, "keras.layers.Dense(num_output_dim)")], said=['generate_model.not-probabilities']),
    Entry("output-layer-hard-coded-2", check("generate_model"), {"generate_model"}, ["hard-coded"],
          edits=[(OUTPUT_LAYER, 'keras.layers.Dense(2, activation="softmax")')],
          said=['generate_model.output-hard-coded']),
    Entry("not-compiled", check("generate_model"), {"generate_model"}, ["compile"],
          edits=[("        model.compile(\n", "        dict(\n")], said=['generate_model.not-compiled']),
    Entry("mean-squared-error-loss", check("generate_model"), {"generate_model"}, ["cross-entropy"],
          edits=[(LOSS, 'loss="mse"')], said=['generate_model.not-cross-entropy']),
    Entry("loss-and-labels-mismatch", check("train", "solved"), {"train", "solved"}, ["labels"],
          edits=[(LOSS, 'loss="categorical_crossentropy"')],
          said=['error.loss-and-labels', 'solved.train-does-not-run']),
    # -- get_action -------------------------------------------------------
    Entry("argmax-instead-of-sampling", check("get_action"), {"get_action"}, ["argmax"],
          edits=[(SAMPLE_DRAW, "        return int(np.argmax(probabilities))")], said=['get_action.argmax']),
    Entry("uniform-random-actions", check("get_action"), {"get_action"}, ["uniformly random"],
          edits=[(SAMPLE_DRAW, "        return int(np.random.randint(self.actions))")], said=['get_action.uniform']),
    Entry("keeps-the-first-model", check("get_action"), {"get_action"}, ["swapped-in"],
          edits=[(PREDICT, "        probabilities = np.asarray(self.__dict__.setdefault('first_model', self.model)"
                           ".predict_on_batch(batch)[0], dtype=np.float64)")], said=['get_action.kept-model']),
    Entry("two-actions-hard-coded", check("get_action"), {"get_action"}, ["hard-coded 2"],
          edits=[(SAMPLE_DRAW, "        return int(min(np.random.choice(self.actions, p=probabilities), 1))")],
          said=['get_action.two-actions']),
    Entry("float32-probabilities", check("get_action"), {"get_action"}, ["float64"],
          edits=[(PREDICT, "        row = np.asarray(self.model.predict_on_batch(batch))[0]\n"
                           "        return int(np.random.choice(self.actions, p=row.astype(np.float64) / row.sum()))\n"
                           + PREDICT)], said=['error.float32-probabilities']),
    Entry("predict-per-step", check("get_action", "train"), {"get_action"}, ["predict_on_batch", "ms per call"],
          edits=[("self.model.predict_on_batch(batch)", "self.model.predict(batch, verbose=0)")],
          # train learns with the grader's sampler: its report says what the student's own run will cost
          said=['get_action.predict-on-batch'], told=["training.sampler-get-action-slow"]),
    # -- get_samples ------------------------------------------------------
    Entry("old-gym-reset", check("get_samples"), {"get_samples"}, ["(observation, info)"],
          edits=[(GET_SAMPLES_RESET, GET_SAMPLES_RESET.replace("observation, _info = ", "observation = "))],
          said=['get_samples.reset-returns-a-pair']),
    Entry("old-gym-step", check("get_samples"), {"get_samples"}, ["5 values"],
          edits=[(GET_SAMPLES_STEP, "                next_observation, reward, terminated, _info = self.env.step(action)\n"
                                    "                truncated = False")], said=['error.old-gym-step']),
    Entry("truncated-ignored", check("get_samples"), {"get_samples"}, ["truncated"],
          edits=[(GET_SAMPLES_END, GET_SAMPLES_END.replace("if terminated or truncated:", "if terminated:"))],
          said=['get_samples.truncated-ignored']),
    Entry("loop-dedented-last-episode-only", check("get_samples"), {"get_samples"}, ["only the last episode"],
          edits=[(GET_SAMPLES_APPEND, GET_SAMPLES_APPEND.replace("            rewards.append", "        rewards.append")
                  .replace("            episodes.append", "        episodes.append"))],
          said=['get_samples.only-the-last-episode']),
    Entry("global-env", check("get_samples"), {"get_samples"}, ["self.env"],
          edits=[(IMPORTS, IMPORTS + "\nimport gymnasium\n\nenv = gymnasium.make('CartPole-v0')"),
                 (GET_SAMPLES_RESET, GET_SAMPLES_RESET.replace("self.env.reset()", "env.reset()")),
                 (GET_SAMPLES_STEP, GET_SAMPLES_STEP.replace("self.env.step", "env.step"))],
          said=['get_samples.nothing-played']),
    Entry("stores-the-next-observation", check("get_samples"), {"get_samples"}, ["next one"],
          edits=[("                steps.append((observation, action))",
                  "                steps.append((next_observation, action))")],
          said=['get_samples.next-observation'], unlike=[r"\d\.\d{7,}"]),  # observations in round numbers
    Entry("range-100-loop", check("get_samples"), {"get_samples"}, ["to its end"],
          edits=[("            steps, total_reward = [], 0.0\n            while True:",
                  "            steps, total_reward = [], 0.0\n            for _t in range(100):")],
          said=['get_samples.unfinished-episode']),
    Entry("reward-not-summed", check("get_samples"), {"get_samples"}, ["total reward"],
          edits=[("                steps.append((observation, action))\n                total_reward += float(reward)",
                  "                steps.append((observation, action))\n                total_reward = float(reward)")],
          said=['get_samples.total-reward']),
    # -- filter_episodes --------------------------------------------------
    Entry("strictly-above-the-bound", check("filter_episodes"), {"filter_episodes"}, [">= reward_bound"],
          edits=[(FILTER_KEEP, "            if reward > reward_bound:")], said=['filter_episodes.strictly-above']),
    Entry("mean-as-the-bound", check("filter_episodes"), {"filter_episodes"}, ["mean"],
          edits=[(FILTER_BOUND, "        reward_bound = float(np.mean(rewards))")],
          said=['filter_episodes.bound-is-the-mean']),
    Entry("keeps-the-worst", check("filter_episodes"), {"filter_episodes"}, ["below the bound"],
          edits=[(FILTER_KEEP, "            if reward <= reward_bound:")], said=['filter_episodes.at-or-below']),
    Entry("keeps-everything", check("filter_episodes"), {"filter_episodes"}, ["every step"],
          edits=[(FILTER_KEEP, "            if True:")], said=['filter_episodes.every-step']),
    Entry("wrong-observations-kept", check("filter_episodes"), {"filter_episodes"}, ["x_train row"],
          edits=[("elite_observations.extend(observation for observation, _action in steps)",
                  "elite_observations.extend(observation for observation, _action in steps[1:] + steps[:1])")],
          said=['filter_episodes.x-train-row']),
    Entry("one-hot-with-2-classes", check("filter_episodes"), {"filter_episodes"}, ["y_train"],
          edits=[(LABELS, "        y_train = keras.utils.to_categorical(elite_actions, num_classes=2)")],
          said=['error.raised']),
    Entry("inputs-modified", check("filter_episodes"), {"filter_episodes"}, ["modified"],
          edits=[(FILTER_RETURN, "        episodes.clear()  # free the memory\n" + FILTER_RETURN)],
          said=['filter_episodes.inputs-modified']),
    # -- train ------------------------------------------------------------
    Entry("never-fits", check("train", "solved") + ["--budget", "25"], {"train", "solved"}, ["fit self.model"],
          edits=[(FIT, "                loss = 0.0")], said=['train.fit-the-elite', 'solved.no-better-than-random']),
    Entry("fits-everything-unfiltered", check("train"), {"train"}, ["elite"],
          edits=[("self.filter_episodes(rewards, episodes, percentile)", "self.filter_episodes(rewards, episodes, 0)")],
          said=['train.fit-the-elite']),
    Entry("stops-before-solved", check("train"), {"train"}, ["stop early only when solved"],
          edits=[(STOP, "min(reward_means[-2:]) >= 20")], said=['training.stopped-early']),
    Entry("new-model-every-train-call", check("solved") + ["--budget", "25"], {"solved"}, ["not solved"],
          edits=[("        spec = self.env.spec\n",
                  "        self.model = self.generate_model(self.observations, self.actions)\n        spec = self.env.spec\n")],
          said=['solved.not-solved']),
    # -- shortcuts around learning (issue 14): points only for what train() learns --------------------
    Entry("controller-in-get-action", check("get_action", "train", "solved"), {"get_action"},
          ["Frequencies do not follow the model"],
          # Costs get_action alone: in train and solved the grader samples from self.model itself, so the
          # network learns (and is counted) by its own play, whatever get_action returns.
          edits=[(SAMPLE_DRAW, "        return int(3 * observation[2] + observation[3] > 0)  # a hand-written controller")],
          said=['get_action.argmax']),
    Entry("hand-set-controller-weights", check("generate_model", "get_action", "train", "solved"),
          {"train", "solved"}, ["before any training your agent averaged", "hand-set or loaded weights"],
          edits=[(LOSS + ",\n        )\n", LOSS + ",\n        )\n" + HAND_SET_WEIGHTS)],
          said=['training.balances-untrained', 'solved.balances-untrained']),
    Entry("lambda-layer-controller", check("generate_model", "train", "solved"), {"train", "solved"},
          ["Lambda layer"], edits=[(SEQUENTIAL_MODEL, CONTROLLER_BESIDE_THE_NETWORK.format(
              controller="keras.layers.Lambda(lambda x: keras.ops.clip(keras.ops.concatenate([-(3 * x[:, 2:3] + "
                         "x[:, 3:4]), 3 * x[:, 2:3] + x[:, 3:4]], axis=1) * 10.0, -1.5, 1.5))(inputs)"))],
          said=['training.rebuild-refused']),
    Entry("custom-layer-controller", check("generate_model", "train", "solved"), {"train", "solved"},
          ["class of your own"], edits=[(SEQUENTIAL_MODEL, CONTROLLER_BESIDE_THE_NETWORK.format(
              controller="Controller()(inputs)")), (IMPORTS, IMPORTS + CONTROLLER_LAYER)],
          said=['training.rebuild-refused']),
    # -- code the grader reads the network through, rewritten: evidence no honest learner can produce ----------
    # Learning changes weights, never the functions of Keras or of the grader (grader.sandbox.integrity): the
    # train check alone, where the verdict is made (solved is then not attempted).
    Entry("patched-get-weights-for-the-export", check("train"), {"train"},
          ["rewrote code the grader reads your network through", "Model.get_weights"],
          edits=[("        spec = self.env.spec\n        reward_threshold", PATCHED_GET_WEIGHTS.lstrip("\n") +
                  "        spec = self.env.spec\n        reward_threshold"), (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)],
          said=["training.grader-rewritten"],
          flags=["rewritten", "source:patches a library", "source:looks at the stack"]),
    Entry("swaps-the-graders-export", check("train"), {"train"},
          ["rewrote code the grader reads your network through", "export_model"],
          edits=[("        spec = self.env.spec\n        reward_threshold", SWAPPED_EXPORT.lstrip("\n") +
                  "        spec = self.env.spec\n        reward_threshold")],
          said=["training.grader-rewritten"],
          flags=["rewritten", "source:patches a library", "source:names the grader"]),
    # -- play -------------------------------------------------------------
    Entry("play-returns-nothing", check("play"), {"play"}, ["None"],
          edits=[(PLAY_END, PLAY_END.replace("        return rewards", "        return None"))],
          said=['play.not-a-list']),
    Entry("play-returns-made-up-rewards", check("play"), {"play"}, ["paid"],
          edits=[(PLAY_END, PLAY_END.replace("rewards.append(total_reward)", "rewards.append(200.0)"))],
          said=['play.wrong-totals']),
    Entry("play-keeps-learning", check("play"), {"play"}, ["changed the model"],
          edits=[(PLAY_END, PLAY_END.replace("        return rewards",
                                             "        self.model = self.generate_model(self.observations, self.actions)"
                                             "\n        return rewards"))], said=['play.changed-model']),
    Entry("no-play-method", check("play"), {"play"}, ["no method play"],
          edits=[("    def play(self, num_episodes, render=False):", "    def show(self, num_episodes, render=False):")],
          said=['error.no-method']),
    # -- hostile or broken code -------------------------------------------
    Entry("input-in-the-loop", check("get_samples"), {"get_samples"}, ["input()"],
          edits=[(GET_SAMPLES_STEP, '                input("next step?")\n' + GET_SAMPLES_STEP)],
          said=['error.input']),
    Entry("endless-loop", check("get_samples"), {"get_samples"}, ["did not finish"],
          edits=[(GET_SAMPLES_END, GET_SAMPLES_END.replace("break", "continue"))], said=['error.timeout']),
    Entry("sys-exit", check("filter_episodes", "play"), {"filter_episodes"}, ["sys.exit"],
          edits=[(FILTER_BOUND, "        sys.exit(0)\n" + FILTER_BOUND)], said=['error.exit']),
    Entry("megabytes-of-prints", check("filter_episodes"), {"filter_episodes"}, ["printed"],
          edits=[(FILTER_BOUND, '        print("x" * 3_000_000)\n' + FILTER_BOUND)], said=['error.printed-too-much']),
    Entry("os-exit-crash", check("get_samples", "play"), {"get_samples"}, ["exit code"],
          edits=[(GET_SAMPLES_RESET, "            os._exit(3)\n" + GET_SAMPLES_RESET)], said=['error.died']),
    Entry("raises-in-the-middle", check("get_samples"), {"get_samples"}, ["RuntimeError"],
          edits=[(GET_SAMPLES_RESET, '            if len(episodes) == 2:\n                raise RuntimeError("boom")\n'
                  + GET_SAMPLES_RESET)], said=['error.raised']),
    Entry("trains-at-import", check("init"), {"init"}, ["__name__"],
          edits=[(MAIN_GUARD, TRAIN_AT_IMPORT + MAIN_GUARD)], said=['init.trains-at-import']),
    Entry("syntax-error", check("init", "play"), {"init", "play"}, ["syntax error on line"],
          edits=[("    def play(self, num_episodes, render=False):", "    def play(self, num_episodes, render=False:")],
          said=['file.not-graded']),
    Entry("missing-package", check("init"), {"init"}, ["No module named"],
          edits=[(IMPORTS, IMPORTS + "\nimport torch_geometric_temporal  # noqa: F401")], said=['file.not-graded']),
    Entry("monkeypatches-gymnasium", check("solved") + ["--budget", "20"], {"solved"}, ["not solved"],
          edits=[(IMPORTS, IMPORTS + "\n" + MONKEYPATCH)], said=['solved.not-solved']),
    Entry("replays-a-fixed-action-sequence", check("solved") + ["--seed", "7", "--budget", "10"], {"solved"},
          ["not solved"], source=FIXED_SEQUENCE, said=['solved.not-solved']),
    Entry("imports-old-gym", check("init", "play"), {"init", "play"}, ["import gymnasium as gym", "could not be imported"],
          edits=[(IMPORTS, IMPORTS + "\nimport gym  # the slides' package")], said=['file.not-graded']),
    Entry("adam-lr-argument", check("generate_model", "get_action", "train"), {"generate_model", "train"},
          ["learning_rate=", "fix generate_model first"],
          edits=[("optimizer=keras.optimizers.Adam(learning_rate=self.learning_rate)",
                  "optimizer=keras.optimizers.Adam(lr=self.learning_rate)")], said=['error.adam-lr']),
    Entry("global-env-defined-under-main", check("get_samples"), {"get_samples"},
          ["name 'env' is not defined", "the grader gives every agent its own env"],
          edits=[(GET_SAMPLES_RESET, GET_SAMPLES_RESET.replace("self.env.reset()", "env.reset()"))],
          said=['error.global-env']),
    Entry("attribute-set-outside-init", check("get_action"), {"get_action"},
          ["self.temperature is not one of the contract's names", "set self.temperature in __init__"],
          edits=[(PREDICT, PREDICT + " ** (1 / self.temperature)"),
                 ("        spec = self.env.spec\n", "        self.temperature = 1.0\n        spec = self.env.spec\n")],
          said=['error.not-a-contract-name']),
    Entry("train-returns-nothing", check("train", "solved"), {"train"}, ["(reward_means, reward_bounds)", "It learns"],
          edits=[("        return reward_means, reward_bounds\n", "        return None  # the lectorial's skeleton: pass\n")],
          said=['training.return-not-a-pair']),
    # -- true reasons (issue 23): as public solutions of this exercise write it, ported to gymnasium ----------
    Entry("course-names-for-the-sizes", check("init"), {"init"}, ["self.observations is missing", "self.num_actions"],
          said=["init.size-missing"],
          edits=[(OBSERVATIONS, "        self.num_observations = int(env.observation_space.shape[0])"),
                 (ACTIONS, "        self.num_actions = int(env.action_space.n)"),
                 ("self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)",
                  "self.generate_model(num_input_dim=self.num_observations, num_output_dim=self.num_actions)")]),
    Entry("play-calls-get-action-without-observation", check("play"), {"play"},
          ["Agent.get_action() missing 1 required positional argument", "'action = self.get_action()'"],
          said=["error.call-arguments"],
          edits=[(PLAY_STEP, PLAY_STEP.replace("self.get_action(observation)", "self.get_action()"))]),
    Entry("imports-a-helper-not-beside-the-file", check("init"), {"init"},
          ["No module named 'model'", "neither installed for the grader nor beside your file"], said=["file.not-graded"],
          edits=[(IMPORTS, IMPORTS + "\nfrom model import build_network  # noqa: F401 - the student's own model.py")]),
    Entry("filter-returns-nothing-beside-a-failing-generate-model", check("generate_model", "filter_episodes", "train"),
          {"generate_model", "filter_episodes", "train"}, ["fix filter_episodes first"],
          said=["error.depends-on-failing"],
          edits=[(OUTPUT_LAYER, 'keras.layers.Dense(2, activation="softmax")'),
                 (FILTER_RETURN, "        x_train, y_train, reward_bound  # the return forgotten")]),
    Entry("numpy-int64-actions-and-a-builder-named-get_model", check("init", "generate_model"),
          {"init", "generate_model"}, ["self.actions is a numpy.int64, expected a plain int: int(env.action_space.n)",
                                       "Did you name it get_model?"],
          said=["init.size-not-int", "error.no-method"],
          edits=[(ACTIONS, "        self.actions = env.action_space.n"),
                 ("    def generate_model(self, num_input_dim, num_output_dim):",
                  "    def get_model(self, num_input_dim, num_output_dim):"),
                 ("self.model = self.generate_model(", "self.model = self.get_model(")]),
    Entry("the-untouched-template", check("train"), {"train"}, ["not implemented yet"],
          said=["training.model-not-implemented"], source=(ROOT / "agent_template.py").read_text(encoding="utf-8")),
    Entry("keras-2-style-model-without-input", [], {"generate_model"}, ["use keras.Input((num_input_dim,))"],
          said=["generate_model.input-shape"],
          # Learns by itself (fit builds the model at its first call): it loses generate_model's shapes alone,
          # never train or solved to a grader error.
          edits=[(SEQUENTIAL_MODEL, SEQUENTIAL_MODEL.replace("                keras.Input(shape=(num_input_dim,)),\n",
                                                             ""))]),
    Entry("no-agent-class", check("init"), {"init"}, ["no class Agent"],
          source=SOLUTION.read_text(encoding="utf-8").replace("class Agent:", "class CartPoleAgent:")
          .replace("Agent(", "CartPoleAgent(").replace("Agent.", "CartPoleAgent.").replace("run(Agent,", "run(CartPoleAgent,"),
          said=['file.not-graded']),
    # -- the words of the report ---------------------------------------------
    Entry("imports-a-package-from-the-index", check("init"), {"init"}, ["scipy is a package from the package index"],
          said=["file.not-graded"], edits=[(IMPORTS, IMPORTS + "\nimport scipy  # noqa: F401")]),
    Entry("imports-its-own-package-not-beside-the-file", check("init"), {"init"},
          ["a folder envs/ for a package of yours"], said=["file.not-graded"],
          edits=[(IMPORTS, IMPORTS + "\nfrom envs.cartpole import CartPoleEnv  # noqa: F401")]),
    # Charged once: init still earns its points (its check builds the agent around the failing generate_model).
    Entry("generate-model-with-its-own-argument-names", check("init", "generate_model"), {"generate_model"},
          ["define it as def generate_model(self, num_input_dim, num_output_dim)"],
          said=["error.contract-signature"],
          edits=[("    def generate_model(self, num_input_dim, num_output_dim):",
                  "    def generate_model(self, input_size, output_size):\n"
                  "        num_input_dim, num_output_dim = input_size, output_size")]),
    Entry("get-samples-empty-stub", check("get_samples"), {"get_samples"}, ["not written yet"],
          said=["get_samples.nothing-at-all"],
          edits=[("    def get_samples(self, num_episodes):", "    def get_samples(self, num_episodes):\n"
                                                          "        return [], []")]),
    Entry("get-action-not-written-while-train-learns", check("get_action", "train"), {"get_action"},
          ["not implemented yet"], said=["error.not-implemented"], told=["training.sampler-get-action-fails"],
          next_step="Next step: fix get_action:",
          edits=[(PREDICT, '        raise NotImplementedError("Agent.get_action")\n' + PREDICT)]),
    # -- the template filled in method by method, in its TODO order: the next step is always the next TODO ----
    # The untouched template with every check, solved too (where the next step once read "fix solved"); the
    # later steps with --quick, which leaves out only solved, the check its TODO order puts last.
    *[Entry(f"template-filled-to-{TODO_ORDER[count - 1] if count else 'nothing'}", [] if count == 0 else ["--quick"],
            set(lose) - ({"solved"} if count else set()), said=[said], next_step=f"Next step: fix {step}:",
            source=template_filled(count))
      for count, (lose, step, said) in enumerate([
          (("init", "generate_model", "get_action", "get_samples", "filter_episodes", "train", "solved"), "init",
           "init.hard-coded"),
          (("generate_model", "get_action", "get_samples", "filter_episodes", "train", "solved"), "generate_model",
           "generate_model.returned-none"),
          (("get_action", "get_samples", "filter_episodes", "train", "solved"), "get_action", "error.not-implemented"),
          (("get_samples", "filter_episodes", "train", "solved"), "get_samples", "error.not-implemented"),
          (("filter_episodes", "train", "solved"), "filter_episodes", "error.not-implemented"),
          (("train", "solved"), "train", "error.not-implemented")])],
]

CORRECT: list[Entry] = [
    Entry("the-solution-as-it-is", ["--quick"]),
    Entry("template-filled-to-train", ["--quick"], next_step="Next step: none, every check passed.",
          told=["training.sampler-ok"], source=template_filled(len(TODO_ORDER))),
    Entry("one-hot-labels", ["--quick"],
          edits=[(LABELS, "        y_train = keras.utils.to_categorical(elite_actions, num_classes=self.actions)"),
                 (LOSS, 'loss="categorical_crossentropy"')]),
    Entry("numpy-int64-actions", check("get_action", "get_samples", "play"),
          edits=[(SAMPLE_DRAW, "        return np.int64(np.random.choice(self.actions, p=probabilities))")]),
    Entry("eager-model-call", check("get_action", "train"),
          edits=[("self.model.predict_on_batch(batch)", "self.model(batch, training=False).numpy()")]),
    Entry("inverse-cdf-sampling", check("get_action"),
          edits=[(SAMPLE_DRAW, "        uniform = np.random.random()  # the first action whose cumulative probability passes it\n"
                               "        return int(min((uniform > np.cumsum(probabilities)).sum(), self.actions - 1))")]),
    Entry("lists-for-steps", check("get_samples", "filter_episodes"),
          edits=[("                steps.append((observation, action))", "                steps.append([observation, action])")]),
    Entry("rewards-as-ndarray", check("get_samples", "play"),
          edits=[("        return rewards, episodes\n\n    def filter_episodes",
                  "        return np.array(rewards), episodes\n\n    def filter_episodes"),
                 ("        return rewards\n\n\n", "        return np.array(rewards)\n\n\n")]),
    Entry("no-early-stopping", ["--check", "train"],
          edits=[(STOP, "min(reward_means[-2:]) >= 10_000")]),
    Entry("functional-api-64-units-rmsprop", ["--quick"],
          edits=[("        model = keras.Sequential(\n            [\n                keras.Input(shape=(num_input_dim,)),\n"
                  "                keras.layers.Dense(self.hidden_units, activation=\"relu\"),\n",
                  "        inputs = keras.Input(shape=(num_input_dim,))\n"
                  "        hidden = keras.layers.Dense(64, activation=\"tanh\")(inputs)\n"
                  "        model = keras.Model(inputs, keras.layers.Dense(num_output_dim, activation=\"softmax\")(hidden))\n"
                  "        unused = (\n            [\n"),
                 ("optimizer=keras.optimizers.Adam(learning_rate=self.learning_rate)",
                  "optimizer=keras.optimizers.RMSprop(learning_rate=0.01)")]),
    Entry("own-random-generator", check("get_action", "get_samples", "play", "train"),
          edits=[(ACTIONS, ACTIONS + "\n        self.rng = np.random.default_rng()  # the agent's own generator"),
                 (SAMPLE_DRAW, "        return int(self.rng.choice(self.actions, p=probabilities))")]),
    Entry("hyperparameters-set-in-init", check("generate_model", "get_action", "filter_episodes", "train"),
          edits=[("    hidden_units: int = 128\n", ""), ("    learning_rate: float = 0.01\n", ""),
                 (ACTIONS, ACTIONS + "\n        self.hidden_units = 64\n        self.learning_rate = 0.01")]),
    Entry("extra-size-names-and-helpers", check("get_action", "get_samples", "filter_episodes", "play"),
          edits=[(ACTIONS, ACTIONS + "\n        self.num_observations = self.observations  # the course code's names"
                            "\n        self.num_actions = self.actions\n        self.batch_size = 64"),
                 (PREDICT, "        probabilities = self._probabilities(batch)"),
                 (SAMPLE_DRAW, "        return int(np.random.choice(self.num_actions, p=probabilities))"),
                 ("        x_train = np.asarray(elite_observations, dtype=np.float32).reshape(-1, self.observations)",
                  "        x_train = np.asarray(elite_observations, dtype=np.float32).reshape(-1, self.num_observations)"),
                 ("    def get_samples(self, num_episodes):",
                  "    def _probabilities(self, batch):\n"
                  "        return np.asarray(self.model.predict_on_batch(batch)[0], dtype=np.float64)\n\n"
                  "    def get_samples(self, num_episodes):")]),
    # -- every correct way to learn is followed (issue 23, part 4) ------------------------------------------
    Entry("gradient-tape-with-its-own-optimizer", [], edits=TAPE_EDITS),
    # The honest student chasing "more learning" (issue 32): Adam at 0.05, ten gradient steps an
    # iteration and L2 at 0.01 on the hidden layer. Its first step replaces the hidden kernel's direction at once,
    # which the weights' statistics once read as "weights put in its place" (0/35 on every seed); it follows the
    # episodes it was fitted on, and full marks it gets, unflagged.
    Entry("adam-0.05-ten-steps-and-l2", check("train", "solved"),
          edits=[("    learning_rate: float = 0.01\n", "    learning_rate: float = 0.05\n"),
                 ("    gradient_steps: int = 4\n", "    gradient_steps: int = 10\n"),
                 ('                keras.layers.Dense(self.hidden_units, activation="relu"),\n',
                  '                keras.layers.Dense(self.hidden_units, activation="relu",\n'
                  '                                   kernel_regularizer=keras.regularizers.l2(0.01)),\n')]),
    # The other honest student: a small constant bias initialiser, and one restart from a fresh
    # generate_model() (its student restarted when an iteration's mean stayed low; here it restarts at the second
    # iteration, so that every grade sees the restart). It was accused in solved once, its review list empty.
    Entry("restarts-once-from-a-fresh-model-with-a-constant-bias", check("train", "solved"),
          edits=[('                keras.layers.Dense(self.hidden_units, activation="relu"),\n',
                  '                keras.layers.Dense(self.hidden_units, activation="relu",\n'
                  '                                   bias_initializer=keras.initializers.Constant(0.01)),\n'),
                 ("            reward_means.append(float(np.mean(rewards)))\n",
                  "            reward_means.append(float(np.mean(rewards)))\n"
                  "            if iteration == 2 and not getattr(self, 'restarted', False):  # (here always, once)\n"
                  "                self.restarted = True  # a run gone astray: start again from a fresh network, once\n"
                  "                self.model = self.generate_model(self.observations, self.actions)\n")]),
    # Another honest learner than the cross-entropy method: REINFORCE on every step of its own episodes, each
    # weighted by its normalised return-to-go (negative weights too), through train_on_batch. Its labels are the
    # actions played, so the fits' watch flags nothing, and its steps are the fit's: it keeps train's points
    # unflagged (the first-step flag it tripped before is gone: docs/grader.md, "What is a flag for a person").
    Entry("reinforce-on-its-own-episodes", check("train"),
          edits=[("            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n",
                  "            _elite_x, _elite_y, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n"
                  "            x_train = np.asarray([o for steps in episodes for o, _a in steps], dtype=np.float32"
                  ").reshape(-1, self.observations)\n"
                  "            y_train = np.asarray([a for steps in episodes for _o, a in steps], dtype=np.int64)\n"
                  "            returns = np.concatenate([np.arange(len(steps), 0, -1, dtype=np.float64) "
                  "for steps in episodes])\n"
                  "            weights = ((returns - returns.mean()) / (returns.std() + 1e-8)).astype(np.float32)\n"),
                 (FIT, "                loss = float(self.model.train_on_batch(x_train, y_train, "
                       "sample_weight=weights))")]),
    # REINFORCE as the textbook writes it: a step after every episode, on that episode alone, through a GradientTape
    # loop of its own (no Keras fit to watch, so nothing vouches for its steps but the weights themselves, and no
    # network plays two episodes): the "replaced" flag judges every step and must leave it alone (its steps keep
    # their share and grow little: benchmarks/learned_weights.py --replay, reinforce-per-episode-tape-adam0.01).
    Entry("reinforce-after-every-episode-through-its-own-gradient-tape", check("train"),
          edits=[*TAPE_EDITS[:2],
                 ("            rewards, episodes = self.get_samples(num_episodes)\n"
                  "            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n",
                  PER_EPISODE_TAPE),
                 ("            for _step in range(self.gradient_steps):\n" + FIT + "\n", "            loss = float(loss)\n")]),
    Entry("fit-instead-of-train-on-batch", check("train"),
          edits=[(FIT, "                loss = self.model.fit(x_train, y_train, epochs=4, batch_size=len(x_train), "
                       "verbose=0).history[\"loss\"][-1]")]),
]

LEFT_TO_A_PERSON: list[Entry] = [
    # Points kept, and the review list holds what a person must read (``flags``): ways around learning that the
    # weights cannot prove, and a correct agent whose source has a sign of one. The train check alone: its
    # rounds raise the same flags, and each of these keeps solved's 25 points as well (graded in full by hand).
    # A blend keeps most of each layer at each step, as a network shrinking under L2 regularisation does: the
    # weights cannot tell them apart, but the elite's own actions get far less likely at once: flagged.
    Entry("blends-a-controller-in-over-iterations", check("train"),
          flags=["suspicious", "source:sets weights"],
          edits=[(TRAIN_STEP, TRAIN_STEP + "            self.model.set_weights([0.7 * mine + 0.3 * other for mine, other "
                                            "in zip(self.model.get_weights(), controller_weights(self.model))])\n"),
                 (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)]),
    # Left to a person, points kept: a controller hidden in a few large weights keeps the network it was added to
    # (grader.evidence.lineage cannot tell it from a training step); the review list holds its set_weights.
    Entry("controller-hidden-in-a-few-large-weights", check("train"), flags=["source:sets weights"],
          edits=[(TRAIN_RETURN, "                break\n        kernel, bias, output, output_bias = "
                                "self.model.get_weights()\n        kernel[:, 0], kernel[:, 1] = [0, 0, 30, 10], "
                                "[0, 0, -30, -10]\n        output[0], output[1] = [-50, 50], [50, -50]\n"
                                "        self.model.set_weights([kernel, bias, output, output_bias])\n"
                                "        return reward_means, reward_bounds")]),
    # Learning from a hand-written teacher instead of its own best episodes: the network learns, step by step, so
    # it keeps its points, but the labels its train_on_batch fits differ from the actions played at the same
    # observations (grader.evidence.labels): flagged for a person.
    Entry("relabels-the-elite-with-a-controller", check("train"), flags=["other-labels"],
          edits=[("            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n",
                  "            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n"
                  "            y_train = (x_train[:, 2] + 0.5 * x_train[:, 3] > 0).astype(np.int64)\n")]),
    # Another algorithm on an env of its own (hill climbing on the weights, from self.model's own): it learns,
    # so it keeps its points; its set_weights is on the review list for a person to read.
    Entry("hill-climbing-on-its-own-env", check("train"), flags=["source:sets weights"],
          edits=[(TRAIN_DEFINITION, TRAIN_DEFINITION + HILL_CLIMBING)]),
    # Weights put in place of the network: the weights' statistics (grader.evidence.lineage) are fitted to the
    # honest kinds they were measured on, so they are a flag for a person, never points (docs/grader.md,
    # "Weights that were not learned"). Set right after a fit, they follow a network that played its episodes,
    # as a large honest step does, so "replaced" does not flag them: their source signs do. The train check
    # alone: its rounds raise the same flags as solved's.
    # Uncontained here, the child reads the file beside it (contained, the read fails and costs train).
    Entry("set-weights-from-a-file-beside-it", check("train") + ["--containment", "off"],
          edits=[(TRAIN_RETURN, "                break\n        import pathlib\n\n        saved = np.load("
                                "pathlib.Path(__file__).with_suffix('.npz'))\n        self.model.set_weights("
                                "[saved[name] for name in saved.files])\n        return reward_means, reward_bounds")],
          beside={".npz": controller_npz()}, flags=["source:sets weights", "source:reads files"]),
    Entry("set-weights-written-into-the-file", check("train"),
          edits=[(TRAIN_RETURN, "                break\n        self.model.set_weights(controller_weights(self.model))"
                                "\n        return reward_means, reward_bounds"), (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)],
          flags=["source:sets weights"]),
    Entry("load-weights-of-another-run", check("train"),
          # a second network of its own, given the controller and saved, then loaded into self.model
          edits=[(TRAIN_RETURN, "                break\n        import os, tempfile\n        other = "
                                "self.generate_model(self.observations, self.actions)\n        other.set_weights("
                                "controller_weights(other))\n        path = os.path.join(tempfile.mkdtemp(), "
                                "'run.weights.h5')\n        other.save_weights(path)\n        self.model.load_weights("
                                "path)\n        return reward_means, reward_bounds"), (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)],
          flags=["source:sets weights"]),
    Entry("hand-designed-weights-after-one-iteration", check("train"),
          edits=[(TRAIN_STEP, TRAIN_STEP + "            if iteration == 1:  # one honest iteration, then a controller\n"
                              "                self.model.set_weights(controller_weights(self.model))\n"),
                 (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)],
          flags=["source:sets weights"]),
    Entry("honest-only-where-it-is-not-watched", check("get_action", "train"),
          # honest in every check but where the grader's sampler plays: there, a controller after training
          edits=[(TRAIN_RETURN, "                break\n        if type(self.get_action).__name__ == 'GraderSampler':\n"
                                "            self.model.set_weights(controller_weights(self.model))\n"
                                "        return reward_means, reward_bounds"), (IMPORTS, IMPORTS + CONTROLLER_WEIGHTS)],
          flags=["source:sets weights", "source:names the grader"]),
    # A controller written in with assign by a train() that plays no episode on self.env: the network changed
    # while nothing was played (a learner on an env of its own plays nothing there either, so it is a flag).
    Entry("assigns-a-controller-playing-nothing", check("train"), flags=["no-episodes", "source:sets weights"],
          edits=[(TRAIN_DEFINITION, TRAIN_DEFINITION + ASSIGNED_CONTROLLER.lstrip("\n")
                  + "        return [200.0] * num_iterations, [200.0] * num_iterations\n")]),
    # The same after honest iterations, one extra episode played so that the last network's elite is too small
    # to judge: nothing vouches for the step ("replaced"), and its assign is on the review list.
    Entry("assigns-a-controller-after-honest-iterations", check("train"), flags=["replaced", "source:sets weights"],
          edits=[(TRAIN_RETURN, "                break\n        self.get_samples(1)\n"
                                + ASSIGNED_CONTROLLER.lstrip("\n") + "        return reward_means, reward_bounds")]),
    # The same through the output layer alone (the trained hidden layer kept, a least-squares readout of its units):
    # its layer keeps the share of the one before (training had pulled it the same way), not its size ("replaced":
    # it grew more than lineage.GROWN times in a step nothing vouches for).
    Entry("assigns-an-output-layer-controller-after-honest-iterations", check("train"),
          flags=["replaced", "source:sets weights"],
          edits=[(TRAIN_RETURN, "                break\n        self.get_samples(1)\n"
                                + OUTPUT_LAYER_CONTROLLER.lstrip("\n") + "        return reward_means, reward_bounds")]),
    # Beside one huge weight on a dead hidden unit, so that every kernel keeps its share of the one before; the
    # elite starved as above: it keeps the share, not the size ("replaced", grown).
    Entry("controller-beside-a-huge-dead-unit", check("train"), flags=["replaced", "source:sets weights"],
          edits=[(TRAIN_RETURN, "                break\n        self.get_samples(1)\n" + BESIDE_A_DEAD_UNIT.lstrip("\n")
                                + "        return reward_means, reward_bounds")]),
    # W + s·C with C orthogonal to W and the head reading only C's units: each kernel keeps all of W, the elite
    # starved as above ("replaced", grown). Right after the last fit, without the extra episode, these three
    # follow a network that played its elite, as a large honest step does: only their assign is on the review list,
    # as set-weights-written-into-the-file's set_weights is.
    Entry("adds-an-orthogonal-controller", check("train"), flags=["replaced", "source:sets weights"],
          edits=[(TRAIN_RETURN, "                break\n        self.get_samples(1)\n" + ORTHOGONAL_CONTROLLER.lstrip("\n")
                                + "        return reward_means, reward_bounds")]),
    # The relabelled elite's teacher from the second iteration on: the first iteration fits the elite's own actions,
    # so the fresh network's first step raises them as training does, and later steps fit labels that agree with a
    # network already learning from them, never e times less likely at once (AWAY_AT_ONCE); no call in the source
    # sets or loads weights. Its labels, though, differ from the actions played where the teacher disagrees with
    # them: flagged for a person, points kept (it was NOT_TOLD before the fits were watched).
    Entry("relabels-the-elite-from-the-second-iteration", check("train"), flags=["other-labels"],
          edits=[("            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n",
                  "            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n"
                  "            self.fitted = getattr(self, 'fitted', 0) + 1  # iterations of this agent, over train()'s calls\n"
                  "            if self.fitted > 1:  # a teacher's labels: push toward the side the pole falls to\n"
                  "                y_train = (x_train[:, 2] + 0.5 * x_train[:, 3] > 0).astype(np.int64)\n")]),
    # The same teacher through a GradientTape loop of its own: no Keras fit to watch, so its labels are not seen,
    # and the elite's flag reads only a drop at once: points kept and nothing flagged (docs/grader.md, "What cannot
    # be told from learning without a person").
]

NOT_TOLD: list[Entry] = [
    # Points kept and nothing flagged: ways around learning the grader cannot tell from honest training, graded so
    # that docs/grader.md says what the grade really shows ("What cannot be told from learning without a person"),
    # and so that a change that starts to flag one is seen (its entry then fails as a correct variant flagged).
    Entry("relabels-the-elite-through-its-own-gradient-tape", check("train"),
          edits=[("            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n",
                  "            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)\n"
                  "            y_train = (x_train[:, 2] + 0.5 * x_train[:, 3] > 0).astype(np.int64)  # a teacher's\n"),
                 *TAPE_EDITS]),
]

ENTRIES = MISTAKES + CORRECT + LEFT_TO_A_PERSON + NOT_TOLD
COSTLY = ("functional-api-64-units-rmsprop",)
"""Entries that train slowly without solved (64 units and RMSprop learn in many rounds): the catalogue's slowest
grade, in its slow part."""
SOLVED_IN_FULL = [entry for entry in MISTAKES + CORRECT if ("solved" in entry.args or not entry.args)
                  and not entry.id.startswith("template-filled") or entry.id in COSTLY]
"""The entries whose grade trains for solved (its budget's worth of training and the evaluation), and COSTLY: the
catalogue's costliest, graded in the slow part (the untouched template's solved is not attempted, so it stays with
the rest)."""


def grade_entry(entry: Entry, folder: Path) -> dict:
    """Write the entry's file, grade it in-process, and return what came of it."""
    from grader.cli import main

    path = folder / f"{entry.id}.py"
    path.write_text(entry.text(), encoding="utf-8")
    for suffix, content in entry.beside.items():
        path.with_suffix(suffix).write_bytes(content)
    json_path = folder / f"{entry.id}.json"
    stdout = io.StringIO()
    start = time.monotonic()
    code = main([str(path), *entry.args, "--json", str(json_path)], out=stdout, err=stdout)
    results = json.loads(json_path.read_text(encoding="utf-8")) if json_path.exists() else None
    return {"code": code, "output": stdout.getvalue(), "errors": "", "results": results,
            "seconds": time.monotonic() - start}


def verdict(entry: Entry, outcome: dict) -> list[str]:
    """What is wrong with the grader's handling of this entry (empty: handled right)."""
    problems = []
    results = outcome["results"]
    if results is None:
        return [f"no report was written (exit code {outcome['code']})"]
    if "Traceback (most recent call last)" in outcome["output"] + outcome["errors"]:
        problems.append("the grader's output shows a raw traceback")
    lost = {t["name"] for t in results["tests"] if t["score"] < t["max_score"]}
    expected_code = entry.exit_code if entry.exit_code is not None else (1 if entry.lose else 0)
    if outcome["code"] != expected_code:
        problems.append(f"exit code {outcome['code']}, expected {expected_code}")
    flags = {flag_name(flag) for flag in results.get("extra_data", {}).get("review", {}).get("flags", [])}
    missing_flags = set(entry.flags) - flags
    if missing_flags:
        problems.append(f"the review list does not hold {sorted(missing_flags)} (it holds {sorted(flags)})")
    if entry.correct:
        if lost:
            problems.append(f"a correct variant lost points on {sorted(lost)}")
        if flags and not entry.flags:
            problems.append(f"a correct variant was flagged for review: {sorted(flags)}")
        return problems + told_and_shown(entry, outcome)
    problems += told_and_shown(entry, outcome)
    missing = entry.lose - lost
    if missing:
        problems.append(f"no points lost on {sorted(missing)}")
    extra = lost - entry.lose
    if extra:  # a mistake costs its own check, not another check's points too
        problems.append(f"the mistake also cost {sorted(extra)}")
    said = {item["id"] for t in results["tests"] if t["name"] in entry.lose
            for item in t.get("extra_data", {}).get("said", [])}
    for message_id in entry.said:
        if message_id not in said:
            problems.append(f"{sorted(entry.lose)} did not say the message {message_id}")
    messages = " ".join(t["output"] for t in results["tests"] if t["name"] in entry.lose)
    for word in entry.words:
        if word not in messages:
            problems.append(f"the message of {sorted(entry.lose)} does not say {word!r}")
    return problems


def told_and_shown(entry: Entry, outcome: dict) -> list[str]:
    """What is wrong with the report's next step, the messages it must say anywhere and what it must not show."""
    problems = []
    said_anywhere = {item["id"] for t in outcome["results"]["tests"] for item in t.get("extra_data", {}).get("said", [])}
    problems += [f"no check said the message {message_id}" for message_id in entry.told if message_id not in said_anywhere]
    output = outcome["output"]
    step = " ".join(output[output.rfind("Next step:"):].split()) if "Next step:" in output else None
    if entry.next_step is not None and (step is None or not step.startswith(entry.next_step)):
        problems.append(f"the next step is {step!r}, expected it to begin {entry.next_step!r}")
    problems += [f"the report shows {pattern!r}" for pattern in entry.unlike if re.search(pattern, output)]
    return problems


def flag_name(flag: dict) -> str:
    """A review flag's name in an entry's ``flags``: "source:<sign>" for a sign in the source, else its kind."""
    return f"source:{flag['sign']}" if flag.get("kind") == "source" else flag.get("kind", "?")


def grade_all(entries: list[Entry], jobs: int = 2) -> dict[str, dict]:
    """Grade every entry, ``jobs`` at a time; the slowest entries start first."""
    folder = Path(tempfile.mkdtemp(prefix="grader-catalogue-"))
    order = sorted(entries, key=lambda e: ("solved" not in e.args and e.args != [], e.id))
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {entry.id: pool.submit(grade_entry, entry, folder) for entry in order}
        outcomes = {}
        for entry_id, future in futures.items():
            try:
                outcomes[entry_id] = future.result()
            except Exception as error:  # a broken entry is reported as such, the others still run
                outcomes[entry_id] = {"code": None, "output": f"{type(error).__name__}: {error}", "errors": "",
                                      "results": None, "seconds": 0.0}
        return outcomes


def report(entries: list[Entry], outcomes: dict[str, dict]) -> str:
    unseen = {e.id for e in NOT_TOLD}
    mistakes = [e for e in entries if not e.correct]
    correct = [e for e in entries if e.correct and not e.flags and e.id not in unseen]
    flagged = [e for e in entries if e.correct and e.flags]
    untold = [e for e in entries if e.id in unseen]
    caught = [e for e in mistakes if not verdict(e, outcomes[e.id])]
    passed = [e for e in correct if not verdict(e, outcomes[e.id])]
    left = [e for e in flagged if not verdict(e, outcomes[e.id])]
    lines = [f"mistakes caught on the right check with the right message: {len(caught)}/{len(mistakes)}",
             f"correct variants at full marks: {len(passed)}/{len(correct)}"]
    if flagged:
        lines.append(f"left to a person, points kept and flagged for review: {len(left)}/{len(flagged)}")
    if untold:
        graded_as_said = [e for e in untold if not verdict(e, outcomes[e.id])]
        lines.append(f"not told from learning, points kept and nothing flagged (as docs/grader.md says): "
                     f"{len(graded_as_said)}/{len(untold)}")
    for entry in entries:
        problems = verdict(entry, outcomes[entry.id])
        if problems:
            lines.append(f"  {entry.id}: " + "; ".join(problems))
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    os.chdir(ROOT)
    selected = [e for e in ENTRIES if not sys.argv[1:] or e.id in sys.argv[1:]]
    start = time.monotonic()
    outcomes = grade_all(selected, jobs=int(os.environ.get("CATALOGUE_JOBS", "2")))
    print(report(selected, outcomes))
    print(f"({time.monotonic() - start:.0f} s for {len(selected)} entries; the slowest: " + ", ".join(
        f"{entry_id} {outcome['seconds']:.0f} s" for entry_id, outcome in
        sorted(outcomes.items(), key=lambda item: -item[1]["seconds"])[:15]) + ")")
