"""Real full grades of three correct agents: how often the solved check takes any of their points, and how long a
grade takes.

    python benchmarks/full_grades.py --runs 30            # record what is missing, 30 grades per agent; the tables
    python benchmarks/full_grades.py --replay             # the tables from benchmarks/data/full_grades.json.gz

Each grade is a fresh ``python -m grader FILE --seed S --json OUT`` process
(seeds ``--seeds-from`` on, one per grade), timed from start to exit, as a
student or lecturer runs it. The agents are those of ``checkup_rules.py
--full-rule``: the kit's solution (agent_solution.py), the student-style agent
(benchmarks/student_style_agent.py) and the textbook agent
(benchmarks/textbook_agent.py), graded in that order, all of an agent's grades
before the next agent's. Per grade it records the score, the solved check's
points, the wall time, the training iterations, the evaluation's episodes and
its mean ± interval as the report gives them, the load average and the cost of
one ``predict_on_batch`` call of the solution's network, measured just before
the grade (grader_time.py's probe: this machine's speed drifts, and the times
with it).

Each grade is cached in ``--cache`` (an interrupted recording resumes where it
stopped; the committed records are unpacked there first), and all of them are
packed into benchmarks/data/full_grades.json.gz. The table: per agent, the
grades, how many lost any of solved's points, with the one-sided 95 % upper
bound on that rate (Clopper-Pearson; with no loss it is 1 - 0.05^(1/n), about
the rule of three's 3/n), and the medians of the wall time, the iterations
and the evaluation's episodes.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import gzip
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
AGENTS = {
    "solution": ROOT / "agent_solution.py",
    "student": ROOT / "benchmarks" / "student_style_agent.py",
    "textbook": ROOT / "benchmarks" / "textbook_agent.py",
}
"""The three correct agents of checkup_rules.py --full-rule, in the order they are graded."""
DATA = ROOT / "benchmarks" / "data" / "full_grades.json.gz"
"""The recorded grades, packed: one record per grade."""
CACHE = ROOT / ".benchmark-cache" / "full-grades"
CONFIDENCE = 0.95

EVALUATION = re.compile(r"after (?:(\d+) iterations|.*?) \((\d+) s of training\), the evaluation: mean ([\d.]+|nan) ± "
                        r"([\d.]+|nan) over (\d+) episodes \(min (\d+|nan)\)")


def upper_bound(losses: int, grades: int, confidence: float = CONFIDENCE) -> float:
    """One-sided Clopper-Pearson upper bound on a rate seen ``losses`` times in ``grades``: the p at which
    P(at most ``losses`` in ``grades``) is 1 - confidence. With no loss, 1 - (1 - confidence)^(1/grades)."""
    if grades <= 0:
        return 1.0
    if losses >= grades:
        return 1.0
    alpha = 1.0 - confidence
    if losses == 0:
        return 1.0 - alpha ** (1.0 / grades)

    def at_most(p: float) -> float:
        return sum(math.comb(grades, k) * p ** k * (1.0 - p) ** (grades - k) for k in range(losses + 1))

    low, high = losses / grades, 1.0  # at_most falls as p grows
    for _ in range(100):
        middle = (low + high) / 2
        if at_most(middle) > alpha:
            low = middle
        else:
            high = middle
    return (low + high) / 2


def rule_of_three(grades: int) -> float:
    """The rule of three's 95 % upper bound when no loss was seen: 3/n."""
    return min(3.0 / grades, 1.0) if grades else 1.0


def record_of(agent: str, seed: int, results: dict, seconds: float, code: int, load: tuple, per_call: float) -> dict:
    """What the table needs of one grade, from its results.json."""
    solved = next((test for test in results.get("tests", []) if test["name"] == "solved"), None)
    record = {"agent": agent, "seed": seed, "score": results.get("score"), "seconds": round(seconds, 2),
              "code": code, "load": [round(value, 2) for value in load], "per_call_ms": round(per_call, 3),
              "checks": {test["name"]: test["score"] for test in results.get("tests", [])}}
    if solved is None:
        record.update(solved=None, solved_max=None, lost=True)
        return record
    output = solved.get("output", "")
    record.update(solved=solved["score"], solved_max=solved["max_score"], lost=solved["score"] < solved["max_score"],
                  solved_seconds=solved.get("execution_time"), output=output,
                  fresh_start="trained one fresh agent" in output, stalled="Training stopped early" in output,
                  budget_ran_out="budget of" in output and "ran out" in output)
    match = EVALUATION.search(output)
    if match:
        iterations, training, mean, half, episodes, lowest = match.groups()
        record.update(iterations=int(iterations) if iterations else None, training_seconds=int(training),
                      eval_mean=float(mean), eval_half=float(half), eval_episodes=int(episodes),
                      eval_min=float(lowest))
    return record


