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
``model.fit`` epoch of batch 32 per iteration: benchmarks/textbook_agent.py,
which the grader can grade too) that learns more slowly.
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

from grader.checks.training import SOLVED_BAR, STALL_ROUNDS, TRAIN_SETTINGS  # noqa: E402

# The grader's rounds: train(percentile=70, num_iterations=5, num_episodes=16).
ROUND, EPISODES, PERCENTILE = (TRAIN_SETTINGS[key] for key in ("num_iterations", "num_episodes", "percentile"))
FINAL, CHECKUP = 200, 100
ITERATIONS = {"solution": 70, "textbook": 100}
SOLVED_CHECKUP = [(10, 198.0), (30, 199.0), (40, 199.0)]
"""The grader's check-up before its sequential test (each stage: episodes, the bar on the mean so far)."""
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
    Textbook = live_agent_class(benchmark_agent("textbook_agent"))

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


# -- recorded runs of three correct agents, for the grader's full rule (issue 23) -------------------------------

AGENTS = ("solution", "textbook", "student")
"""The solution; a textbook agent (Adam 0.01, one fit epoch of batch 32 per iteration); the classroom-typical agent
of benchmarks/student_style_agent.py (Dense 100, one-hot labels, one fit per iteration, its own stop at a batch
mean of 195)."""
POOL_ITERATIONS = {"solution": 60, "textbook": 150, "student": 150}
"""Iterations recorded per run (12 and 30 of the grader's rounds), standing for the budget in the replay: a run
that has not passed a check-up by then is one the rule's stall stop, fresh start or budget decides. (The
grader's 600 s would allow far more rounds: its stall stop ends them first.)"""
POOL, SMALL_POOL, READY_MEAN = 800, 100, 150.0
"""Episodes of the policy recorded after each iteration: POOL once the training batch averaged READY_MEAN, else
SMALL_POOL (a check-up then fails at its first stage). The replay's check-up reads the first half of a pool of
POOL and its evaluation resamples the second half, so the evaluation is independent of the check-up that
stopped there (the first 32 runs per agent were recorded with pools of 400, which both read: `split_pool`)."""
DATA = ROOT / "benchmarks" / "data" / "checkup_runs.json.gz"
"""The recorded runs, packed: per agent, per run, each iteration's training mean and its pool of returns."""


def benchmark_agent(module: str) -> type:
    """The Agent class of a gradeable file of this folder (textbook_agent.py, student_style_agent.py)."""
    import importlib

    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    return importlib.import_module(module).Agent


def agent_class(agent_name: str):
    """The agent to record, sampling in lockstep on a vector env (teaching.lockstep)."""
    from agent_solution import Agent
    from teaching.lockstep import live_agent_class

    if agent_name == "student":
        class Student(benchmark_agent("student_style_agent")):
            hidden_units = 100

        return live_agent_class(Student)
    if agent_name == "textbook":
        return live_agent_class(benchmark_agent("textbook_agent"))
    return live_agent_class(Agent, hidden_units=Agent.hidden_units, learning_rate=Agent.learning_rate)


def record_pools(agent_name: str, seed: int) -> dict:
    """One training run, one iteration at a time: its training mean, and after it a pool of the policy's returns
    (uint8, base64 of zlib) on a native vector env."""
    import base64
    import zlib

    import gymnasium as gym
    import keras

    from kitcore.envs import ENV_ID, make_env
    from kitcore.policy import policy_of, sample_actions

    keras.utils.set_random_seed(seed)
    env = gym.make_vec(ENV_ID, num_envs=EPISODES)
    env.reset(seed=seed)
    agent = agent_class(agent_name)(make_env(), env)
    rng = np.random.default_rng(seed)
    means, pools = [], []
    for iteration in range(1, POOL_ITERATIONS[agent_name] + 1):
        with contextlib.redirect_stdout(io.StringIO()):
            trained, _bounds = agent.train(PERCENTILE, 1, EPISODES)
        means.append(float(trained[0]))
        count = POOL if means[-1] >= READY_MEAN else SMALL_POOL
        pool_env = gym.make_vec(ENV_ID, num_envs=count, vectorization_mode="vector_entry_point")
        observations, _info = pool_env.reset(seed=seed * 1000 + iteration)
        totals, running = np.zeros(count), np.ones(count, dtype=bool)
        policy = policy_of(agent.model)
        while running.any():
            observations, rewards, terminated, truncated, _info = pool_env.step(
                sample_actions(policy(np.asarray(observations, dtype=np.float32)), rng))
            totals += rewards * running
            running &= ~(terminated | truncated)
        pool_env.close()
        pools.append(base64.b64encode(zlib.compress(totals.astype(np.uint8).tobytes(), 9)).decode())
    return {"agent": agent_name, "seed": seed, "train_means": means, "pools": pools}


