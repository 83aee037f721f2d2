"""What the class report's review list costs: similar code (copydetect) and near-identical networks, for a class.

    python benchmarks/review_cost.py                  # 200 submissions
    python benchmarks/review_cost.py --submissions 50

The submissions are made here: the solution with a few of its lines
changed at random (each its own seed), plus a few exact copies with names
changed, so that some pairs are found; the networks are random weights of
the solution's shape, a few pairs of them with the same change. It prints
the seconds each part takes and the pairs found.
"""

from __future__ import annotations

import argparse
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--submissions", type=int, default=200, help="how many (default: 200)")
    arguments = parser.parse_args(argv)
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