def per_call_cost() -> float:
    """ms per predict_on_batch call of the solution's network (grader_time.py's probe)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from grader_time import machine_speed

    return machine_speed()


def grade(agent: str, seed: int) -> tuple[dict, dict]:
    """One real full grade in a fresh process: (its record, its results.json)."""
    per_call = per_call_cost()
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        json_path = Path(folder) / "results.json"
        start = time.monotonic()
        completed = subprocess.run([sys.executable, "-m", "grader", str(AGENTS[agent]), "--seed", str(seed),
                                    "--json", str(json_path)], cwd=ROOT, capture_output=True, text=True)
        seconds = time.monotonic() - start
        results = json.loads(json_path.read_text()) if json_path.exists() else {"tests": [], "score": None,
                                                                                 "stderr": completed.stderr[-4000:]}
    return record_of(agent, seed, results, seconds, completed.returncode, load, per_call), results


def cache_path(cache: Path, agent: str, seed: int) -> Path:
    return cache / f"{agent}-{seed}.json"


def load_packed() -> list[dict]:
    if not DATA.exists():
        return []
    with gzip.open(DATA, "rt", encoding="utf-8") as handle:
        return json.load(handle)["grades"]


def restore_cache(cache: Path) -> None:
    """Unpack the committed records into the cache, where a grade is not there yet: a recording resumes from them."""
    cache.mkdir(parents=True, exist_ok=True)
    for record in load_packed():
        path = cache_path(cache, record["agent"], record["seed"])
        if not path.exists():
            path.write_text(json.dumps({"record": record, "results": None}))


def pack(cache: Path) -> list[dict]:
    """Every cached grade into DATA, in the agents' order and by seed."""
    order = list(AGENTS)
    records = [json.loads(path.read_text())["record"] for path in cache.glob("*.json")]
    records.sort(key=lambda record: (order.index(record["agent"]), record["seed"]))
    DATA.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(DATA, "wt", encoding="utf-8") as handle:
        json.dump({"grades": records}, handle, separators=(",", ":"))
    return records


def line(record: dict) -> str:
    evaluation = (f"mean {record['eval_mean']:.1f} ± {record['eval_half']:.1f} over {record['eval_episodes']}"
                  if "eval_mean" in record else "no evaluation")
    return (f"{record['agent']} seed {record['seed']}: {record['score']} points, solved {record['solved']}/"
            f"{record['solved_max']}, {record['seconds']:.1f} s, {record.get('iterations')} iterations, {evaluation}; "
            f"load {record['load'][0]:.2f}, {record['per_call_ms']:.2f} ms per call")


def record_all(agents: list[str], seeds: list[int], jobs: int, cache: Path) -> None:
    """Grade every (agent, seed) not in the cache yet, ``jobs`` at a time, agent by agent; pack after each."""
    restore_cache(cache)
    missing = [(agent, seed) for agent in agents for seed in seeds if not cache_path(cache, agent, seed).exists()]
    print(f"{len(missing)} grades to record", flush=True)
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(grade, agent, seed): (agent, seed) for agent, seed in missing}
        for future in concurrent.futures.as_completed(futures):
            agent, seed = futures[future]
            record, results = future.result()
            cache_path(cache, agent, seed).write_text(json.dumps({"record": record, "results": results}))
            pack(cache)
            print(line(record) + ("  <- LOST POINTS" if record["lost"] else ""), flush=True)
    pack(cache)


def percent(value: float) -> str:
    return f"{value:.1%}"


