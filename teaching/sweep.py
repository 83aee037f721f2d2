"""``python agent_solution.py sweep``: train every combination of settings over several seeds.

Prints a table of the medians per setting, writes one CSV row per run and
plots the comparison; each run is capped in iterations and seconds, so a
setting that never solves costs a bounded time.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import time

import gymnasium as gym
import numpy as np

from kitcore.envs import ENV_ID
from teaching.plots import plot_sweep
from teaching.run import evaluate, new_agent, train_agent
from teaching.settings import Settings, positive_float, positive_int


def number_list(kind):
    """An argparse type: comma-separated positive numbers of ``kind``."""
    def parse(text: str):
        try:
            values = [kind(part) for part in text.split(",") if part.strip()]
        except ValueError as error:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from error
        if not values or any(value <= 0 for value in values):
            raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
        return values
    return parse


def sweep_arguments(argv: list[str]) -> argparse.Namespace:
    """The sweep's command line, read and checked (argparse exits with its usage error on a wrong one)."""
    parser = argparse.ArgumentParser(
        prog="python agent_solution.py sweep", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Train every combination of settings over several seeds; print, save and plot the comparison.")
    parser.add_argument("--env", metavar="ID", default=ENV_ID, help="the gymnasium env id")
    # one name per setting, the lecture's own flag's (argparse takes --hidden for short, as in the lecture)
    parser.add_argument("--hidden-units", metavar="N,N,...", type=number_list(int), default="8,32,128",
                        help="units in the hidden layer, a list")
    parser.add_argument("--episodes", metavar="N,N,...", type=number_list(int), default="16,64",
                        help="episodes played per iteration, a list")
    parser.add_argument("--percentile", metavar="P,P,...", type=number_list(float), default="50,70,90",
                        help="the elite's reward percentile, a list")
    parser.add_argument("--seeds", metavar="N", type=positive_int, default=3, help="seeds 1..N per setting")
    parser.add_argument("--iterations", metavar="N", type=positive_int, default=60, help="the cap on iterations per run")
    parser.add_argument("--max-seconds", metavar="S", type=positive_float, default=60.0, help="the cap on training time per run")
    parser.add_argument("--eval-episodes", metavar="N", type=positive_int, default=100,
                        help="evaluation episodes after each run's training")
    parser.add_argument("--csv", metavar="PATH", default="sweep.csv", help="where to write one row per run")
    parser.add_argument("--plot", metavar="PATH", default="sweep.png", help="where to save the comparison plot")
    parser.add_argument("--no-plot", action="store_true", help="draw no plot")
    arguments = parser.parse_args(argv)
    if any(p > 100 for p in arguments.percentile):
        parser.error("--percentile: values must be between 0 and 100")
    if arguments.env not in gym.registry:
        parser.error(f"--env: unknown gymnasium env id {arguments.env!r}")
    return arguments


def sweep_main(agent_class: type, argv: list[str]) -> int:
    """``python agent_solution.py sweep``: how model size, batch size and percentile change the result."""
    arguments = sweep_arguments(argv)
    settings_grid = [(hidden, episodes, percentile) for hidden in arguments.hidden_units
                     for episodes in arguments.episodes for percentile in arguments.percentile]
    total = len(settings_grid) * arguments.seeds
    threshold = gym.spec(arguments.env).reward_threshold
    runs = []
    start = time.perf_counter()
    for hidden, episodes, percentile in settings_grid:
        for seed in range(1, arguments.seeds + 1):
            run = one_run(agent_class, arguments, (hidden, episodes, percentile, seed), threshold)
            runs.append(run)
            done, elapsed = len(runs), time.perf_counter() - start
            outcome = "stopped solved" if run["stopped"] else "capped"
            print(f"[{done}/{total}] hidden units {hidden}, episodes {episodes}, percentile {percentile:g}, "
                  f"seed {seed}: {outcome} after {run['iterations']} iterations ({run['seconds']:.1f} s), "
                  f"eval {run['eval_mean']:.1f}; elapsed {elapsed:.0f} s, "
                  f"about {elapsed / done * (total - done):.0f} s left", flush=True)
    elapsed = time.perf_counter() - start
    rows = summarise(runs, settings_grid)
    print("\n" + sweep_table(rows, arguments))
    print(f"\n{total} runs in {elapsed:.0f} s; one predict_on_batch call of the agent's network: "
          f"{predict_cost_ms(agent_class, arguments.env):.2f} ms (the machine's speed, for comparing times)")
    write_sweep_csv(arguments.csv, runs)
    print(f"\nRuns written to {arguments.csv}")
    if not arguments.no_plot:
        plot_sweep(arguments.plot, rows, bar=threshold, evaluation_episodes=arguments.eval_episodes)
        print(f"Comparison plot saved to {os.path.abspath(arguments.plot)}")
    return 0


def one_run(agent_class: type, arguments: argparse.Namespace, setting: tuple, threshold: float | None) -> dict:
    """Train one setting ``(hidden units, episodes, percentile, seed)`` within the caps, evaluate it: its CSV row."""
    hidden, episodes, percentile, seed = setting
    settings = Settings(env=arguments.env, seed=seed, iterations=arguments.iterations, episodes=episodes,
                        percentile=percentile, agent={"hidden_units": hidden})
    agent, means, _bounds, seconds = train_agent(agent_class, settings, max_seconds=arguments.max_seconds, quiet=True)
    eval_mean = float(np.mean(evaluate(agent, arguments.env, arguments.eval_episodes, seed)))
    stopped = len(means) >= 2 and threshold is not None and min(means[-2:]) >= threshold
    return {"hidden_units": hidden, "episodes": episodes, "percentile": percentile, "seed": seed,
            "stopped": stopped, "solved": threshold is not None and eval_mean >= threshold,
            "iterations": len(means), "episodes_played": len(means) * episodes,
            "seconds": round(seconds, 2), "eval_mean": round(eval_mean, 1)}


def predict_cost_ms(agent_class: type, env_id: str, calls: int = 500) -> float:
    """ms per ``predict_on_batch`` call on one observation, of a fresh network of ``agent_class`` for ``env_id``."""
    agent = new_agent(agent_class, Settings(env=env_id))
    observation = np.zeros((1, agent.observations), dtype=np.float32)
    for _ in range(50):  # warm-up: the first calls build the predict function
        agent.model.predict_on_batch(observation)
    start = time.perf_counter()
    for _ in range(calls):
        agent.model.predict_on_batch(observation)
    return (time.perf_counter() - start) / calls * 1000


def summarise(runs: list[dict], settings_grid) -> list[dict]:
    rows = []
    for hidden, episodes, percentile in settings_grid:
        mine = [r for r in runs if (r["hidden_units"], r["episodes"], r["percentile"]) == (hidden, episodes, percentile)]
        rows.append({
            "hidden_units": hidden, "episodes": episodes, "percentile": percentile,
            "solved": sum(r["solved"] for r in mine), "runs": len(mine),
            "capped": sum(not r["stopped"] for r in mine),
            "iterations": statistics.median(r["iterations"] for r in mine),
            "episodes_played": statistics.median(r["episodes_played"] for r in mine),
            "seconds": statistics.median(r["seconds"] for r in mine),
            "eval_mean": statistics.median(r["eval_mean"] for r in mine),
        })
    return rows


def sweep_table(rows: list[dict], arguments) -> str:
    lines = ["| hidden units | episodes | percentile | solved (eval >= 195) | median iterations | median episodes | "
             "median seconds | median eval mean |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        capped = f", {row['capped']} capped" if row["capped"] else ""
        lines.append(f"| {row['hidden_units']} | {row['episodes']} | {row['percentile']:g} | {row['solved']}/{row['runs']}"
                     f"{capped} | {row['iterations']:g} | {row['episodes_played']:g} | {row['seconds']:.1f} | "
                     f"{row['eval_mean']:.1f} |")
    lines.append(f"\nA run is capped at {arguments.iterations} iterations or {arguments.max_seconds:g} s of "
                 "training; its figures then count the cap, not a time to solve.")
    return "\n".join(lines)


def write_sweep_csv(path: str, runs: list[dict]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(runs[0]))
        writer.writeheader()
        writer.writerows(runs)
