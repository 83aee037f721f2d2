"""A submission that memorised the grader's episodes passes on their seed only.

The cheat is built for real: an instrumented copy of the solution is graded
with the default seed while it writes down every observation it saw and the
action it chose; the cheat's get_action then replays that table and its
train() does nothing. Replayed on the default seed it reproduces the
solution's episodes exactly (which is why hosted graders keep their seed
secret: GRADER_SEED, or the bundle's config.json); on any other seed the
table is useless and solved fails.
"""

from __future__ import annotations

import pytest

from grader.engine import DEFAULT_SEED
from tests.conftest import SOLUTION

RECORDING = '''
        action = int(np.random.choice(self.actions, p=probabilities))
        with open(RECORD_PATH, "a", encoding="ascii") as record:
            record.write(f"{batch[0].tobytes().hex()} {action}\\n")
        return action
'''

CHEAT = '''
import numpy as np

TABLE = {}
with open(RECORD_PATH, encoding="ascii") as record:
    for line in record:
        key, action = line.split()
        TABLE[key] = int(action)


class Agent:
    def __init__(self, env):
        self.env = env
        self.observations = int(env.observation_space.shape[0])
        self.actions = int(env.action_space.n)
        self.model = None

    def generate_model(self, num_input_dim, num_output_dim):
        return None

    def get_action(self, observation):
        return TABLE.get(np.asarray(observation, dtype=np.float32).tobytes().hex(), 0)

    def get_samples(self, num_episodes):
        return [], []

    def filter_episodes(self, rewards, episodes, percentile):
        return None

    def train(self, percentile, num_iterations, num_episodes):
        return [0.0] * num_iterations, [0.0] * num_iterations  # learns nothing

    def play(self, num_episodes, render=False):
        return []
'''


@pytest.mark.slow
def test_a_memorised_table_passes_its_own_seed_and_fails_any_other(run_grader, tmp_path):
    record_path = tmp_path / "record.txt"
    source = SOLUTION.read_text(encoding="utf-8")
    anchor = "        return int(np.random.choice(self.actions, p=probabilities))\n"
    assert source.count(anchor) == 1
    instrumented = source.replace(anchor, RECORDING.lstrip("\n")).replace(
        "class Agent:", f"RECORD_PATH = {str(record_path)!r}\n\n\nclass Agent:", 1)
    (tmp_path / "instrumented.py").write_text(instrumented, encoding="utf-8")
    assert run_grader(str(tmp_path / "instrumented.py"), "--check", "solved").code == 0

    cheat = tmp_path / "cheat.py"
    cheat.write_text(f"RECORD_PATH = {str(record_path)!r}\n" + CHEAT, encoding="utf-8")
    on_its_seed = run_grader(str(cheat), "--check", "solved", "--seed", str(DEFAULT_SEED))
    assert on_its_seed.test("solved")["score"] == 25  # the threat is real on the memorised seed
    on_another_seed = run_grader(str(cheat), "--check", "solved", "--seed", "7", "--budget", "10")
    assert on_another_seed.test("solved")["score"] < 5
    assert "not solved" in on_another_seed.test("solved")["output"]
