"""Gradescope's defaults for a new assignment, here: the bundle's ``run_autograder`` inside a cgroup of 768 MB and
half a CPU, timed, with the peak memory of all its processes together.

    python benchmarks/gradescope_limits.py                      # the solution and the template, seed 99
    python benchmarks/gradescope_limits.py --runs 3 --textbook  # also the student-style (textbook) agent, 3 seeds
    python benchmarks/gradescope_limits.py --fresh-venv --textbook --slow  # cold, as a fresh container; and the
                                                                # longest grade (training until the budget ends)

Gradescope gives a new assignment's autograder 768 MB, 0.5 CPU and a 10-minute
overall timeout (``../shared/FACTS.md``, "Platforms"). The bundle is laid out
as ``/autograder`` (``source/``, ``submission/``, ``results/``) under
``GRADESCOPE_ROOT``, and ``run_autograder`` runs in a cgroup with those limits:
cgroup v2 (``memory.max``, ``cpu.max``, ``memory.peak``) where its memory and cpu
controllers can be had, else cgroup v1 (``memory.limit_in_bytes``,
``cpu.cfs_quota_us``, ``memory.max_usage_in_bytes``). The group is made inside
the cgroup this process is in (v1 memory), so the grade stays accounted where
this process is.

The cgroup's peak counts the page cache its processes brought in, as
Gradescope's container does; pages already cached by an earlier run on this
machine are charged to whoever read them first, so the resident memory of the
processes (sampled every 0.1 s: anonymous memory, the part that cannot be
reclaimed) is reported beside it. ``tests/test_gradescope_limits.py`` runs the
solution this way and holds the report to being complete.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEMORY_BYTES = 768 * 2**20
CPU_QUOTA, CPU_PERIOD = 50_000, 100_000
"""Half a CPU: 50 ms of every 100 ms (cgroup v2's cpu.max "50000 100000")."""
TIMEOUT_SECONDS = 600
"""Gradescope's default overall timeout: 10 minutes."""


class Unavailable(Exception):
    """No memory and cpu cgroup can be made here."""


def _own_v1_path(controller: str) -> str:
    with open("/proc/self/cgroup", encoding="ascii") as handle:
        for line in handle:
            _number, controllers, path = line.rstrip("\n").split(":", 2)
            if controller in controllers.split(","):
                return path
    return "/"


class LimitedGroup:
    """A cgroup (v2, else v1) with Gradescope's memory and CPU limits; ``preexec`` moves a child into it."""

    def __init__(self, name: str, memory_bytes: int = MEMORY_BYTES, quota: int = CPU_QUOTA, period: int = CPU_PERIOD):
        self.name = f"{name}-{os.getpid()}-{time.monotonic_ns()}"
        self.memory_bytes = memory_bytes
        self.paths: list[Path] = []
        self.version = None
        if os.geteuid() != 0:
            raise Unavailable("making a cgroup needs root")
        unified = self._v2_parent()
        try:
            if unified is not None:
                self._make_v2(unified, memory_bytes, quota, period)
            else:
                self._make_v1(memory_bytes, quota, period)
        except OSError as error:
            self.remove()
            raise Unavailable(f"cannot make the cgroup: {error}") from error

    @staticmethod
    def _v2_parent() -> Path | None:
        """A cgroup v2 folder whose children can have the memory and cpu controllers, or None."""
        for mount in (Path("/sys/fs/cgroup"), Path("/sys/fs/cgroup/unified")):
            controllers = mount / "cgroup.subtree_control"
            try:
                if {"memory", "cpu"} <= set(controllers.read_text().split()):
                    return mount
            except OSError:
                continue
        return None

    def _make_v2(self, parent: Path, memory_bytes: int, quota: int, period: int) -> None:
        group = parent / self.name
        group.mkdir()
        self.paths = [group]
        self.version = 2
        (group / "memory.max").write_text(str(memory_bytes))
        (group / "memory.swap.max").write_text("0") if (group / "memory.swap.max").exists() else None
        (group / "cpu.max").write_text(f"{quota} {period}")

    def _make_v1(self, memory_bytes: int, quota: int, period: int) -> None:
        memory_root, cpu_root = Path("/sys/fs/cgroup/memory"), Path("/sys/fs/cgroup/cpu")
        if not (memory_root / "memory.limit_in_bytes").exists() or not (cpu_root / "cpu.cfs_quota_us").exists():
            raise Unavailable("no cgroup v1 memory and cpu controllers (and no cgroup v2 with them)")
        memory = memory_root / _own_v1_path("memory").lstrip("/") / self.name
        cpu = cpu_root / _own_v1_path("cpu").lstrip("/") / self.name
        memory.mkdir()
        self.paths = [memory]
        cpu.mkdir()
        self.paths.append(cpu)
        self.version = 1
        (memory / "memory.limit_in_bytes").write_text(str(memory_bytes))
        if (memory / "memory.memsw.limit_in_bytes").exists():
            try:  # no swap beyond the limit, as in a container with no swap
                (memory / "memory.memsw.limit_in_bytes").write_text(str(memory_bytes))
            except OSError:
                pass
        (cpu / "cpu.cfs_period_us").write_text(str(period))
        (cpu / "cpu.cfs_quota_us").write_text(str(quota))

    def preexec(self) -> None:
        """In the child, before exec: join the group (every process it starts is in it too)."""
        for path in self.paths:
            (path / "cgroup.procs").write_text(str(os.getpid()))

    def _read(self, name: str, index: int = 0) -> str:
        return (self.paths[index] / name).read_text()

    def peak_bytes(self) -> int:
        """The group's peak memory use, page cache included."""
        return int(self._read("memory.peak" if self.version == 2 else "memory.max_usage_in_bytes"))

    def stat(self) -> dict[str, int]:
        text = self._read("memory.stat")
        pairs = (line.split() for line in text.splitlines())
        return {pair[0]: int(pair[1]) for pair in pairs if len(pair) == 2}

    def anonymous_bytes(self) -> int:
        stat = self.stat()
        return stat.get("anon", stat.get("total_rss", stat.get("rss", 0)))

    def oom_kills(self) -> int:
        text = self._read("memory.events" if self.version == 2 else "memory.oom_control")
        fields = dict(line.split() for line in text.splitlines() if len(line.split()) == 2)
        return int(fields.get("oom_kill", 0))

    def processes(self) -> list[int]:
        return [int(pid) for pid in self._read("cgroup.procs").split()]

    def remove(self) -> None:
        """Kill what is left in the group, then remove it."""
        for path in reversed(self.paths):
            for _attempt in range(50):
                try:
                    pids = [int(pid) for pid in (path / "cgroup.procs").read_text().split()]
                except OSError:
                    break
                if not pids:
                    break
                for pid in pids:
                    try:
                        os.kill(pid, 9)
                    except ProcessLookupError:
                        pass
                time.sleep(0.1)
            try:
                path.rmdir()
            except OSError:
                pass


def available() -> str | None:
    """Why no limited cgroup can be made here, or None."""
    try:
        LimitedGroup("probe").remove()
    except Unavailable as error:
        return str(error)
    return None


def unzip(archive: Path, folder: Path) -> None:
    with zipfile.ZipFile(archive) as zipped:
        zipped.extractall(folder)
        for info in zipped.infolist():  # zipfile drops the executable bits
            mode = (info.external_attr >> 16) & 0o777
            if mode:
                os.chmod(folder / info.filename, mode)


def lay_out(root: Path, submission: Path, seed: int = 99, extra: tuple[str, ...] = ()) -> None:
    """Gradescope's /autograder under root: the bundle (made with the kit's defaults) in source/, the file in
    submission/."""
    bundle = root.parent / f"{root.name}-autograder.zip"
    made = subprocess.run([sys.executable, "-m", "grader", "bundle", "--out", str(bundle), "--seed", str(seed),
                           *extra], cwd=ROOT, capture_output=True, text=True)
    if made.returncode != 0:
        raise RuntimeError(made.stdout + made.stderr)
    (root / "source").mkdir(parents=True)
    unzip(bundle, root / "source")
    (root / "submission").mkdir()
    shutil.copy(submission, root / "submission" / "agent_template.py")


def fresh_python(folder: Path) -> tuple[Path, float]:
    """A new virtual environment with the kit's requirements (as Gradescope's setup.sh installs them), its files
    then dropped from the page cache, so that a grade run with it reads them from disk, as a fresh container does
    (and its cgroup is charged for them): (its bin folder, seconds the install took)."""
    venv = folder / "fresh-venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    start = time.monotonic()
    subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "-r",
                    str(ROOT / "requirements.txt")], check=True)
    seconds = time.monotonic() - start
    evict(venv)
    return venv / "bin", seconds


