"""Wall time of ``python -m grader``: the template, ``--quick`` and full runs of the solution over several seeds.

    python benchmarks/grader_time.py                      # seeds 2026 (the default) and 1-5
    python benchmarks/grader_time.py --seeds 2026 7       # other seeds

Each run is a fresh ``python -m grader`` process, one after the other (never
side by side), timed from start to exit, as a student or lecturer would run
it. The full run's time depends on the seed: the solved check trains until
a check-up passes, and how many iterations that takes varies from run to run.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed_grader(*arguments: str) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        json_path = Path(folder) / "results.json"
        start = time.monotonic()
        completed = subprocess.run([sys.executable, "-m", "grader", *arguments, "--json", str(json_path)], cwd=ROOT,
                                   capture_output=True, text=True)
        seconds = time.monotonic() - start
        results = json.loads(json_path.read_text())
    row = {"seconds": seconds, "score": results["score"], "code": completed.returncode}
    solved = next((t for t in results["tests"] if t["name"] == "solved"), None)
    if solved is not None:
        row["solved_seconds"] = solved["execution_time"]
        match = re.search(r"after (\d+) iterations .*?mean ([\d.]+)", solved["output"], re.S)
        if match:
            row["iterations"], row["final_mean"] = int(match.group(1)), float(match.group(2))
    return row


PROBE = """
import os, time
os.environ["TF_CPP_MIN_LOG_LEVEL"] = "3"; os.environ["TF_ENABLE_ONEDNN_OPTS"] = "0"
import numpy as np, keras
model = keras.Sequential([keras.Input((4,)), keras.layers.Dense(128, activation="relu"),
                          keras.layers.Dense(2, activation="softmax")])
x = np.zeros((1, 4), dtype=np.float32)
for _ in range(100): model.predict_on_batch(x)
start = time.perf_counter()
for _ in range(2000): model.predict_on_batch(x)
print((time.perf_counter() - start) / 2000 * 1000)
"""


def machine_speed() -> float:
    """ms per predict_on_batch call on one observation: this machine's speed drifts, and the runs with it."""
    completed = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True)
    return float(completed.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[2026, 1, 2, 3, 4, 5])
    arguments = parser.parse_args()
    before = machine_speed()
    template = timed_grader("agent_template.py")
    quick = timed_grader("agent_solution.py", "--quick")
    print("| run | wall time | score |\n|---|---|---|")
    print(f"| the untouched template | {template['seconds']:.1f} s | {template['score']:g} |")
    print(f"| the solution, `--quick` | {quick['seconds']:.1f} s | {quick['score']:g} |")
    print()
    print("| the solution, in full | wall time | of which solved | iterations | final mean | score |")
    print("|---|---|---|---|---|---|")
    rows = []
    for seed in arguments.seeds:
        row = timed_grader("agent_solution.py", "--seed", str(seed))
        rows.append(row)
        print(f"| `--seed {seed}` | {row['seconds']:.1f} s | {row.get('solved_seconds', 0):.1f} s | "
              f"{row.get('iterations', '-')} | {row.get('final_mean', float('nan')):.1f} | {row['score']:g} |",
              flush=True)
    walls = [row["seconds"] for row in rows]
    print(f"| median (max) of {len(rows)} | {statistics.median(walls):.1f} s ({max(walls):.1f} s) | | | | "
          f"{sum(row['score'] == 100 for row in rows)}/{len(rows)} at 100 |")
    print(f"\nMachine speed: one predict_on_batch call took {before:.2f} ms before the runs and "
          f"{machine_speed():.2f} ms after (0.40 ms on a quiet machine).")


if __name__ == "__main__":
    main()
