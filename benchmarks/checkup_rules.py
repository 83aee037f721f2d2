"""When should the solved check stop training? Check-up rules measured on real training runs.

    python benchmarks/checkup_rules.py                    # 24 runs of the solution, 16 of a textbook agent
    python benchmarks/checkup_rules.py --runs 4           # a quick look

The grader trains a submission in rounds of train(percentile=70,
num_iterations=5, num_episodes=16), plays a check-up after each round, and
once one passes plays the 100 final episodes that are scored (195 or more:
full points). A check-up that passes too easily stops a correct agent while
it still drops an episode now and then, and it loses points in the final; one
that is too strict costs training time.

This script records training runs one iteration at a time (16 episodes in
lockstep on a vector env, so many runs fit in minutes) and after every
iteration plays 200 "final" and 100 "check-up" episodes with the policy as it
is. Each rule is then replayed on the recorded runs: the steps it costs
(training, check-ups, the final) and, at the iteration where it stops, the
chance that 100 final episodes average below 195 (resampled from the 200).
Two agents: the kit's solution, and a textbook one (Adam 0.01, one
``model.fit`` epoch of batch 32 per iteration) that learns more slowly.
Runs are cached in ``--cache`` so the table can be recomputed at once.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")

from grader.checks.solved import SOLVED_CHECKUP  # noqa: E402
from grader.checks.training import SOLVED_BAR, STALL_ROUNDS, TRAIN_SETTINGS  # noqa: E402

# The grader's rounds: train(percentile=70, num_iterations=5, num_episodes=16).
ROUND, EPISODES, PERCENTILE = (TRAIN_SETTINGS[key] for key in ("num_iterations", "num_episodes", "percentile"))
FINAL, CHECKUP = 200, 100
ITERATIONS = {"solution": 70, "textbook": 100}
RULES = {
    "10 at 195, twice in a row (the grader until 2026-12)": [[(10, 195.0)], [(10, 195.0)]],
    "10 at 195, once": [[(10, 195.0)]],
    "20 at 199": [[(20, 199.0)]],
    "10 at 198, then the 40 at 199": [[(10, 198.0), (30, 199.0)]],
    "10 at 198, then the 40 at 199; twice in a row": [[(10, 198.0), (30, 199.0)]] * 2,
    "10 at 198, then the 40 at 199, then the 80 at 199": [SOLVED_CHECKUP],
    "10 at 198, then the 40 at 199, then the 100 at 199": [[(10, 198.0), (30, 199.0), (60, 199.0)]],
}
"""A rule: the check-ups that must pass in consecutive rounds; each is stages of (episodes, bar on the mean so far)."""
GRADER_RULE = "10 at 198, then the 40 at 199, then the 80 at 199"
"""The grader's check-up (grader/checks/solved.py), which it plays with its stall stop."""


def record_run(agent_name: str, seed: int, iterations: int) -> list[dict]:
    """One training run: per iteration, the training batch's mean and the policy's episodes afterwards."""
    import gymnasium as gym
    import keras

    from agent_solution import Agent
    from kitcore.envs import ENV_ID, make_env
    from kitcore.policy import policy_of, sample_actions
    from teaching.lockstep import live_agent_class

    Solution = live_agent_class(Agent, hidden_units=Agent.hidden_units, learning_rate=Agent.learning_rate)

    class Textbook(live_agent_class(Agent, hidden_units=Agent.hidden_units, learning_rate=0.01)):
        def train(self, percentile, num_iterations, num_episodes):
            reward_means, reward_bounds = [], []
            for _ in range(num_iterations):
                rewards, episodes = self.get_samples(num_episodes)
                x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)
                self.model.fit(x_train, y_train, epochs=1, batch_size=32, verbose=0)
                reward_means.append(float(np.mean(rewards)))
                reward_bounds.append(reward_bound)
            return reward_means, reward_bounds

    keras.utils.set_random_seed(seed)
    env = gym.make_vec(ENV_ID, num_envs=EPISODES)
    env.reset(seed=seed)
    agent = (Textbook if agent_name == "textbook" else Solution)(make_env(), env)
    evaluation_env = gym.make_vec(ENV_ID, num_envs=FINAL + CHECKUP)
    records = []
    for iteration in range(1, iterations + 1):
        with contextlib.redirect_stdout(io.StringIO()):
            means, _bounds = agent.train(PERCENTILE, 1, EPISODES)
        observations, _info = evaluation_env.reset(seed=seed * 1000 + iteration)
        totals = np.zeros(FINAL + CHECKUP)
        running = np.ones(FINAL + CHECKUP, dtype=bool)
        while running.any():
            observations, rewards, terminated, truncated, _info = evaluation_env.step(
                sample_actions(policy_of(agent.model)(observations)))
            totals += rewards * running
            running &= ~(terminated | truncated)
        records.append({"train_mean": means[0], "final": totals[:FINAL].tolist(), "checkup": totals[FINAL:].tolist()})
    return records


def checkup_cost(lengths: np.ndarray, allowed_shortfall: float) -> tuple[float, bool]:
    """Steps a lockstep check-up plays before it is settled (the grader gives up early), and whether it passed."""
    ordered = np.sort(lengths)
    doomed = np.nonzero(np.cumsum(200 - ordered) > allowed_shortfall + 1e-9)[0]
    if len(doomed) == 0:
        return float(lengths.sum()), True
    return float(np.minimum(lengths, ordered[doomed[0]]).sum()), False


