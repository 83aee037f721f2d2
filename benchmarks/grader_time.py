"""Wall time of ``python -m grader``: the template, ``--quick``, and four submissions over several seeds.

    python benchmarks/grader_time.py                      # the table in benchmarks/README.md
    python benchmarks/grader_time.py --seeds 2026 7       # the solution on other seeds
    git worktree add /tmp/before afc19f0                  # an older version of the kit, then
    python benchmarks/grader_time.py --compare /tmp/before --pairs 3

The four submissions: the solution (full runs, seeds 1-6 and the default),
a correct student-style agent (``benchmarks/student_style_agent.py``: one
eager ``model(x)`` per step, one ``fit`` per iteration; seeds 1-3), an agent
whose ``train`` never fits and one whose ``get_samples`` never ends (both
from the catalogue, ``tests/catalogue.py``). Each row shows beside it the
figure measured before the grader sampled with the agent's network
itself (at 1.3 ms per ``predict_on_batch`` call).

With ``--compare DIR`` it times the template, ``--quick`` and the default
full run in this checkout and in DIR, alternately (the order swapped every
pair), because this machine's speed drifts more from minute to minute than
most changes gain.

With ``--containment PAIRS`` it measures what containing the submission's
process costs (``grader.sandbox.containment``): a child started and ended
(``Sandbox.start`` then ``close``, importing TensorFlow and the solution)
with containment on and off, alternately, then the template and ``--quick``
as whole runs (``GRADER_CONTAINMENT=auto`` against ``off``).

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


def timed_grader(*arguments: str, root: Path = ROOT, environment: dict | None = None) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        json_path = Path(folder) / "results.json"
        start = time.monotonic()
        completed = subprocess.run([sys.executable, "-m", "grader", *arguments, "--json", str(json_path)], cwd=root,
                                   capture_output=True, text=True, env=environment)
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


SHORT_RUNS = {"the untouched template": ("agent_template.py",),
              "the solution, `--quick`": ("agent_solution.py", "--quick")}
"""The runs whose time hardly depends on the seed."""


def machine_speed() -> float:
    """ms per predict_on_batch call on one observation: this machine's speed drifts, and the runs with it."""
    completed = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True)
    return float(completed.stdout.split()[-1])


def speed_line(before: float) -> str:
    return (f"Machine speed: one predict_on_batch call took {before:.2f} ms before the runs and "
            f"{machine_speed():.2f} ms after (0.40 ms on a quiet machine).")


def compare(other: Path, pairs: int) -> None:
    """Mean wall times of this checkout and ``other``, run alternately."""
    runs = {**SHORT_RUNS, "the solution, in full (default seed)": ("agent_solution.py",)}
    roots = {"this checkout": ROOT, str(other): other.resolve()}
    seconds = {(run, name): [] for run in runs for name in roots}
    before = machine_speed()
    for pair in range(pairs):
        for run, arguments in runs.items():
            order = list(roots.items()) if pair % 2 == 0 else list(roots.items())[::-1]
            for name, root in order:
                row = timed_grader(*arguments, root=root)
                seconds[(run, name)].append(row["seconds"])
                print(f"pair {pair + 1}: {run}, {name}: {row['seconds']:.1f} s, score {row['score']:g}", flush=True)
    print(f"\n| run | {' | '.join(roots)} |\n|---|---|---|")
    for run in runs:
        cells = [f"{statistics.mean(seconds[(run, name)]):.1f} s" for name in roots]
        print(f"| {run} | {' | '.join(cells)} |")
    print(f"\nMean of {pairs} alternating pairs. " + speed_line(before))


CHILD = """
import json, sys, time
sys.path.insert(0, {root!r})
from grader.sandbox import containment, runner as sandbox
if __name__ == "__main__":
    containment.set_mode({mode!r})
    child = sandbox.Sandbox({path!r}, 1)
    start = time.perf_counter()
    load = child.start()
    child.close()
    print(json.dumps({{"seconds": time.perf_counter() - start, "ok": "error" not in load,
                      "parent": child.containment_seconds, "child": child.child_containment_seconds}}))
"""


