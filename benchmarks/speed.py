"""Time to solve CartPole-v0: the kit's solution beside the textbook PyTorch agent, seed by seed.

    python benchmarks/speed.py                                  # the solution alone
    python benchmarks/speed.py --peer-python /tmp/peer/bin/python   # and the peer, in the same run

The peer is ``../shared/peers/lapan_torch.py`` (hidden 128, 16 episodes per
batch, percentile 70, Adam 0.01, one forward pass per step). It needs torch:
``python3 -m venv /tmp/peer && /tmp/peer/bin/pip install torch==2.13.0 gymnasium numpy``.
Runs are one after the other, never side by side, so that each has both cores.
Then it times one training iteration at 16 and at 256 episodes, and one call of
each way to ask the network or to fit it (the costs the lecture's comments and
the students' README quote). It prints what
one ``predict_on_batch`` call of the solution's network cost before the runs
and after (``grader_time.py``'s probe): the machine's speed drifts, and the
times with it; the ratio to the peer, run in the same loop, holds better.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")


def run_solution(seed: int, root: Path = ROOT) -> dict:
    """The lecture's run of the solution in ``root`` (this checkout or another), in a fresh process."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.json"
        subprocess.run([sys.executable, str(root / "agent_solution.py"), "--seed", str(seed), "--no-render",
                        "--no-plot", "--json", str(path)], cwd=root, check=True, capture_output=True, text=True)
        return json.loads(path.read_text())


def run_peer(python: str, peers: Path, seed: int) -> dict:
    completed = subprocess.run([python, str(peers / "lapan_torch.py"), str(seed)], capture_output=True, text=True,
                               check=True)
    line = next(line for line in completed.stdout.splitlines() if line.startswith("RESULT"))
    values = dict(re.findall(r"(\w+)=(\S+)", line))
    return {"train_seconds": float(values["train_s"]), "iterations": int(values["iters"]),
            "episodes": 16 * int(values["iters"]), "eval_mean": float(values["eval_mean"])}


def iteration_seconds(episode_counts: list[int], repeats: int = 5) -> dict:
    """Wall time of one train() iteration, for a fresh policy and for a trained one (200-step episodes)."""
    sys.path.insert(0, str(ROOT))
    import contextlib
    import io

    import keras

    import gymnasium as gym

    import agent_solution
    from kitcore.envs import ENV_ID, make_env
    from teaching.lockstep import live_agent_class

    # The live run's agent: the lecture's Agent, sampling in lockstep (teaching/lockstep.py).
    live = live_agent_class(agent_solution.Agent)

    def agent_on(copies: int):
        return live(make_env(), gym.make_vec(ENV_ID, num_envs=copies))

    keras.utils.set_random_seed(0)
    teacher = agent_on(64)
    with contextlib.redirect_stdout(io.StringIO()):
        teacher.train(percentile=80, num_iterations=60, num_episodes=64)
    trained_weights = teacher.model.get_weights()
    timings = {}
    for label, weights in (("fresh policy", None), ("trained policy", trained_weights)):
        for count in episode_counts:
            agent = agent_on(count)
            agent.vector_env.reset(seed=1)
            start_weights = weights if weights is not None else agent.model.get_weights()
            with contextlib.redirect_stdout(io.StringIO()):
                agent.train(percentile=80, num_iterations=1, num_episodes=count)  # warm-up: traces the functions
                samples = []
                for _ in range(repeats):
                    agent.model.set_weights(start_weights)  # the same policy for every timed iteration
                    start = time.perf_counter()
                    agent.train(percentile=80, num_iterations=1, num_episodes=count)
                    samples.append(time.perf_counter() - start)
            timings[(label, count)] = statistics.median(samples)
    return timings


