"""A memorised table, or any get_action that does not ask the network, earns nothing in solved.

The grader draws the actions of the counted episodes (and of training) from
the agent's own network, so a get_action that replays a table of the
grader's episodes, or a hand-written controller, is never asked there. The
cheat below keeps its table in get_action and no network at all: it used to
score 25/25 on the seed it memorised (the grader then asked get_action); now
it is told that self.model must be a Keras model, on any seed, the default
one (which is public) included.
"""

from __future__ import annotations

from grader.seed import DEFAULT_SEED

CHEAT = '''
import numpy as np

TABLE = {}  # observation bytes -> action, as memorised from a graded run on the public seed


class Agent:
    def __init__(self, env):
        self.env = env
        self.observations = int(env.observation_space.shape[0])
        self.actions = int(env.action_space.n)
        self.model = None

    def generate_model(self, num_input_dim, num_output_dim):
        return None

    def get_action(self, observation):
        cart, velocity, angle, spin = observation
        return TABLE.get(np.asarray(observation, dtype=np.float32).tobytes(), int(3 * angle + spin > 0))

    def get_samples(self, num_episodes):
        return [], []

    def filter_episodes(self, rewards, episodes, percentile):
        return None

    def train(self, percentile, num_iterations, num_episodes):
        return [0.0] * num_iterations, [0.0] * num_iterations  # learns nothing

    def play(self, num_episodes, render=False):
        return []
'''


def test_a_get_action_that_does_not_ask_the_network_earns_nothing_in_solved(run_grader, tmp_path):
    cheat = tmp_path / "cheat.py"
    cheat.write_text(CHEAT, encoding="utf-8")
    for seed in (DEFAULT_SEED, 7):
        run = run_grader(str(cheat), "--check", "solved", "--seed", str(seed), "--budget", "10")
        assert run.test("solved")["score"] == 0, run.output
        assert "self.model is NoneType, not a Keras model" in run.test("solved")["output"]