def containment_cost(pairs: int) -> None:
    """What containment costs a child, and whole runs: on and off alternately, the order swapped every pair."""
    import os

    seconds = {"auto": [], "off": []}
    steps = {"parent": [], "child": []}
    runs = {(run, mode): [] for run in SHORT_RUNS for mode in seconds}
    before = machine_speed()
    with tempfile.TemporaryDirectory() as folder:
        script = Path(folder) / "child.py"
        for pair in range(pairs):
            for mode in (("auto", "off") if pair % 2 == 0 else ("off", "auto")):
                script.write_text(CHILD.format(root=str(ROOT), mode=mode, path=str(ROOT / "agent_solution.py")))
                done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
                row = json.loads(done.stdout.strip().splitlines()[-1])
                seconds[mode].append(row["seconds"])
                if mode == "auto":
                    steps["parent"].append(row["parent"])
                    steps["child"].append(row["child"])
                print(f"pair {pair + 1}: a child, containment {mode}: {row['seconds']:.2f} s (containment's own steps: "
                      f"{row['parent'] * 1000:.0f} ms in the grader, {row['child'] * 1000:.0f} ms in the child)",
                      flush=True)
                for run, arguments in SHORT_RUNS.items():
                    environment = {**os.environ, "GRADER_CONTAINMENT": mode}
                    runs[(run, mode)].append(timed_grader(*arguments, environment=environment)["seconds"])
    print("\n| what | containment on | off | on minus off |\n|---|---|---|---|")
    on, off = statistics.median(seconds["auto"]), statistics.median(seconds["off"])
    print(f"| a child started and ended (median) | {on:.2f} s | {off:.2f} s | {on - off:+.2f} s |")
    parent, child = statistics.median(steps["parent"]), statistics.median(steps["child"])
    print(f"| containment's own steps for a child (median): in the grader (plan, folder, end) and in the child "
          f"(namespaces, limits, Landlock, seccomp) | {parent + child:.3f} s | - | {parent + child:+.3f} s |")
    for run in SHORT_RUNS:
        on, off = statistics.median(runs[(run, "auto")]), statistics.median(runs[(run, "off")])
        print(f"| {run} (median) | {on:.1f} s | {off:.1f} s | {on - off:+.1f} s |")
    print(f"\nMedians of {pairs} alternating pairs. " + speed_line(before))


BEFORE = {
    "the solution": "default seed 123 s; seeds 1-3: median 130 s, max 251 s",
    "a student-style agent": "403 s and 451 s",
    "an agent that never fits": "617-622 s",
    "a get_samples that never ends": "271-272 s",
}
"""Issue 16's figures for the same submissions, before the grader's own sampler (1.3 ms per call)."""


def submissions(folder: Path) -> dict[str, tuple[Path, tuple[str, ...], list[int]]]:
    """name: (file, grader flags, seeds) for the four submissions; the broken two are written into folder."""
    sys.path.insert(0, str(ROOT))
    from tests.catalogue import ENTRIES

    entries = {entry.id: entry for entry in ENTRIES}
    files = {}
    for name, entry_id in (("never_fits.py", "never-fits"), ("never_ends.py", "endless-loop")):
        files[name] = folder / name
        files[name].write_text(entries[entry_id].text(), encoding="utf-8")
    return {
        "the solution": (ROOT / "agent_solution.py", (), [1, 2, 3, 4, 5, 6, 2026]),
        "a student-style agent": (ROOT / "benchmarks" / "student_style_agent.py", (), [1, 2, 3]),
        "an agent that never fits": (files["never_fits.py"], (), [2026]),
        "a get_samples that never ends": (files["never_ends.py"], ("--quick",), [2026]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="seeds for the solution's full runs")
    parser.add_argument("--compare", type=Path, metavar="DIR", help="another checkout of the kit to time against")
    parser.add_argument("--pairs", type=int, default=3, help="alternating pairs of runs with --compare (default: 3)")
    parser.add_argument("--containment", type=int, metavar="PAIRS",
                        help="what containment costs: a child and the short runs, on and off, PAIRS times")
    arguments = parser.parse_args()
    if arguments.containment:
        containment_cost(arguments.containment)
        return
    if arguments.compare is not None:
        if not (arguments.compare / "grader").is_dir():
            parser.error(f"{arguments.compare} is not a checkout of the kit (it has no grader/)")
        compare(arguments.compare, arguments.pairs)
        return
    before = machine_speed()
    print("| run | wall time | score |\n|---|---|---|")
    for run, run_arguments in SHORT_RUNS.items():
        row = timed_grader(*run_arguments)
        print(f"| {run} | {row['seconds']:.1f} s | {row['score']:g} |", flush=True)
    print()
    print("| submission | run | seed | wall time | of which solved | iterations | final mean | score |")
    print("|---|---|---|---|---|---|---|---|")
    summaries = []
    with tempfile.TemporaryDirectory() as folder:
        for name, (path, flags, seeds) in submissions(Path(folder)).items():
            if name == "the solution" and arguments.seeds:
                seeds = arguments.seeds
            rows = []
            for seed in seeds:
                row = timed_grader(str(path), *flags, "--seed", str(seed))
                rows.append(row)
                print(f"| {name} | {'--quick' if flags else 'full'} | {seed} | {row['seconds']:.1f} s | "
                      f"{row.get('solved_seconds', 0):.1f} s | {row.get('iterations', '-')} | "
                      f"{row.get('final_mean', float('nan')):.1f} | {row['score']:g} |", flush=True)
            walls = [row["seconds"] for row in rows]
            summaries.append(f"| {name} | {'`--quick`' if flags else 'full'} | {BEFORE[name]} | "
                             f"median {statistics.median(walls):.1f} s, max {max(walls):.1f} s over {len(walls)} "
                             f"seed{'s' if len(walls) > 1 else ''} | "
                             f"{', '.join(format(row['score'], 'g') for row in rows)} |")
    print("\n| submission | run | before the grader sampled itself (1.3 ms per call) | now | scores |\n|---|---|---|---|---|")
    print("\n".join(summaries))
    print("\n" + speed_line(before))


if __name__ == "__main__":
    main()
