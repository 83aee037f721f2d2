"""Throughput of batch grading: N copies of the solution, one at a time versus --jobs 2.

    python benchmarks/class_grading.py            # 20 copies, --quick
    python benchmarks/class_grading.py --full     # with the solved check (about 20 minutes one by one)

Prints the wall time of each run and their ratio.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--copies", type=int, default=20)
    parser.add_argument("--full", action="store_true", help="grade every check, solved included")
    arguments = parser.parse_args(argv)
    timings = {}
    with tempfile.TemporaryDirectory() as folder:
        submissions = Path(folder) / "class"
        submissions.mkdir()
        for number in range(arguments.copies):
            shutil.copy(ROOT / "agent_solution.py", submissions / f"student{number:02d}.py")
        for jobs in (1, 2):
            results = Path(folder) / f"results-{jobs}"
            command = [sys.executable, "-m", "grader", str(submissions), "--jobs", str(jobs), "--json-dir", str(results)]
            if not arguments.full:
                command.append("--quick")
            start = time.monotonic()
            completed = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
            timings[jobs] = time.monotonic() - start
            if completed.returncode != 0:
                print(completed.stdout[-3000:], completed.stderr[-3000:])
                return 1
            print(f"--jobs {jobs}: {timings[jobs]:.0f} s", file=sys.stderr, flush=True)
    mode = "all checks" if arguments.full else "--quick"
    print(f"| {arguments.copies} copies of the solution, {mode} | wall time |\n|---|---|")
    print(f"| one by one (--jobs 1) | {timings[1]:.0f} s |\n| --jobs 2 | {timings[2]:.0f} s |")
    print(f"| ratio | {timings[2] / timings[1]:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