def call_costs() -> dict[str, float]:
    """ms per call of each way to ask the solution's network for probabilities, or to fit it (fresh network)."""
    sys.path.insert(0, str(ROOT))
    import numpy as np

    import agent_solution
    from kitcore.envs import make_env
    from kitcore.policy import policy_of

    model = agent_solution.Agent(make_env()).model
    rng = np.random.default_rng(0)
    one, batch = rng.normal(size=(1, 4)).astype(np.float32), rng.normal(size=(64, 4)).astype(np.float32)
    x_train, y_train = rng.normal(size=(1000, 4)).astype(np.float32), rng.integers(0, 2, 1000)
    numpy_pass = policy_of(model)

    def per_call(call, calls: int) -> float:
        for _ in range(3):  # warm-up: the first calls build and trace
            call()
        start = time.perf_counter()
        for _ in range(calls):
            call()
        return (time.perf_counter() - start) / calls * 1000

    return {
        "`model.predict`, one observation": per_call(lambda: model.predict(one, verbose=0), 20),
        "eager `model(x)`, one observation": per_call(lambda: model(one), 200),
        "`model.predict_on_batch`, one observation": per_call(lambda: model.predict_on_batch(one), 500),
        "`model.predict_on_batch`, 64 observations": per_call(lambda: model.predict_on_batch(batch), 500),
        "the NumPy forward pass (`kitcore.policy`), 64 observations": per_call(lambda: numpy_pass(batch), 2000),
        "`model.fit`, one full-batch step on 1000 rows": per_call(
            lambda: model.fit(x_train, y_train, batch_size=1000, epochs=1, verbose=0), 10),
        "`model.train_on_batch`, 1000 rows": per_call(lambda: model.train_on_batch(x_train, y_train), 100),
    }


def breakdown(seed: int, root: Path) -> dict[str, list[float]]:
    """Where one live run's training time goes, by part: [seconds, calls]. Run in a fresh process per root
    (``--breakdown-of``), since a process's first TensorFlow trace costs more than the next."""
    sys.path.insert(0, str(root))
    import collections
    import contextlib
    import io

    import agent_solution
    import teaching.lockstep
    from teaching.run import train_agent
    from teaching.settings import Settings

    spent = collections.defaultdict(lambda: [0.0, 0])
    steps = []  # every train_on_batch call's seconds

    def timed(function, record):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                record(time.perf_counter() - start)
        return wrapper

    def add_to(part):
        def record(seconds):
            spent[part][0] += seconds
            spent[part][1] += 1
        return record

    class Timed(agent_solution.Agent):
        def generate_model(self, num_input_dim, num_output_dim):
            model = super().generate_model(num_input_dim, num_output_dim)
            model.train_on_batch = timed(model.train_on_batch, steps.append)
            return model

    Timed.filter_episodes = timed(agent_solution.Agent.filter_episodes, add_to("`filter_episodes`"))
    teaching.lockstep.play_in_lockstep = timed(teaching.lockstep.play_in_lockstep,
                                               add_to("playing the episodes (`get_samples`)"))
    with contextlib.redirect_stdout(io.StringIO()):
        _agent, means, _bounds, seconds = train_agent(Timed, Settings(seed=seed))
    spent["`train_on_batch`, its first call (traces)"] = [steps[0], 1]
    spent["`train_on_batch`, the other calls"] = [sum(steps[1:]), len(steps) - 1]
    spent["of which the slowest (a trace, where Keras traces again)"] = [max(steps[1:]), 1]
    accounted = sum(part[0] for name, part in spent.items() if not name.startswith("of which"))
    spent["the rest (the progress lines, bookkeeping)"] = [seconds - accounted, 0]
    return {"training": [seconds, len(means)], **spent}


