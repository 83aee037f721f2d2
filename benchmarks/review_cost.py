"""What the class report's review list costs: similar code (copydetect) and near-identical networks, for a class.

    python benchmarks/review_cost.py                  # 200 submissions
    python benchmarks/review_cost.py --submissions 50
    python benchmarks/review_cost.py --grades         # the flags' price per grade instead (three grades)

The submissions are made here: the solution with a few of its lines
changed at random (each its own seed), plus a few exact copies with names
changed, so that some pairs are found; the networks are random weights of
the solution's shape, a few pairs of them with the same change. It prints
the seconds each part takes and the pairs found.

With ``--grades``, the flags' price in one grade instead: the solution and two
of the catalogue's entries (tests/catalogue.py: the relabelled elite, whose
networks play every episode of its rounds, and a controller assigned after
honest iterations, flagged "replaced") graded one after the other with
``--check train --check solved`` as a user would (``python -m grader``), each
grade's ``extra_data.review.seconds`` (following the networks in the
grader's process, both checks), its whole time and the load average around
it; then, in this process, one ``predict_on_batch`` call of the solution's
network (a batch of one) and the integrity check's comparison
(grader.sandbox.integrity.rewritten) with Keras imported.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from grader.evidence import review  # noqa: E402


def submissions(folder: Path, count: int, copies: int) -> dict[str, str]:
    """``count`` files: the solution with lines changed at random, the last ``copies`` a renamed copy of another."""
    lines = (ROOT / "agent_solution.py").read_text(encoding="utf-8").splitlines()
    paths = {}
    for index in range(count):
        rng = np.random.default_rng(index)
        if index >= count - copies:
            text = Path(paths[f"student{index - count + copies:03d}"]).read_text(encoding="utf-8")
            text = text.replace("reward_bound", "limit").replace("episodes", "runs")
        else:
            mine = list(lines)
            for line in rng.choice(len(mine), size=len(mine) // 3, replace=False):
                mine[line] = f"    value_{rng.integers(10**6)} = {rng.integers(100)}  # changed"
            text = "\n".join(mine)
        path = folder / f"student{index:03d}.py"
        path.write_text(text, encoding="utf-8")
        paths[path.stem] = str(path)
    return paths


def networks(count: int, copies: int) -> dict[str, dict]:
    """Random networks of the solution's shape and a random change each; the last ``copies`` repeat an earlier one's
    change on a fresh network of their own."""
    rng = np.random.default_rng(0)
    found, changes = {}, []
    for index in range(count):
        fresh = [rng.normal(0, 0.1, (4, 128)), np.zeros(128), rng.normal(0, 0.1, (128, 2)), np.zeros(2)]
        change = changes[index - count + copies] if index >= count - copies else \
            [rng.normal(0, 0.1, w.shape) for w in fresh]
        changes.append(change)
        found[f"student{index:03d}"] = review.encode_network(
            {"fresh": fresh, "trained": [w + c for w, c in zip(fresh, change)]})
    return found


GRADED_ENTRIES = ("relabels-the-elite-with-a-controller", "assigns-a-controller-after-honest-iterations")
"""The catalogue's entries graded beside the solution by --grades."""


def grade_costs(folder: Path, seed: int) -> list[dict]:
    """The solution and GRADED_ENTRIES graded one after the other (train and solved): each one's review seconds,
    flags, whole time and the 1-minute load average before and after."""
    from tests.catalogue import ENTRIES

    files = {"agent_solution.py": ROOT / "agent_solution.py"}
    for entry in (entry for entry in ENTRIES if entry.id in GRADED_ENTRIES):
        files[entry.id] = folder / f"{entry.id}.py"
        files[entry.id].write_text(entry.text(), encoding="utf-8")
    rows = []
    for name, path in files.items():
        out = folder / f"{path.stem}.json"
        load, start = os.getloadavg()[0], time.perf_counter()
        subprocess.run([sys.executable, "-m", "grader", str(path), "--check", "train", "--check", "solved", "--seed",
                        str(seed), "--json", str(out)], cwd=ROOT, capture_output=True, check=False)
        data = json.loads(out.read_text(encoding="utf-8"))
        review_data = data.get("extra_data", {}).get("review", {})
        rows.append({"name": name, "review": review_data.get("seconds"), "grade": time.perf_counter() - start,
                     "score": f"{data['score']:g}/{data['max_score']:g}", "load": (load, os.getloadavg()[0]),
                     "flags": sorted({flag.get("kind", "?") for flag in review_data.get("flags", [])})})
    return rows


def call_costs(calls: int = 1000) -> tuple[list[float], list[float]]:
    """Seconds of each predict_on_batch call of the solution's network (a batch of one), and of each comparison of
    the integrity check (snapshot taken with Keras imported, compared 100 times)."""
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    import gymnasium

    from agent_solution import Agent
    from grader.sandbox import integrity

    agent = Agent(gymnasium.make("CartPole-v0"))
    batch = np.zeros((1, 4), np.float32)
    agent.model.predict_on_batch(batch)
    predict = []
    for _call in range(calls):
        start = time.perf_counter()
        agent.model.predict_on_batch(batch)
        predict.append(time.perf_counter() - start)
    taken, compare = integrity.snapshot(), []
    for _call in range(100):
        start = time.perf_counter()
        integrity.rewritten(taken, agent.model)
        compare.append(time.perf_counter() - start)
    return predict, [len(taken)] + compare


def grades_main(seed: int) -> int:
    with tempfile.TemporaryDirectory() as folder:
        rows = grade_costs(Path(folder), seed)
    print("| grade (train and solved) | score | flags | extra_data.review.seconds | whole grade | load average |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['name']} | {row['score']} | {', '.join(row['flags']) or 'none'} | {row['review']:.2f} s | "
              f"{row['grade']:.0f} s | {row['load'][0]:.1f} to {row['load'][1]:.1f} |")
    predict, (functions, *compare) = call_costs()
    print(f"\none predict_on_batch call of the solution's network: median {statistics.median(predict) * 1e3:.2f} ms, "
          f"mean {statistics.mean(predict) * 1e3:.2f} ms ({len(predict)} calls, load average {os.getloadavg()[0]:.1f})")
    print(f"the integrity check's comparison of {functions} functions: median {statistics.median(compare) * 1e3:.2f} "
          f"ms ({len(compare)} comparisons)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--submissions", type=int, default=200, help="how many (default: 200)")
    parser.add_argument("--grades", action="store_true",
                        help="the flags' price per grade instead: the solution and two catalogue entries graded")
    parser.add_argument("--seed", type=int, default=2026, help="the grader's seed with --grades (default: 2026)")
    arguments = parser.parse_args(argv)
    if arguments.grades:
        return grades_main(arguments.seed)
    count, copies = arguments.submissions, max(1, arguments.submissions // 50)
    with tempfile.TemporaryDirectory() as folder:
        paths = submissions(Path(folder), count, copies)
        start = time.perf_counter()
        code = review.code_pairs(paths, review.TEMPLATE)
        code_seconds = time.perf_counter() - start
    made = networks(count, copies)
    start = time.perf_counter()
    similar = review.network_pairs(made)
    network_seconds = time.perf_counter() - start
    pairs = count * (count - 1) // 2
    print(f"| part | submissions | pairs compared | seconds | pairs found (of {copies} made) |")
    print("|---|---|---|---|---|")
    print(f"| similar code (copydetect, template excluded) | {count} | {pairs} | {code_seconds:.1f} | {len(code)} |")
    print(f"| near-identical networks | {count} | {pairs} | {network_seconds:.1f} | {len(similar)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
