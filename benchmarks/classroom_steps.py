"""Wall time of each step of the GitHub Classroom workflow, run here the way the runner runs it.

    python benchmarks/classroom_steps.py                  # every graded step, on the template and the solution
    python benchmarks/classroom_steps.py --fresh-install  # and first a fresh venv's pip install -r requirements.txt,
                                                          # from pip's cache and without it (every wheel downloaded)

The kit is laid out as ``python -m grader handout`` and then ``classroom`` lay it out,
once with the untouched template and once with the solution as the student's
``agent_template.py``. Each step's ``command`` then runs as
``autograding-command-grader`` runs it: in a shell, in the repository's
folder, with only ``PATH`` and ``HOME`` in its environment, and with the
``${{ runner.temp }}`` expression filled in, after the seed step has written
the seed there. One step at a time, as on the runner.
``tests/test_classroom.py`` runs the same steps and checks their exit codes.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def workflow_steps(folder: Path) -> list[dict]:
    """The steps of the folder's .github/workflows/classroom.yml, as GitHub reads them."""
    import yaml

    from grader.classroom import WORKFLOW

    workflow = yaml.safe_load((folder / WORKFLOW).read_text(encoding="utf-8"))
    (job,) = workflow["jobs"].values()
    return job["steps"]


def graded_steps(steps: list[dict]) -> list[dict]:
    from grader.classroom import COMMAND_GRADER

    return [step for step in steps if step.get("uses") == COMMAND_GRADER]


def lay_out(folder: Path, student_file: Path | None = None, budget: float = 600.0) -> None:
    """The students' kit with the Classroom workflow in folder; student_file (if given) as their agent_template.py."""
    for command in (["handout", "--out", str(folder)], ["classroom", "--out", str(folder), "--budget", f"{budget:g}"]):
        completed = subprocess.run([sys.executable, "-m", "grader", *command], cwd=ROOT, capture_output=True, text=True)
        if completed.returncode != 0:
            raise RuntimeError(completed.stdout + completed.stderr)
    if student_file is not None:
        shutil.copy(student_file, folder / "agent_template.py")


def runner_environment(home: Path) -> dict[str, str]:
    """What the command grader passes to a command: PATH (with this Python first, as setup-python puts its
    own) and HOME, nothing else."""
    return {"PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""), "HOME": str(home)}


def write_seed(steps: list[dict], runner_temp: Path, seed: str) -> None:
    """Run the workflow's seed step (the one given the secret) with GRADER_SEED=seed, as a `run:` step runs."""
    step = next(step for step in steps if "GRADER_SEED" in step.get("env", {}))
    environment = {**runner_environment(runner_temp), "GRADER_SEED": seed, "RUNNER_TEMP": str(runner_temp)}
    subprocess.run(["bash", "-e", "-c", step["run"]], env=environment, check=True, capture_output=True)


def run_command(command: str, folder: Path, runner_temp: Path, timeout: float) -> dict:
    """One step's command (or setup-command), as the command grader runs it: exit code, output, seconds."""
    command = command.replace("${{ runner.temp }}", str(runner_temp))
    start = time.monotonic()
    completed = subprocess.run(["bash", "-c", command], cwd=folder, env=runner_environment(runner_temp),
                               capture_output=True, text=True, timeout=timeout)
    return {"code": completed.returncode, "output": completed.stdout, "errors": completed.stderr,
            "seconds": time.monotonic() - start}


def fresh_install_seconds(folder: Path, cached: bool) -> float:
    """A new virtual environment, then pip install -r requirements.txt: from pip's cache (what setup-python's
    pip cache gives a runner after the first push) or downloading every wheel (the first push)."""
    venv = folder / f"fresh-venv-{'cached' if cached else 'downloaded'}"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    start = time.monotonic()
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "-r",
                    str(ROOT / "requirements.txt"), *([] if cached else ["--no-cache-dir"])], check=True)
    return time.monotonic() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fresh-install", action="store_true", help="also time a fresh venv's pip install")
    parser.add_argument("--budget", type=float, default=600.0)
    arguments = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from benchmarks.grader_time import machine_speed

    before = machine_speed()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        if arguments.fresh_install:
            for cached in (False, True):
                seconds = fresh_install_seconds(scratch, cached)
                print(f"fresh pip install -r requirements.txt, {'from the cache' if cached else 'downloading'}: "
                      f"{seconds:.0f} s", flush=True)
        kits = {"the template": None, "the solution": ROOT / "agent_solution.py"}
        rows: dict[str, dict[str, dict]] = {}
        for name, student_file in kits.items():
            folder = scratch / name.replace(" ", "-")
            lay_out(folder, student_file, arguments.budget)
            steps = workflow_steps(folder)
            runner_temp = scratch / f"temp-{folder.name}"
            runner_temp.mkdir()
            write_seed(steps, runner_temp, "4242")
            for step in graded_steps(steps):
                timeout = float(step["with"]["timeout"]) * 60
                setup = run_command(step["with"]["setup-command"], folder, runner_temp, timeout)
                graded = run_command(step["with"]["command"], folder, runner_temp, timeout)
                rows.setdefault(step["id"], {"timeout": step["with"]["timeout"]})[name] = {"setup": setup,
                                                                                          "graded": graded}
                print(f"{name}, {step['id']}: setup {setup['seconds']:.1f} s, command {graded['seconds']:.1f} s, "
                      f"exit {graded['code']}", flush=True)
    print("\n| step | timeout | setup-command | the template: command (exit) | the solution: command (exit) |")
    print("|---|---|---|---|---|")
    for step_id, row in rows.items():
        setups = [row[name]["setup"]["seconds"] for name in kits]
        cells = [f"{row[name]['graded']['seconds']:.1f} s ({row[name]['graded']['code']})" for name in kits]
        print(f"| `{step_id}` | {row['timeout']} min | {min(setups):.1f}-{max(setups):.1f} s | {' | '.join(cells)} |")
    totals = {name: sum(row[name]["setup"]["seconds"] + row[name]["graded"]["seconds"] for row in rows.values())
              for name in kits}
    print("| all steps | | | " + " | ".join(f"{totals[name]:.0f} s" for name in kits) + " |")
    print(f"\nMachine speed: one predict_on_batch call took {before:.2f} ms before the runs and "
          f"{machine_speed():.2f} ms after.")


if __name__ == "__main__":
    main()
