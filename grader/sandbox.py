"""Running a submission in a child process, with a time limit on everything it does.

One child per submission imports TensorFlow and the file once (about 3 s) and
then answers the checks' operations one after the other. A crash, a hang or
an ``os._exit`` ends only that child: the operation is reported as what
happened, and the next operation gets a fresh child. Children are started
with the spawn method on every OS, as they would be on Windows and macOS.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import threading
import time
import warnings
from typing import Any

import numpy as np

from grader import wire
from grader.envs import make_env

KIT_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IMPORT_TIMEOUT = 90.0
"""Seconds for the child to import TensorFlow and the submission."""


def memory_limit() -> int:
    """Resident bytes a submission's process may use (TensorFlow alone takes about 0.5 GB).

    4 GB, or GRADER_MEMORY_LIMIT_MB; enforced where the OS tells a process's
    memory cheaply (Linux's /proc), not elsewhere.
    """
    return int(os.environ.get("GRADER_MEMORY_LIMIT_MB", "4096")) * 1024 * 1024


STOP = threading.Event()
"""Set to end every running child at once (Ctrl-C in a batch)."""


def resident_bytes(pid: int) -> int | None:
    """The process's resident memory, where the OS tells it cheaply (Linux); None elsewhere."""
    try:
        with open(f"/proc/{pid}/statm", encoding="ascii") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return None


@dataclasses.dataclass
class Outcome:
    """What one operation came to: a value, or the reason there is none."""

    value: Any = None
    error: dict | None = None
    seconds: float = 0.0
    output: str = ""
    output_chars: int = 0

    @property
    def ok(self) -> bool:
        return self.error is None


class RecordedEnv:
    """A grader-side env and the record of every reset and step made on it."""

    def __init__(self, env_id: str, seed: int, max_episode_steps: int | None = None):
        keywords = {"max_episode_steps": max_episode_steps} if max_episode_steps else {}
        self.env = make_env(env_id, **keywords)
        self.env_id = env_id
        self.max_episode_steps = max_episode_steps or self.env.spec.max_episode_steps
        self.seed = seed
        self.resets = 0
        self.events: list[dict] = []
        self.problems: list[str] = []
        self.episode_over = True

    def description(self) -> dict:
        space = self.env.observation_space
        return {"id": self.env_id, "low": space.low, "high": space.high, "n": int(self.env.action_space.n),
                "max_episode_steps": self.max_episode_steps}

    def handle(self, method: str, arguments: list) -> tuple[str, Any]:
        if method == "reset":
            # Seeded once, then the env's own generator: every episode differs.
            seed = self.seed if self.resets == 0 else None
            self.resets += 1
            observation, info = self.env.reset(seed=seed)
            self.events.append({"kind": "reset", "observation": observation})
            self.episode_over = False
            return "env_reply", (observation, {})
        if method == "step":
            action = arguments[0] if arguments else None
            valid = _as_action(action, int(self.env.action_space.n))
            if valid is None:
                problem = (f"env.step() got {_action_text(action)}; an action is one int in "
                           f"range({int(self.env.action_space.n)})")
                self.problems.append(problem)
                return "env_error", problem
            if not self.events:
                self.problems.append("env.step() was called before env.reset()")
                return "env_error", "Cannot call env.step() before calling env.reset()"
            with warnings.catch_warnings():  # stepping past the end is recorded, not warned about
                warnings.simplefilter("ignore")
                observation, reward, terminated, truncated, _info = self.env.step(valid)
            self.events.append({"kind": "step", "action": valid, "observation": observation, "reward": float(reward),
                                "terminated": bool(terminated), "truncated": bool(truncated),
                                "after_end": self.episode_over})
            if terminated or truncated:
                self.episode_over = True
            return "env_reply", (observation, float(reward), bool(terminated), bool(truncated), {})
        return "env_error", f"the grader's env has no method {method!r}"

    def episodes(self) -> list[dict]:
        """The record cut into episodes: observations seen, actions, rewards, how each ended."""
        episodes: list[dict] = []
        for event in self.events:
            if event["kind"] == "reset":
                episodes.append({"observations": [event["observation"]], "actions": [], "rewards": [],
                                 "terminated": False, "truncated": False, "steps_after_end": 0})
                continue
            episode = episodes[-1]
            if event["after_end"]:
                episode["steps_after_end"] += 1
            episode["actions"].append(event["action"])
            episode["rewards"].append(event["reward"])
            episode["observations"].append(event["observation"])
            episode["terminated"] = episode["terminated"] or event["terminated"]
            episode["truncated"] = episode["truncated"] or event["truncated"]
        return episodes


def _as_action(action: Any, num_actions: int) -> int | None:
    if isinstance(action, (bool, np.bool_)):
        return None
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        action = action[()]
    if isinstance(action, (int, np.integer)) and 0 <= int(action) < num_actions:
        return int(action)
    return None


def _action_text(action: Any) -> str:
    if isinstance(action, np.ndarray):
        return f"a numpy array of shape {action.shape}"
    if isinstance(action, wire.Opaque):
        return f"a {action.type_name} ({action.text[:60]})"
    return f"{type(action).__name__} {action!r}"[:100]


class Sandbox:
    """The child process of one submission, restarted when an operation kills it."""

    def __init__(self, path: str, seed: int):
        self.path = os.path.abspath(path)
        self.seed = seed
        self.process = None
        self.connection = None
        self.load: dict | None = None
        self.starts = 0
        self.stop = threading.Event()
        """Set to end this child's current and future operations (a check run alongside is cancelled)."""

    # -- life cycle ----------------------------------------------------------

    def start(self) -> dict:
        """Start a child and import the submission; returns the import report."""
        self.close()
        context = multiprocessing.get_context("spawn")
        parent_end, child_end = context.Pipe(duplex=True)
        from grader import worker

        self.process = context.Process(target=worker.main, args=(child_end, self.path, self.seed, KIT_ROOT),
                                       daemon=True, name="grader-submission")
        self.process.start()
        child_end.close()
        self.connection = parent_end
        self.starts += 1
        start = time.monotonic()
        message = self._receive(time.monotonic() + IMPORT_TIMEOUT)
        if isinstance(message, Outcome):  # died or hung while importing
            kind = message.error["kind"]
            what = {"timeout": f"importing the file did not finish within {IMPORT_TIMEOUT:.0f} s",
                    "died": message.error["message"].replace("the process", "importing the file")}.get(
                kind, "importing the file: " + message.error["message"])
            self.load = {"error": {"type": kind, "kind": "import_" + kind, "message": what, "traceback": ""},
                         "seconds": time.monotonic() - start, "output": "", "output_chars": 0}
            self.kill()
        else:
            self.load = message[1]
        return self.load

    def close(self) -> None:
        if self.process is not None:
            if self.process.is_alive():
                try:
                    self.connection.send_bytes(wire.dumps(("stop", "", {})))
                except (OSError, ValueError):
                    pass
                self.process.join(timeout=1.0)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout=5.0)
        if self.connection is not None:
            self.connection.close()
        self.process = None
        self.connection = None

    def kill(self) -> None:
        """End the child at once: it hangs, crashed, or used too much."""
        if self.process is not None and self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5.0)
        self.close()

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    # -- operations ----------------------------------------------------------

    def call(self, name: str, arguments: dict | None = None, timeout: float = 30.0,
             envs: dict[int, RecordedEnv] | None = None) -> Outcome:
        """Run operation ``name`` in the child, serving its env calls, within ``timeout`` seconds."""
        if not self.alive:
            load = self.start()
            if "error" in load:
                return Outcome(error={"kind": "import", "type": "ImportFailed", "message": "the file could not be imported",
                                      "traceback": ""})
        deadline = time.monotonic() + timeout
        self.connection.send_bytes(wire.dumps(("op", name, arguments or {})))
        while True:
            message = self._receive(deadline)
            if isinstance(message, Outcome):
                if message.error and message.error["kind"] == "timeout":
                    message.error["message"] = f"did not finish within {timeout:.0f} s"
                self.kill()  # the next operation gets a fresh child
                return message
            kind = message[0]
            if kind == "env" and envs is not None and message[1] in envs:
                _kind, handle, method, env_arguments = message
                reply = envs[handle].handle(method, env_arguments)
                self.connection.send_bytes(wire.dumps(reply))
                continue
            if kind == "result":
                result = message[1]
                return Outcome(value=result.get("value"), error=result.get("error"), seconds=result.get("seconds", 0.0),
                               output=result.get("output", ""), output_chars=result.get("output_chars", 0))
            self.close()
            return Outcome(error={"kind": "protocol", "type": "ProtocolError",
                                  "message": f"the submission's process sent an unexpected message ({kind!r})",
                                  "traceback": ""})

    def _receive(self, deadline: float):
        """The child's next message, or an Outcome saying why there is none."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return Outcome(error={"kind": "timeout", "type": "Timeout", "message": "timed out", "traceback": ""})
            if STOP.is_set() or self.stop.is_set():
                return Outcome(error={"kind": "interrupted", "type": "Interrupted", "traceback": "",
                                      "message": "grading was interrupted"})
            memory = resident_bytes(self.process.pid)
            if memory is not None and memory > memory_limit():
                return Outcome(error={"kind": "memory", "type": "MemoryLimit", "traceback": "",
                                      "message": f"used more than {memory_limit() // 2**20:,} MB of memory "
                                                 f"({memory // 2**20:,} MB) and was stopped"})
            try:
                if self.connection.poll(min(remaining, 0.25)):
                    return wire.loads(self.connection.recv_bytes(maxlength=64 * 1024 * 1024))
            except (EOFError, OSError):
                pass
            except (ValueError, UnicodeDecodeError, KeyError):
                return Outcome(error={"kind": "protocol", "type": "ProtocolError",
                                      "message": "the submission's process sent something that is not data",
                                      "traceback": ""})
            else:
                if self.process.is_alive():
                    continue
            self.process.join(timeout=2.0)
            code = self.process.exitcode
            return Outcome(error={"kind": "died", "type": "ProcessDied", "traceback": "",
                                  "message": f"the process ended with exit code {code}" + _exit_hint(code)})


def _exit_hint(code: int | None) -> str:
    if code is None:
        return ""
    if code < 0:
        return f" (killed by signal {-code}: a crash in native code, or out of memory)"
    return " (os._exit() or a crash)"


def play_in_lockstep(sandbox: Sandbox, handle: int, env_id: str, seeds: list[int], timeout: float,
                     give_up_below: float | None = None) -> dict:
    """Play one episode per seed on the grader's envs, the submission's get_action choosing.

    The envs live here; the child sees only observations and answers with
    actions. All episodes advance together, one message per time step.
    With ``give_up_below``, play stops as soon as the finished episodes make a
    mean of that much impossible, even if every running episode reached the
    env's best total (its time limit, at one point per step): the result then
    has ``gave_up`` and the total of the episode that settled it.
    """
    envs = [make_env(env_id) for _ in seeds]
    try:
        return _play(sandbox, handle, envs, seeds, timeout, give_up_below)
    finally:
        for env in envs:
            env.close()


def _play(sandbox: Sandbox, handle: int, envs: list, seeds: list[int], timeout: float,
          give_up_below: float | None) -> dict:
    observations = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds)]
    best_total = float(envs[0].spec.max_episode_steps or 0)
    allowed_shortfall = None if give_up_below is None else len(seeds) * (best_total - give_up_below)
    shortfall = 0.0
    totals = [0.0 for _ in seeds]
    running = list(range(len(envs)))
    deadline = time.monotonic() + timeout
    calls = 0
    seconds_in_child = 0.0
    while running:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return {"error": f"the evaluation did not finish within {timeout:.0f} s "
                             f"({calls} get_action calls answered)", "totals": totals}
        outcome = sandbox.call("act", {"handle": handle, "observations": [observations[i] for i in running]},
                               timeout=remaining)
        if not outcome.ok:
            return {"error_outcome": outcome, "totals": totals}
        seconds_in_child += outcome.seconds
        actions = outcome.value["actions"]
        calls += len(actions)
        still_running = []
        for index, action in zip(running, actions):
            valid = _as_action(action, int(envs[index].action_space.n))
            if valid is None:
                return {"error": f"get_action returned {action['bad'] if isinstance(action, dict) else action!r}; "
                                 f"an action is one int in range({int(envs[index].action_space.n)})",
                        "totals": totals}
            observation, reward, terminated, truncated, _info = envs[index].step(valid)
            totals[index] += float(reward)
            observations[index] = observation
            if not (terminated or truncated):
                still_running.append(index)
            elif allowed_shortfall is not None:
                shortfall += best_total - totals[index]
                if shortfall > allowed_shortfall + 1e-9:
                    return {"gave_up": True, "settled_by": totals[index], "totals": totals, "calls": calls}
        running = still_running
    return {"totals": totals, "calls": calls, "seconds_per_call": seconds_in_child / max(calls, 1)}