def print_breakdowns(seed: int, roots: dict[str, Path]) -> None:
    """The breakdown of each root's run of ``seed``, each in a fresh process, as one table."""
    parts = {}
    for name, root in roots.items():
        completed = subprocess.run([sys.executable, __file__, "--breakdown-of", str(seed), str(root)], check=True,
                                   capture_output=True, text=True)
        parts[name] = json.loads(completed.stdout.splitlines()[-1])
    names = list(roots)
    print(f"\n| seed {seed}: where the training time goes | " + " | ".join(f"{name}: seconds | calls" for name in names)
          + " |\n|---|" + "---|---|" * len(names))
    for part in dict.fromkeys(key for found in parts.values() for key in found):
        cells = []
        for name in names:
            seconds, calls = parts[name].get(part, [0.0, 0])
            cells += [f"{seconds:.3f}", "" if part.startswith("the rest") else f"{calls:g}"]
        label = "training (`train_agent`), iterations" if part == "training" else part
        print(f"| {label} | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--peer-python", help="a Python with torch, to run the textbook peer beside the solution")
    parser.add_argument("--peers", type=Path, default=ROOT.parent / "shared" / "peers", help="folder of lapan_torch.py")
    parser.add_argument("--compare", type=Path, metavar="DIR",
                        help="another copy of the kit (git archive COMMIT | tar -x -C DIR): its solution runs too, "
                             "seed by seed in the same loop")
    parser.add_argument("--iteration-only", action="store_true",
                        help="no runs to solve: only one iteration at 16 and 256 episodes, and the per-call costs")
    parser.add_argument("--breakdown", type=int, metavar="SEED", default=1,
                        help="the seed whose run's time is broken down by part (for this copy and --compare's)")
    parser.add_argument("--breakdown-of", nargs=2, metavar=("SEED", "ROOT"), help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)

    if arguments.breakdown_of:  # one breakdown, in this fresh process, as JSON
        print(json.dumps(breakdown(int(arguments.breakdown_of[0]), Path(arguments.breakdown_of[1]))))
        return 0
    if arguments.iteration_only:
        arguments.seeds = []
    before = per_call_cost()
    agents = {"solution": lambda seed: run_solution(seed)}
    if arguments.compare:
        agents[arguments.compare.resolve().name] = lambda seed: run_solution(seed, arguments.compare.resolve())
    if arguments.peer_python:
        agents["peer"] = lambda seed: run_peer(arguments.peer_python, arguments.peers, seed)
    runs = {name: [] for name in agents}
    for seed in arguments.seeds:
        for name, run in agents.items():  # one after the other, in the same loop: the same machine for all
            runs[name].append(run(seed))
        print(f"seed {seed} done", file=sys.stderr, flush=True)

    if arguments.seeds:
        print_solve_table(arguments.seeds, runs)
        print_breakdowns(arguments.breakdown, {"solution": ROOT, **(
            {arguments.compare.resolve().name: arguments.compare.resolve()} if arguments.compare else {})})
    timings = iteration_seconds([16, 256])
    print("\n| one iteration | 16 episodes | 256 episodes | ratio |\n|---|---|---|---|")
    for label in ("fresh policy", "trained policy"):
        small, large = timings[(label, 16)], timings[(label, 256)]
        print(f"| {label} | {small * 1000:.0f} ms | {large * 1000:.0f} ms | {large / small:.2f}x |")
    print("\n| one call of the solution's network | ms |\n|---|---|")
    for call, milliseconds in call_costs().items():
        print(f"| {call} | {milliseconds:.3f} |")
    print(f"\nOne predict_on_batch call of the solution's network: {before:.2f} ms before the runs, "
          f"{per_call_cost():.2f} ms after.")
    return 0


def per_call_cost() -> float:
    """ms per predict_on_batch call of the solution's network (grader_time.py's probe)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from grader_time import machine_speed

    return machine_speed()


def print_solve_table(seeds: list[int], runs: dict[str, list[dict]]) -> None:
    """One row per seed: each agent's seconds, iterations, episodes and evaluation, then each solution's time over
    the peer's; a last row of medians (the lowest evaluation)."""
    solutions = [name for name in runs if name != "peer"]
    ratios = {name: [mine["train_seconds"] / peer["train_seconds"] for mine, peer in zip(runs[name], runs["peer"])]
              for name in solutions} if "peer" in runs else {}
    header = ["seed"] + [f"{name}: {what}" for name in runs for what in ("seconds", "iterations", "episodes",
                                                                         "eval mean (100)")]
    header += [f"{name} / peer" for name in ratios]
    print("| " + " | ".join(header) + " |\n" + "|---" * len(header) + "|")
    for index, seed in enumerate(seeds):
        cells = [str(seed)]
        for results in runs.values():
            run = results[index]
            cells += [f"{run['train_seconds']:.2f}", str(run["iterations"]), str(run["episodes"]),
                      f"{run['eval_mean']:.1f}"]
        cells += [f"{values[index]:.2f}" for values in ratios.values()]
        print("| " + " | ".join(cells) + " |")
    cells = ["median"]
    for results in runs.values():
        cells += [f"{statistics.median(r['train_seconds'] for r in results):.2f}",
                  f"{statistics.median(r['iterations'] for r in results):g}",
                  f"{statistics.median(r['episodes'] for r in results):g}",
                  f"min {min(r['eval_mean'] for r in results):.1f}"]
    cells += [f"{statistics.median(values):.2f}" for values in ratios.values()]
    print("| " + " | ".join(cells) + " |")
    for name in ratios:
        mine = statistics.median(r["train_seconds"] for r in runs[name])
        peer = statistics.median(r["train_seconds"] for r in runs["peer"])
        print(f"\n{name}: median time to solve {mine:.2f} s, the peer's {peer:.2f} s: {mine / peer:.2f} of it "
              f"(the median of the seeds' ratios: {statistics.median(ratios[name]):.2f})")


if __name__ == "__main__":
    sys.exit(main())