def summary(records: list[dict]) -> dict:
    """One agent's row: counts, the bound, medians."""
    grades = len(records)
    losses = sum(bool(record["lost"]) for record in records)
    def values(key):
        return [record[key] for record in records if record.get(key) is not None]
    walls = values("seconds")
    return {"grades": grades, "losses": losses, "bound": upper_bound(losses, grades),
            "rule_of_three": rule_of_three(grades) if losses == 0 else None,
            "wall_median": statistics.median(walls) if walls else math.nan, "wall_max": max(walls, default=math.nan),
            "iterations_median": statistics.median(values("iterations")) if values("iterations") else math.nan,
            "episodes_median": statistics.median(values("eval_episodes")) if values("eval_episodes") else math.nan,
            "eval_lowest": min(values("eval_mean"), default=math.nan),
            "fresh_starts": sum(bool(record.get("fresh_start")) for record in records),
            "scores": sorted({record["score"] for record in records if record["score"] is not None}),
            "load": values("load"), "per_call": values("per_call_ms")}


def spread(values: list[float], unit: str = "") -> str:
    return f"{statistics.median(values):.2f}{unit} ({min(values):.2f}-{max(values):.2f})" if values else "-"


def tables(records: list[dict], agents: list[str]) -> str:
    lines = ["| agent | grades | lost any of solved's points | 95 % upper bound on that rate | scores | wall time, "
             "median | wall time, max | training iterations, median | evaluation episodes, median | lowest "
             "evaluation mean | fresh starts | load average (1 min), median (range) | one predict_on_batch call, "
             "median (range) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    loads, calls = [], []
    for agent in agents:
        mine = [record for record in records if record["agent"] == agent]
        if not mine:
            continue
        row = summary(mine)
        bound = percent(row["bound"]) + (f" (rule of three: {percent(row['rule_of_three'])})"
                                         if row["rule_of_three"] is not None else "")
        lines.append(f"| {agent} | {row['grades']} | {row['losses']} | {bound} | "
                     f"{', '.join(format(score, 'g') for score in row['scores'])} | {row['wall_median']:.1f} s | "
                     f"{row['wall_max']:.1f} s | {row['iterations_median']:.0f} | {row['episodes_median']:.0f} | "
                     f"{row['eval_lowest']:.1f} | {row['fresh_starts']} | {spread([load[0] for load in row['load']])} | "
                     f"{spread(row['per_call'], ' ms')} |")
        loads += [load[0] for load in row["load"]]
        calls += row["per_call"]
    if loads:
        lines.append("")
        lines.append(f"Load average (1 min) before each grade: median {statistics.median(loads):.2f}, "
                     f"{min(loads):.2f} to {max(loads):.2f}. One predict_on_batch call of the solution's network, "
                     f"measured before each grade: median {statistics.median(calls):.2f} ms, {min(calls):.2f} to "
                     f"{max(calls):.2f} ms.")
    lost = [record for record in records if record["agent"] in agents and record["lost"]]
    for record in lost:
        lines.append(f"Lost: {line(record)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30, help="full grades per agent (default: 30)")
    parser.add_argument("--agents", default=",".join(AGENTS),
                        help=f"comma-separated, graded in this order (default: {','.join(AGENTS)})")
    parser.add_argument("--seeds-from", type=int, default=1, help="the first grader seed; one seed per grade "
                                                                  "(default: 1, so seeds 1 to --runs)")
    parser.add_argument("--jobs", type=int, default=1, help="grades side by side (default: 1; times are for 1)")
    parser.add_argument("--cache", type=Path, default=CACHE, help="folder for the recorded grades")
    parser.add_argument("--replay", action="store_true",
                        help=f"only print the tables of {DATA.relative_to(ROOT)}, grading nothing")
    arguments = parser.parse_args(argv)
    agents = [agent.strip() for agent in arguments.agents.split(",") if agent.strip()]
    unknown = sorted(set(agents) - set(AGENTS))
    if unknown:
        parser.error(f"unknown agents {', '.join(unknown)} (choose from {', '.join(AGENTS)})")
    if arguments.replay:
        records = load_packed()
    else:
        seeds = list(range(arguments.seeds_from, arguments.seeds_from + arguments.runs))
        record_all(agents, seeds, max(1, arguments.jobs), arguments.cache)
        records = load_packed()
    print(tables(records, agents))


if __name__ == "__main__":
    main()
