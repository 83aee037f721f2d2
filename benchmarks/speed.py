"""Time to solve CartPole-v0: the kit's solution beside the textbook PyTorch agent, seed by seed.

    python benchmarks/speed.py                                  # the solution alone
    python benchmarks/speed.py --peer-python /tmp/peer/bin/python   # and the peer, in the same run

The peer is ``../shared/peers/lapan_torch.py`` (hidden 128, 16 episodes per
batch, percentile 70, Adam 0.01, one forward pass per step). It needs torch:
``python3 -m venv /tmp/peer && /tmp/peer/bin/pip install torch==2.13.0 gymnasium numpy``.
Runs are one after the other, never side by side, so that each has both cores.
Then it times one training iteration at 16 and at 256 episodes.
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


def run_solution(seed: int) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.json"
        subprocess.run([sys.executable, str(ROOT / "agent_solution.py"), "--seed", str(seed), "--no-render",
                        "--json", str(path)], cwd=ROOT, check=True, capture_output=True, text=True)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--peer-python", help="a Python with torch, to run the textbook peer beside the solution")
    parser.add_argument("--peers", type=Path, default=ROOT.parent / "shared" / "peers", help="folder of lapan_torch.py")
    parser.add_argument("--iteration-only", action="store_true", help="only time one iteration at 16 and 256 episodes")
    arguments = parser.parse_args(argv)

    if arguments.iteration_only:
        arguments.seeds = []
    rows = []
    for seed in arguments.seeds:
        solution = run_solution(seed)
        peer = run_peer(arguments.peer_python, arguments.peers, seed) if arguments.peer_python else None
        rows.append((seed, solution, peer))
        print(f"seed {seed} done", file=sys.stderr, flush=True)

    if rows:
        print_solve_table(rows, arguments.peer_python)
    timings = iteration_seconds([16, 256])
    print("\n| one iteration | 16 episodes | 256 episodes | ratio |\n|---|---|---|---|")
    for label in ("fresh policy", "trained policy"):
        small, large = timings[(label, 16)], timings[(label, 256)]
        print(f"| {label} | {small * 1000:.0f} ms | {large * 1000:.0f} ms | {large / small:.2f}x |")
    return 0


def print_solve_table(rows, peer_python) -> None:
    print("| seed | solution: seconds to solve | iterations | episodes | eval mean (100) |"
          + (" peer: seconds | iterations | episodes | eval mean |" if peer_python else ""))
    print("|---|---|---|---|---|" + ("---|---|---|---|" if peer_python else ""))
    for seed, solution, peer in rows:
        line = (f"| {seed} | {solution['train_seconds']:.2f} | {solution['iterations']} | {solution['episodes']} | "
                f"{solution['eval_mean']:.1f} |")
        if peer:
            line += f" {peer['train_seconds']:.2f} | {peer['iterations']} | {peer['episodes']} | {peer['eval_mean']:.1f} |"
        print(line)
    solution_median = statistics.median(r[1]["train_seconds"] for r in rows)
    summary = (f"| median | {solution_median:.2f} | {statistics.median(r[1]['iterations'] for r in rows):g} | "
               f"{statistics.median(r[1]['episodes'] for r in rows):g} | min {min(r[1]['eval_mean'] for r in rows):.1f} |")
    if peer_python:
        peer_median = statistics.median(r[2]["train_seconds"] for r in rows)
        summary += (f" {peer_median:.2f} | {statistics.median(r[2]['iterations'] for r in rows):g} | "
                    f"{statistics.median(r[2]['episodes'] for r in rows):g} | "
                    f"min {min(r[2]['eval_mean'] for r in rows):.1f} |")
    print(summary)
    if peer_python:
        print(f"\nmedian time to solve: solution / peer = {solution_median / peer_median:.2f}")


if __name__ == "__main__":
    sys.exit(main())
