"""How well an untrained network plays CartPole-v0: where the grader's bar for "balances before training" comes from.

The train and solved checks measure each fresh agent before its first
train(): 10 of the grader's episodes, actions drawn from the network's
probabilities. A network straight from Keras' default initialisation (Glorot
uniform kernels, zero biases) gives probabilities close to 1/2 for every
CartPole observation, so it plays about like random actions. This script
measures that distribution over many initialisations and the network sizes a
student is likely to choose, exactly as the grader measures one agent (the
mean of 10 episodes, sampled actions), and prints the table in benchmarks/README.md:

    python benchmarks/fresh_networks.py                  # 50,000 networks per row: 31 minutes here (beside other work)
    python benchmarks/fresh_networks.py --networks 2000  # a quick look: 47 s

The forward pass and the initialisers are written out in NumPy, so that a
million episodes take minutes (Keras' Dense: kernel @ x + bias; Glorot
uniform: limit sqrt(6 / (fan_in + fan_out)); He uniform: sqrt(6 / fan_in)),
and the episodes are gymnasium's own vectorised CartPole with v0's 200-step
limit.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from grader.checks.training import FRESH_BAR, FRESH_EPISODES  # noqa: E402

NETWORKS = [
    # (label, hidden layer sizes, activation, initialiser)
    ("128 relu (the kit's)", [128], "relu", "glorot"),
    ("8 relu", [8], "relu", "glorot"),
    ("32 relu", [32], "relu", "glorot"),
    ("256 relu", [256], "relu", "glorot"),
    ("512 relu", [512], "relu", "glorot"),
    ("64-64 relu", [64, 64], "relu", "glorot"),
    ("128-128 relu", [128, 128], "relu", "glorot"),
    ("128 tanh", [128], "tanh", "glorot"),
    ("128 relu, He uniform", [128], "relu", "he"),
    ("no hidden layer", [], "relu", "glorot"),
]
ACTIVATIONS = {"relu": lambda x: np.maximum(x, 0.0), "tanh": np.tanh}


def initial_kernels(rng: np.random.Generator, count: int, sizes: list[int], initialiser: str) -> list[np.ndarray]:
    """``count`` networks' kernels, layer by layer: (count, fan_in, fan_out) each; the biases start at zero."""
    kernels = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        limit = np.sqrt(6.0 / (fan_in + fan_out)) if initialiser == "glorot" else np.sqrt(6.0 / fan_in)
        kernels.append(rng.uniform(-limit, limit, size=(count, fan_in, fan_out)).astype(np.float32))
    return kernels


def fresh_means(rng: np.random.Generator, count: int, hidden: list[int], activation: str, initialiser: str,
                episodes: int) -> np.ndarray:
    """For ``count`` fresh networks, the mean total of ``episodes`` episodes each, actions sampled."""
    kernels = initial_kernels(rng, count, [4, *hidden, 2], initialiser)
    env = CartPoleVectorEnv(num_envs=count * episodes, max_episode_steps=200)
    observations, _ = env.reset(seed=int(rng.integers(2**31)))
    totals = np.zeros(count * episodes)
    running = np.ones(count * episodes, dtype=bool)
    while running.any():
        values = observations.reshape(count, episodes, 4)
        for index, kernel in enumerate(kernels):
            values = np.einsum("nek,nkh->neh", values, kernel)
            if index < len(kernels) - 1:
                values = ACTIVATIONS[activation](values)
        scores = values.reshape(-1, 2)
        probability_1 = 1.0 / (1.0 + np.exp(scores[:, 0] - scores[:, 1]))  # softmax of two scores
        actions = (rng.random(len(scores)) < probability_1).astype(np.int64)
        observations, rewards, terminated, truncated, _ = env.step(actions)
        totals += rewards * running
        running &= ~(terminated | truncated)
    env.close()
    return totals.reshape(count, episodes).mean(axis=1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--networks", type=int, default=50_000, help="fresh networks per row (default 50,000)")
    parser.add_argument("--chunk", type=int, default=5_000, help="networks played at once (memory)")
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    rng = np.random.default_rng(arguments.seed)
    print(f"Mean of {FRESH_EPISODES} episodes of one fresh network, {arguments.networks:,} networks per row; "
          f"the grader's bar is {FRESH_BAR:g}.\n")
    print("| network | mean | std | 99th percentile | 99.99th percentile | highest | above the bar |")
    print("|---|---|---|---|---|---|---|")
    start = time.monotonic()
    everything = []
    for label, hidden, activation, initialiser in NETWORKS:
        means = np.concatenate([
            fresh_means(rng, min(arguments.chunk, arguments.networks - done), hidden, activation, initialiser,
                        FRESH_EPISODES)
            for done in range(0, arguments.networks, arguments.chunk)])
        everything.append(means)
        above = int((means > FRESH_BAR).sum())
        print(f"| {label} | {means.mean():.1f} | {means.std():.1f} | {np.percentile(means, 99):.1f} | "
              f"{np.percentile(means, 99.99):.1f} | {means.max():.1f} | {above} of {len(means):,} |", flush=True)
    total = sum(len(m) for m in everything)
    above = sum(int((m > FRESH_BAR).sum()) for m in everything)
    print(f"\nAll rows: {above} of {total:,} fresh networks above {FRESH_BAR:g} ({time.monotonic() - start:.0f} s).")
    if above == 0:
        print(f"None above: the chance that one fresh network of a row is flagged is below {3 / arguments.networks:.1g} "
              f"with 95% confidence (the rule of three, 3/{arguments.networks:,}).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