def evict(folder: Path) -> None:
    """Write back, then drop from the page cache, every file under folder (files no other process has mapped)."""
    for path in folder.rglob("*"):
        if path.is_file() and not path.is_symlink():
            try:
                descriptor = os.open(path, os.O_RDONLY)
            except OSError:
                continue
            try:
                os.fdatasync(descriptor)
                os.posix_fadvise(descriptor, 0, 0, os.POSIX_FADV_DONTNEED)
            except OSError:
                pass
            finally:
                os.close(descriptor)


def run_limited(root: Path, timeout: float = TIMEOUT_SECONDS, memory_bytes: int = MEMORY_BYTES,
                python_bin: Path | None = None) -> dict:
    """``run_autograder`` under root, in a cgroup with Gradescope's limits: wall time, exit code, output, the
    group's peak (page cache included), the sampled peak of anonymous memory, OOM kills and results.json."""
    group = LimitedGroup("grader-gradescope", memory_bytes=memory_bytes)
    environment = {**os.environ, "GRADESCOPE_ROOT": str(root),
                   "PATH": str(python_bin or os.path.dirname(sys.executable)) + os.pathsep + os.environ.get("PATH", "")}
    environment.pop("GRADER_SEED", None)
    environment.pop("VIRTUAL_ENV", None)
    anonymous = [0]
    done = threading.Event()

    def sample() -> None:
        while not done.wait(0.1):
            try:
                anonymous[0] = max(anonymous[0], group.anonymous_bytes())
            except (OSError, ValueError):
                pass

    sampler = threading.Thread(target=sample, daemon=True)
    try:
        start = time.monotonic()
        sampler.start()
        completed = subprocess.run(["bash", str(root / "source" / "run_autograder")], env=environment,
                                   capture_output=True, text=True, timeout=timeout, preexec_fn=group.preexec)
        seconds = time.monotonic() - start
        done.set()
        sampler.join()
        results_path = root / "results" / "results.json"
        return {"seconds": seconds, "code": completed.returncode, "output": completed.stdout,
                "errors": completed.stderr, "peak_bytes": group.peak_bytes(), "anonymous_peak_bytes": anonymous[0],
                "oom_kills": group.oom_kills(), "cgroup": f"v{group.version}",
                "results": json.loads(results_path.read_text()) if results_path.exists() else None}
    finally:
        done.set()
        group.remove()