def unpack_pool(text: str) -> np.ndarray:
    import base64
    import zlib

    return np.frombuffer(zlib.decompress(base64.b64decode(text)), dtype=np.uint8).astype(np.float64)


def split_pool(pool: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """(the check-up's episodes, the evaluation's, independent): the two halves of a pool of POOL or more, else the
    whole pool for both (pools of 400 recorded before the halves were, and small pools)."""
    if len(pool) >= POOL:
        half = len(pool) // 2
        return pool[:half], pool[half:], True
    return pool, pool, False


def record_all(runs: int, jobs: int, cache: Path) -> None:
    """Record every missing run (``runs`` per agent) into ``cache``, ``jobs`` processes at a time, one run each,
    packing the cache into DATA after every batch: an interrupted recording keeps what it recorded. The runs
    of DATA are unpacked into the cache first (a new machine's cache is empty), so only what neither holds is
    recorded."""
    cache.mkdir(parents=True, exist_ok=True)
    restore_cache(cache)
    # Seed by seed, each agent in turn: however long the recording runs, every agent has as many runs.
    wanted = [(agent_name, seed) for seed in range(1, runs + 1) for agent_name in AGENTS]
    missing = [(a, s) for a, s in wanted if not (cache / f"pools-{a}-{s}.json").exists()]
    print(f"{len(missing)} runs to record", flush=True)
    for start in range(0, len(missing), jobs):
        processes = [subprocess.Popen([sys.executable, __file__, "--record-pools", str(cache), f"{a}:{s}"])
                     for a, s in missing[start:start + jobs]]
        for process in processes:
            process.wait()
        pack_cache(cache)
    pack_cache(cache)


def restore_cache(cache: Path) -> None:
    """Write each run of DATA into the cache where the cache has no file for it."""
    import gzip

    if not DATA.exists():
        return
    with gzip.open(DATA, "rt", encoding="utf-8") as handle:
        packed = json.load(handle)
    for agent_runs in packed.values():
        for run in agent_runs:
            path = cache / f"pools-{run['agent']}-{run['seed']}.json"
            if not path.exists():
                path.write_text(json.dumps(run))


def pack_cache(cache: Path) -> None:
    """Every recorded run of the cache into DATA, per agent by seed."""
    import gzip

    packed = {agent_name: [] for agent_name in AGENTS}
    for path in cache.glob("pools-*-*.json"):
        run = json.loads(path.read_text())
        packed[run["agent"]].append(run)
    for agent_runs in packed.values():
        agent_runs.sort(key=lambda run: run["seed"])
    DATA.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(DATA, "wt", encoding="utf-8") as handle:
        json.dump(packed, handle)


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


OWN_STOP = {"solution": 2, "student": 1, "textbook": None}
"""Each agent's own early stop within a train() call: after this many iterations in a row averaging 195."""
BOOTSTRAP = 1000
"""Final evaluations resampled from the pool of the network the rule stops at, for its chance of losing points."""


def test_outcome(test, pool: np.ndarray, rng: np.random.Generator, resample: bool) -> tuple[bool, int]:
    """(decision, episodes played) of a grader.evidence.stats.MeanTest on a pool: its episodes in order, or resampled."""
    played = 0
    while True:
        played += test.next_stage(played)
        if resample:
            sample = rng.choice(pool, size=played)
        elif played > len(pool):
            return False, len(pool)  # a small pool (an untrained network): not ready
        else:
            sample = pool[:played]
        decided = test.decide(sample.tolist())
        if decided is not None:
            return decided, played


def replay_full(run: dict, fresh_run: dict, agent_name: str, rng: np.random.Generator) -> dict:
    """The grader's full rule on one recorded run: rounds of 5 iterations (the agent's own stop included), the
    check-up after each (CHECKUP_TEST on the pool recorded there), the stall stop and the one fresh start (the
    next run's records, from its start), then the evaluation (FINAL_TEST) resampled from the pool of the network
    it stops at (where no check-up passed, of the network whose check-up averaged most, as the grader does). The
    recorded iterations stand for the budget; the fresh start comes at its half."""
    from grader.checks.solved import CHECKUP_TEST, FINAL_TEST
    from grader.checks.training import FRESH_START_SHARE

    current, restarted = run, False
    iteration = used = 0
    train_steps = checkup_steps = 0.0
    checkup_episodes = 0
    best_mean, stalled, passed = float("-inf"), 0, False
    best: tuple[float, dict, int] | None = None  # the best check-up's (mean, run, iteration): solved.best_network
    last_mean = float("-inf")
    budget = min(len(run["train_means"]), len(fresh_run["train_means"]))
    while used < budget:  # the recorded iterations stand for the budget
        means, streak = [], 0
        for _ in range(ROUND):
            if used >= budget:
                break
            mean = current["train_means"][iteration]
            means.append(mean)
            train_steps += mean * EPISODES
            iteration += 1
            used += 1
            streak = streak + 1 if mean >= 195 else 0
            if OWN_STOP[agent_name] and streak >= OWN_STOP[agent_name]:
                break
        pool, _evaluation_pool, _independent = split_pool(unpack_pool(current["pools"][iteration - 1]))
        passed, played = test_outcome(CHECKUP_TEST, pool, rng, resample=False)
        checkup_steps += float(pool[:played].sum())
        checkup_episodes += played
        last_mean = float(pool[:played].mean())
        if best is None or last_mean > best[0]:
            best = (last_mean, current, iteration)
        if passed:
            break
        round_mean = float(np.mean(means))
        stalled = 0 if round_mean > best_mean else stalled + 1
        best_mean = max(best_mean, round_mean)
        if not restarted and (stalled >= STALL_ROUNDS or used >= FRESH_START_SHARE * budget):
            current, restarted, iteration = fresh_run, True, 0
            best_mean, stalled = float("-inf"), 0
        elif stalled >= STALL_ROUNDS:
            break
    evaluated_run, evaluated_iteration = current, iteration
    if not passed and best is not None and best[0] > last_mean:  # the grader evaluates the best check-up's network
        _mean, evaluated_run, evaluated_iteration = best
    _checkup_pool, pool, independent = split_pool(unpack_pool(evaluated_run["pools"][evaluated_iteration - 1]))
    finals = [test_outcome(FINAL_TEST, pool, rng, resample=True) for _ in range(BOOTSTRAP)]
    final_means = [float(rng.choice(pool, size=episodes).mean()) for _decided, episodes in finals[:200]]
    return {"passed_checkup": passed, "restarted": restarted, "iterations": used, "independent": independent,
            "lose": float(np.mean([not decided for decided, _episodes in finals])),
            "final_episodes": float(np.mean([episodes for _decided, episodes in finals])),
            "pool_mean": float(pool.mean()), "final_means": final_means,
            "train_steps": train_steps, "grader_episodes": checkup_episodes + float(np.mean([e for _d, e in finals]))}


def outcome_row(label: str, outcomes: list[dict]) -> str:
    """One line of the full rule's table: the replayed outcomes of one agent's runs."""
    chances = np.array([o["lose"] for o in outcomes])
    # per run, the chance is itself resampled: bound the mean over runs by a normal bound on runs, or by the
    # rule of three when no run lost in any resample
    bound = chances.mean() + 1.645 * chances.std(ddof=1) / np.sqrt(len(chances)) if chances.any() else \
        3.0 / (len(chances) * BOOTSTRAP)
    return (f"| {label} | {len(outcomes)} | {sum(o['passed_checkup'] for o in outcomes)} | "
            f"{sum(o['restarted'] for o in outcomes)} | {chances.mean():.3%} ({bound:.3%}) | "
            f"{int((chances > 0.001).sum())} | {np.median([o['iterations'] for o in outcomes]):.0f} | "
            f"{np.median([o['train_steps'] for o in outcomes]) / 1000:.1f} | "
            f"{np.median([o['grader_episodes'] for o in outcomes]):.0f} | "
            f"{np.mean([o['final_episodes'] for o in outcomes]):.0f} |")


def full_rule_tables() -> str:
    """Per agent: the grader's full rule replayed on every recorded run, runs that never pass included."""
    import gzip

    from grader.checks.solved import FINAL_TEST

    with gzip.open(DATA, "rt", encoding="utf-8") as handle:
        packed = json.load(handle)
    rng = np.random.default_rng(0)
    lines = ["| agent | runs | check-up passed | fresh starts | P(losing any of solved's points), mean over runs "
             "(95 % bound) | runs above 0.1 % | training iterations, median | training steps, median (k) | the "
             "grader's episodes (check-ups and evaluation), median | evaluation episodes, mean |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    near_192 = []
    for agent_name, runs in packed.items():
        if not runs:
            continue
        outcomes = [replay_full(run, runs[(number + 1) % len(runs)], agent_name, rng)
                    for number, run in enumerate(runs)]
        lines.append(outcome_row(agent_name, outcomes))
        independent = [o for o in outcomes if o["independent"]]
        if independent and len(independent) < len(outcomes):
            lines.append(outcome_row(f"{agent_name}, the runs whose evaluation is independent of its check-up",
                                     independent))
        for run in runs:
            for text in run["pools"]:
                pool = unpack_pool(text)
                if len(pool) >= SMALL_POOL * 4 and 191.0 <= pool.mean() <= 193.0:
                    near_192.append(pool)
    passes = [test_outcome(FINAL_TEST, np.clip(pool - (pool.mean() - 192.0), 0.0, 200.0), rng, resample=True)[0]
              for pool in near_192 for _ in range(200)]
    lines.append("")
    lines.append(f"Networks of true mean 192 (the {len(near_192)} recorded pools averaging 191-193, each shifted to "
                 f"192 and resampled 200 times): the evaluation passes {np.mean(passes) if passes else float('nan'):.3%}"
                 " of them.")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=None, help="runs per agent (default: 24 solution, 16 textbook)")
    parser.add_argument("--agents", default="solution,textbook", help="comma-separated: solution, textbook")
    parser.add_argument("--cache", default=str(ROOT / ".benchmark-cache" / "checkup-rules"),
                        help="folder for the recorded runs")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs recorded side by side")
    parser.add_argument("--record", nargs=3, metavar=("AGENT", "SEED", "PATH"), help=argparse.SUPPRESS)
    parser.add_argument("--record-pools", nargs="+", metavar="CACHE AGENT:SEED", help=argparse.SUPPRESS)
    parser.add_argument("--full-rule", action="store_true",
                        help="the grader's full rule (check-ups, evaluation, fresh start) on the recorded runs of "
                             f"{DATA.relative_to(ROOT)}; with --runs N, record what is missing first")
    arguments = parser.parse_args()
    if arguments.record_pools:
        cache = Path(arguments.record_pools[0])
        for item in arguments.record_pools[1:]:
            agent_name, seed = item.split(":")
            path = cache / f"pools-{agent_name}-{seed}.json"
            path.write_text(json.dumps(record_pools(agent_name, int(seed))))
            print(f"recorded {agent_name} run {seed}", flush=True)
        return
    if arguments.full_rule:
        if arguments.runs:
            record_all(arguments.runs, arguments.jobs, Path(arguments.cache))
        print(full_rule_tables())
        return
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
