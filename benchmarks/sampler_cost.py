"""What the grader's sampler costs per get_action call while train() runs, by how it sees new weights.

    python benchmarks/sampler_cost.py [--episodes 200]

The sampler (grader/checks/trainee.py, GraderSampler) draws every action of
train() from the agent's network. It must see the network as it is now,
however its weights changed; the ways to know compared here, on the
solution's network (4-128-2) playing CartPole-v0 episodes on a
RecordEpisodeStatistics env, as train() plays them:

- per episode (the grader's rule): the weights are read at each reset of the env;
- per call: the weights are read at every call;
- optimizer steps (the old rule): read when model.optimizer.iterations moves, which a GradientTape loop with
  an optimizer of its own never moves.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from grader.checks.trainee import GraderSampler  # noqa: E402
from kitcore.envs import ENV_ID, make_env  # noqa: E402
from kitcore.policy import policy_of  # noqa: E402


class EveryCall(GraderSampler):
    def stale(self, model, steps):
        return True


class OptimizerSteps(GraderSampler):
    def stale(self, model, steps):
        optimizer_steps = int(model.optimizer.iterations.numpy())
        stale = self.kept is None or self.kept[0] is not model or getattr(self, "seen", None) != optimizer_steps
        self.seen = optimizer_steps
        return stale


def per_call(sampler_class, agent, env, episodes: int) -> tuple[float, int]:
    sampler = sampler_class(agent, np.random.default_rng(0), env)
    calls = 0
    start = time.perf_counter()
    for episode in range(episodes):
        observation, _info = env.reset(seed=episode)
        while True:
            observation, _reward, terminated, truncated, _info = env.step(sampler(observation))
            calls += 1
            if terminated or truncated:
                break
    return (time.perf_counter() - start) / calls, calls


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args(argv)
    import keras

    class Agent:
        pass

    agent = Agent()
    agent.model = keras.Sequential([keras.Input((4,)), keras.layers.Dense(128, activation="relu"),
                                    keras.layers.Dense(2, activation="softmax")])
    agent.model.compile(optimizer=keras.optimizers.Adam(0.01), loss="sparse_categorical_crossentropy")
    agent.model.train_on_batch(np.zeros((8, 4), np.float32), np.zeros(8, np.int64))
    env = gym.wrappers.RecordEpisodeStatistics(make_env(ENV_ID))
    policy = policy_of(agent.model)
    x = np.zeros((1, 4), np.float32)
    start = time.perf_counter()
    for _ in range(2000):
        policy(x)
    forward = (time.perf_counter() - start) / 2000
    start = time.perf_counter()
    for _ in range(500):
        policy_of(agent.model)
    reading = (time.perf_counter() - start) / 500
    print(f"{ENV_ID}, {args.episodes} episodes per rule; the NumPy forward pass {forward * 1e3:.3f} ms, reading the "
          f"weights {reading * 1e3:.3f} ms")
    print(f"{'rule':<34}{'ms per call':>12}{'calls':>8}")
    for name, sampler_class in (("per episode (the grader's)", GraderSampler), ("per call", EveryCall),
                                ("optimizer steps (the old rule)", OptimizerSteps)):
        seconds, calls = per_call(sampler_class, agent, env, args.episodes)
        print(f"{name:<34}{seconds * 1e3:>12.3f}{calls:>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