SLOW_AGENT = """\"\"\"The lecture's agent with a train() that sleeps 80 s first: it learns, but too slowly to solve
within the budget, so the solved check trains until the budget runs out (the longest a grade can take).\"\"\"
import time

from agent_solution import Agent as Lecture


class Agent(Lecture):
    def train(self, percentile, num_iterations, num_episodes):
        time.sleep(80)
        return super().train(percentile, num_iterations, num_episodes)
"""


def lay_out_slow(root: Path, seed: int) -> None:
    """The budget-exhausting agent, with the lecture's file beside it (the submission's folder is on its path)."""
    scratch = root.parent / f"{root.name}-slow"
    scratch.mkdir()
    (scratch / "agent_template.py").write_text(SLOW_AGENT)
    lay_out(root, scratch / "agent_template.py", seed)
    shutil.copy(ROOT / "agent_solution.py", root / "submission" / "agent_solution.py")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1, help="seeds per submission (99, 100, ...)")
    parser.add_argument("--textbook", action="store_true", help="also the student-style (textbook) agent")
    parser.add_argument("--slow", action="store_true",
                        help="also an agent whose training runs until the budget is spent (the longest grade)")
    parser.add_argument("--no-template", action="store_true")
    parser.add_argument("--fresh-venv", action="store_true",
                        help="grade with a new virtual environment's Python whose files are not in the page cache, "
                             "as in a fresh container (its cgroup is charged for reading them)")
    parser.add_argument("--alongside", action="store_true", help="the bundle made with --alongside")
    arguments = parser.parse_args()
    why = available()
    if why:
        sys.exit(f"no limited cgroup here: {why}")
    submissions = {"the solution": ROOT / "agent_solution.py"}
    if not arguments.no_template:
        submissions["the untouched template"] = ROOT / "agent_template.py"
    if arguments.textbook:
        submissions["a textbook (student-style) agent"] = ROOT / "benchmarks" / "student_style_agent.py"
    if arguments.slow:
        submissions["an agent training until the budget runs out"] = None
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        python_bin = None
        if arguments.fresh_venv:
            python_bin, seconds = fresh_python(Path(scratch))
            print(f"fresh venv: pip install -r requirements.txt took {seconds:.0f} s", flush=True)
        for name, path in submissions.items():
            for run in range(arguments.runs):
                seed = 99 + run
                root = Path(scratch) / f"{(path.stem if path else 'slow')}-{seed}"
                if path is None:
                    lay_out_slow(root, seed)
                else:
                    lay_out(root, path, seed, ("--alongside",) if arguments.alongside else ())
                if python_bin is not None:
                    evict(python_bin.parent)  # every run starts cold
                outcome = run_limited(root, python_bin=python_bin)
                results = outcome["results"] or {}
                score = results.get("score")
                complete = bool(results) and len(results.get("tests", [])) == 8
                rows.append((name, seed, outcome, score, complete))
                print(f"{name}, seed {seed}: {outcome['seconds']:.0f} s, score {score}, complete {complete}, "
                      f"cgroup peak {outcome['peak_bytes'] / 2**20:.0f} MB, anonymous peak "
                      f"{outcome['anonymous_peak_bytes'] / 2**20:.0f} MB, OOM kills {outcome['oom_kills']}, "
                      f"load {os.getloadavg()[0]:.2f}", flush=True)
    print("\n| submission | seed | wall time | score | report complete | cgroup peak (page cache included) | "
          "anonymous memory, peak | OOM kills |")
    print("|---|---|---|---|---|---|---|---|")
    for name, seed, outcome, score, complete in rows:
        print(f"| {name} | {seed} | {outcome['seconds']:.0f} s | {score if score is None else f'{score:g}'} | "
              f"{'yes' if complete else 'no'} | {outcome['peak_bytes'] / 2**20:.0f} MB | "
              f"{outcome['anonymous_peak_bytes'] / 2**20:.0f} MB | {outcome['oom_kills']} |")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