def replay(records: list[dict], rule: list[list[tuple[int, float]]], stall: int | None = None) -> dict | None:
    """The grader's loop on a recorded run; None if the run never passes (nor stalls, with ``stall``).

    ``stall``: like the grader, stop after that many rounds in a row whose
    training batches average no better than the best round before; the
    final 100 episodes are then played at that point.
    """
    iteration, train_steps, checkup_steps, streak = 0, 0.0, 0.0, 0
    best_mean, stalled = float("-inf"), 0
    while iteration < len(records):
        own_streak = 0
        means = []
        for _ in range(ROUND):  # the agent's own early stop: two batch means of 195 in a row
            if iteration >= len(records):
                return None
            mean = records[iteration]["train_mean"]
            means.append(mean)
            train_steps += mean * EPISODES
            iteration += 1
            own_streak = own_streak + 1 if mean >= 195 else 0
            if own_streak >= 2:
                break
        record = records[iteration - 1]
        episodes = np.asarray(record["checkup"])  # each check-up of a streak comes after its own round
        played, passed = 0, True
        for count, bar in rule[streak]:
            chunk = episodes[played:played + count]
            allowed = (played + count) * (200 - bar) - (200 * played - episodes[:played].sum())
            cost, passed = checkup_cost(chunk, allowed)
            checkup_steps += cost
            played += count
            if not passed:
                break
        streak = streak + 1 if passed else 0
        if streak == len(rule):
            return {"iteration": iteration, "train_steps": train_steps, "checkup_steps": checkup_steps,
                    "final": np.asarray(record["final"])}
        round_mean = float(np.mean(means))
        stalled = 0 if round_mean > best_mean else stalled + 1
        best_mean = max(best_mean, round_mean)
        if stall is not None and stalled >= stall:
            return {"iteration": iteration, "train_steps": train_steps, "checkup_steps": checkup_steps,
                    "final": np.asarray(record["final"]), "stalled": True}
    return None


def fail_chance(final: np.ndarray, rng: np.random.Generator) -> float:
    """P(the mean of 100 episodes of this policy < 195), resampling its 200 recorded episodes."""
    return float((rng.choice(final, size=(4000, 100)).mean(axis=1) < SOLVED_BAR).mean())


def table(runs: dict[str, list[list[dict]]]) -> str:
    rng = np.random.default_rng(0)
    lines = ["| agent | rule | runs solved | steps, median (k) | steps, mean (k) | P(final < 195), mean | worst run |",
             "|---|---|---|---|---|---|---|"]
    for agent_name, agent_runs in runs.items():
        for name, rule, stall in [*((name, rule, None) for name, rule in RULES.items()),
                                  (GRADER_RULE + f", and a stop after {STALL_ROUNDS} stalled rounds (the grader)",
                                   RULES[GRADER_RULE], STALL_ROUNDS)]:
            outcomes = [o for o in (replay(r, rule, stall) for r in agent_runs) if o is not None]
            steps = [(o["train_steps"] + o["checkup_steps"] + 100 * o["final"].mean()) / 1000 for o in outcomes]
            chances = [fail_chance(o["final"], rng) for o in outcomes]
            lines.append(f"| {agent_name} | {name} | {len(outcomes)}/{len(agent_runs)} | {np.median(steps):.1f} | "
                         f"{np.mean(steps):.1f} | {np.mean(chances):.2%} | {np.max(chances):.1%} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=None, help="runs per agent (default: 24 solution, 16 textbook)")
    parser.add_argument("--agents", default="solution,textbook", help="comma-separated: solution, textbook")
    parser.add_argument("--cache", default=str(ROOT / ".benchmark-cache" / "checkup-rules"),
                        help="folder for the recorded runs")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs recorded side by side")
    parser.add_argument("--record", nargs=3, metavar=("AGENT", "SEED", "PATH"), help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.record:
        agent_name, seed, path = arguments.record
        Path(path).write_text(json.dumps(record_run(agent_name, int(seed), ITERATIONS[agent_name])))
        return
    cache = Path(arguments.cache)
    cache.mkdir(parents=True, exist_ok=True)
    wanted = []
    for agent_name in arguments.agents.split(","):
        count = arguments.runs or (24 if agent_name == "solution" else 16)
        wanted += [(agent_name, seed, cache / f"{agent_name}-{seed}.json") for seed in range(1, count + 1)]
    missing = [w for w in wanted if not w[2].exists()]
    running: list[subprocess.Popen] = []
    for number, (agent_name, seed, path) in enumerate(missing, 1):
        # One process per run: each records its own TensorFlow state from its seed.
        running.append(subprocess.Popen([sys.executable, __file__, "--record", agent_name, str(seed), str(path)]))
        print(f"recording {agent_name} run {seed} ({number}/{len(missing)})", flush=True)
        while len(running) >= arguments.jobs:
            running.pop(0).wait()
    for process in running:
        process.wait()
    runs: dict[str, list[list[dict]]] = {}
    for agent_name, _seed, path in wanted:
        runs.setdefault(agent_name, []).append(json.loads(path.read_text()))
    print(table(runs))


if __name__ == "__main__":
    main()
