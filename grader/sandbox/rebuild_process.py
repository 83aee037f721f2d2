"""The agent's network rebuilt and played in a process of its own, so that what a child hands over costs only its
own submission: this module is the grader's end of it (``rebuild``, ``RemoteNetwork``, the rebuild process's
start and stop, ``_Server``); the rebuild process's own end is ``grader.sandbox.rebuild_server``, and the bounds
read before, ``grader.sandbox.network_bounds``.

What the child sends for train and solved (a Keras configuration and its
weights) is data written by student code. Rebuilding it takes memory and time
the configuration decides: a ``RepeatVector(50_000_000)``, three
``Dense(30000)`` claimed by a hand-written ``to_json``, 30,000 layers. So:

- ``bounds_problem`` (``grader.sandbox.network_bounds``) reads the configuration first, in the grader's process
  and without Keras, and refuses more than ``MAX_LAYERS`` layers,
  ``MAX_PARAMETERS`` parameters, or a layer that outputs more than
  ``MAX_OUTPUT`` numbers for one observation (or any size above
  ``MAX_DIMENSION``);
- what passes is rebuilt and played in **the rebuild process**: one per grader
  process, started at the first rebuild, which the grader kills (and starts
  again for the next network) when it uses more than ``memory_limit()`` or
  takes longer than its time: a hostile network then costs its own check.

The rebuild process imports nothing from the kit's folder or the working
directory, which an uncontained child could have written after the grader
started (a ``keras.py`` beside the grader once replaced its scoring): it is
started as ``python -c`` with those two folders taken off ``sys.path``, in an
empty folder of its own, and runs the sources of ``grader.sandbox.network`` and of the
modules it needs as they were read when the grader started
(``network.SOURCES``; ``rebuild_server.BOOT`` turns them into modules, then
runs ``rebuild_server.serve``, both named in what it is sent first). Before it
reads a first request it confines itself as a child does
(``grader.sandbox.containment``: Landlock, no sockets, limits), so a
configuration that exploited Keras itself would reach no file to write and no
network. It never runs student code: the configuration is rebuilt with Keras'
safe mode and no custom objects (``network.rebuild_here``).
"""

from __future__ import annotations

import atexit
import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
import time

from grader.sandbox import containment, rebuild_server, wire
from grader.sandbox.network_bounds import (  # noqa: F401 - bounds_problem and its limits, read here as before
    MAX_CONFIG_CHARS, MAX_DIMENSION, MAX_LAYERS, MAX_OUTPUT, MAX_PARAMETERS, SIZE_KEYS, bounds_problem)
from grader.sandbox.processes import resident_bytes
from grader.sandbox.rebuild_server import BOOT, write_frame

START_TIMEOUT = 120.0
"""Seconds for the rebuild process to start (its imports, Keras' where it needs it) and confine itself."""
REBUILD_TIMEOUT = 120.0
"""The most seconds one rebuild may take, the rebuild process's start included; less when the grade has less left."""
LEAST_REBUILD_SECONDS = 1.0
"""Below this much of the grade's time left, a network is not sent to be rebuilt: the grade's time limit came first."""


class NetworkRefused(ValueError):
    """The network cannot be rebuilt without running code of the submission's own, or is too large to rebuild;
    the message says why (``grader.sandbox.network`` gives it its name)."""


# -- the grader's side -------------------------------------------------------------------------------------


KIT_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def memory_limit() -> int:
    """Resident bytes the rebuild process may use: the child's limit (GRADER_MEMORY_LIMIT_MB, see
    grader.sandbox.processes.memory_limit), at most 2 GB (Keras alone takes about 0.4)."""
    return min(int(os.environ.get("GRADER_MEMORY_LIMIT_MB", "4096")) * 1024 * 1024, 2 * 1024**3)




class ServerFailed(Exception):
    """The rebuild process did not answer: the message says why (it has been stopped)."""


class ServerTimedOut(ServerFailed):
    """The rebuild process did not answer within the request's time (it has been stopped)."""


class _Server:
    """The rebuild process, from the grader's end: one per grader process, restarted after a failure."""

    def __init__(self) -> None:
        self.process: subprocess.Popen | None = None
        self.home: str | None = None
        self.answers: queue.Queue | None = None
        self.lock = threading.RLock()
        """Held around every change to the rebuild process (its start, stop, close, a request): one at a time, so that
        no stop sees a process another has just stopped (re-entrant: a request that fails stops it)."""
        self.sources: list = []
        """[module name, source] of what the rebuild process runs: grader.sandbox.network sets them when it is imported."""
        self.closed = False
        self.keras = False
        """Whether the rebuild process imports Keras at its start: from the first network that is not a stack of
        Dense layers on (``network.dense_stack``), which the process without it answers with "needs_keras"."""

    def _start(self, deadline: float = float("inf")) -> None:
        self.stop()
        self.home = tempfile.mkdtemp(prefix="grader-rebuild-")
        # The child's allowlist: never the grader's seed, nor the user's secrets. Imported here, in the grader's
        # process: the rebuild process runs this module's source and has no grader.sandbox.spawning (nor grader.seed).
        from grader.sandbox.spawning import child_environment

        environment = child_environment(os.environ)
        environment.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
        environment.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")
        environment.update(OPENBLAS_NUM_THREADS="1", HOME=self.home, TMPDIR=self.home)
        excluded = sorted({os.path.realpath(KIT_ROOT), os.path.realpath(os.getcwd())})
        self.process = subprocess.Popen(
            [sys.executable, "-c", BOOT, json.dumps(excluded)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, cwd=self.home, env=environment, start_new_session=True)
        self.answers = queue.Queue()
        threading.Thread(target=_read_answers, args=(self.process.stdout, self.answers), daemon=True,
                         name="grader-rebuild-answers").start()
        chosen = containment.mode()
        features = containment.probe("user") if chosen != "off" else containment.Features()
        plan = {"landlock": features.get("landlock", 0), "seccomp": features.get("seccomp", False),
                "workdir": self.home, "submission": [],
                "python": containment.python_folders(KIT_ROOT, [os.path.expanduser("~"), KIT_ROOT, os.getcwd()]),
                "active": chosen != "off" and sys.platform.startswith("linux")}
        setup = {"modules": self.sources, "plan": plan, "keras": self.keras, "serve": rebuild_server.__name__,
                 "network": rebuild_server.NETWORK}
        write_frame(self.process.stdin, json.dumps(setup).encode("utf-8"))
        reply = self._reply(min(time.monotonic() + START_TIMEOUT, deadline))
        if reply != {"ready": True}:
            raise ServerFailed(f"it did not start ({reply!r:.200})")

    def stop(self) -> None:
        """Kill the rebuild process, if there is one, and remove its folder; under the lock, reading it once."""
        with self.lock:
            process, self.process = self.process, None
            home, self.home = self.home, None
            if process is not None:
                try:
                    process.kill()
                    process.wait(timeout=5)
                except (OSError, subprocess.TimeoutExpired):
                    pass
                for stream in (process.stdin, process.stdout):
                    try:
                        if stream is not None:
                            stream.close()
                    except OSError:
                        pass
            if home is not None:
                import shutil

                shutil.rmtree(home, ignore_errors=True)

    def _reply(self, deadline: float):
        """The rebuild process's next answer as data; ServerFailed (and it stopped) for none within the deadline,
        more memory than its limit, its end, or anything that is not an answer."""
        while True:
            now = time.monotonic()
            if now > deadline:
                self.stop()
                raise ServerTimedOut("it took longer than its time limit")
            if self.closed:  # the grader is exiting: a start in the background ends now, and close() goes on
                self.stop()
                raise ServerFailed("the grader is exiting")
            memory = resident_bytes(self.process.pid)
            if memory is not None and memory > memory_limit():
                self.stop()
                raise ServerFailed(f"it needed more than {memory_limit() // 2**20:,} MB of memory")
            try:
                frame = self.answers.get(timeout=min(0.1, max(deadline - now, 0.001)))
            except queue.Empty:
                continue
            if frame is None:
                code = self.process.poll()
                self.stop()
                raise ServerFailed(f"it ended (exit code {code})")
            try:
                return wire.loads(frame)
            except Exception:  # noqa: BLE001 - not data: never the grader's crash
                self.stop()
                raise ServerFailed("it sent something that is not data") from None

    def _running(self) -> bool:
        process = self.process
        return process is not None and process.poll() is None

    def _start_within(self, deadline: float) -> None:
        """Start it (ServerFailed, with why, when that fails)."""
        if self.closed:
            raise ServerFailed("the grader is exiting")
        try:
            self._start(deadline)
        except ServerFailed:
            raise
        except Exception as error:  # noqa: BLE001 - the grader's own failure, said as such
            self.stop()
            raise ServerFailed(f"it could not be started ({type(error).__name__}: {error})") from None

    def _request(self, request: dict, deadline: float) -> dict:
        """Send one request to the running rebuild process; its answer (a dict)."""
        try:
            write_frame(self.process.stdin, wire.dumps(request))
        except (OSError, ValueError):
            self.stop()
            raise ServerFailed("it was not there to ask") from None
        reply = self._reply(deadline)
        if not isinstance(reply, dict):
            self.stop()
            raise ServerFailed("it answered something that is not an answer")
        return reply

    def warm(self) -> threading.Thread:
        """Start the rebuild process in the background (the thread that does), if it is not running, so that the
        first rebuild does not wait for its imports. A start that fails here is left to ``ask``, which starts it
        again and says why it could not."""

        def start() -> None:
            with self.lock:
                if self.closed or self._running():
                    return
                try:
                    self._start()
                except Exception:  # noqa: BLE001 - ask() starts it again and reports the failure
                    self.stop()

        thread = threading.Thread(target=start, daemon=True, name="grader-rebuild-warm")
        thread.start()
        return thread

    def close(self) -> None:
        """At the grader's exit: stop the rebuild process, and start no other. A start under way (``warm``) sees
        ``closed`` within 0.1 s and stops; this waits for it under the lock, then stops what is left."""
        self.closed = True
        with self.lock:
            self.stop()

    def ask(self, request: dict, timeout: float) -> dict:
        """One request, one answer (a dict), within ``timeout`` s (the rebuild process's start, when it must be
        started, included); ServerFailed when there is none."""
        deadline = time.monotonic() + timeout
        # A start in the background (warm) holds the lock: wait for it no longer than this request may take.
        if not self.lock.acquire(timeout=max(timeout, 0.001)):
            raise ServerTimedOut("it took longer than its time limit")
        try:
            if not self._running():
                self._start_within(deadline)
            reply = self._request(request, deadline)
            if reply == {"needs_keras": True} and not self.keras:
                # A network only Keras can rebuild: a rebuild process that imports it, from now on.
                self.keras = True
                self._start_within(deadline)
                reply = self._request(request, deadline)
            return reply
        finally:
            self.lock.release()


def _read_answers(stream, answers: queue.Queue) -> None:
    """The rebuild process's answers, one frame each, into ``answers``; None when it ends (or sends one that
    cannot be an answer). A thread: waiting on a pipe with select does not work everywhere (Windows)."""
    try:
        while True:
            header = stream.read(4)
            if len(header) < 4:
                break
            size = int.from_bytes(header, "big")
            if size > 256 * 1024 * 1024:
                break
            data = stream.read(size)
            if len(data) < size:
                break
            answers.put(data)
    except (OSError, ValueError):
        pass
    answers.put(None)


SERVER = _Server()
atexit.register(SERVER.close)


class RemoteNetwork:
    """A network rebuilt in the rebuild process: ``network.play`` plays it there."""

    def __init__(self, config: str, weights: list):
        self.config = config
        self.weights = weights

    def play_remotely(self, env_id: str, seeds: list, timeout: float, give_up_below: float | None) -> dict:
        request = {"op": "episodes", "config": self.config, "weights": self.weights, "env_id": env_id,
                   "seeds": [int(seed) for seed in seeds], "timeout": float(timeout), "give_up_below": give_up_below}
        try:
            reply = SERVER.ask(request, float(timeout) + 60.0)
        except ServerFailed as failure:
            return {"error": f"the grader stopped playing its episodes: {failure}", "totals": []}
        return _played(reply, len(seeds))

    def play_many_remotely(self, env_id: str, count: int, seed: int, timeout: float) -> dict:
        request = {"op": "many", "config": self.config, "weights": self.weights, "env_id": env_id,
                   "count": int(count), "seed": int(seed), "timeout": float(timeout)}
        try:
            reply = SERVER.ask(request, float(timeout) + 60.0)
        except ServerFailed as failure:
            return {"error": f"the grader stopped playing its episodes: {failure}", "totals": []}
        return _played(reply, int(count))


    def probabilities_remotely(self, observations, timeout: float):
        """The network's action probabilities for ``observations`` (an (n, d) float32 array), computed there;
        None when that fails (network.probabilities checks what comes back)."""
        request = {"op": "probabilities", "config": self.config, "weights": self.weights, "observations": observations}
        try:
            return SERVER.ask(request, float(timeout)).get("probabilities")
        except ServerFailed:
            return None


def _played(reply: dict, episodes: int) -> dict:
    """What ``network.play`` returns, from the rebuild process's answer, each field of its type."""
    def numbers(values) -> list[float]:
        return [float(value) for value in values[:episodes] if isinstance(value, (int, float))] if isinstance(
            values, list) else []

    if "refused" in reply or "error" in reply:
        text = reply.get("refused", reply.get("error"))
        failed = {"error": str(text)[:600], "totals": numbers(reply.get("totals", []))}
        if reply.get("timed_out") is True:  # its time was spent: solved reads that apart from a failure
            failed["timed_out"] = True
        return failed
    totals = numbers(reply.get("totals"))
    calls = reply.get("calls", 0)
    out = {"totals": totals, "calls": int(calls) if isinstance(calls, (int, float)) else 0}
    if reply.get("gave_up"):
        settled = reply.get("settled_by", 0.0)
        out.update(gave_up=True, settled_by=float(settled) if isinstance(settled, (int, float)) else 0.0)
    elif len(totals) != episodes:
        return {"error": "the grader's process for networks answered with the wrong number of episodes",
                "totals": totals}
    else:
        seconds = reply.get("seconds_per_call", 0.0)
        out["seconds_per_call"] = float(seconds) if isinstance(seconds, (int, float)) else 0.0
    return out


def rebuild_timeout(remaining: float) -> float | None:
    """Seconds a rebuild may take when the grade has ``remaining`` s left: REBUILD_TIMEOUT at most, never past the
    grade's time limit; None when less than LEAST_REBUILD_SECONDS is left (not worth asking)."""
    timeout = min(REBUILD_TIMEOUT, float(remaining))
    return timeout if timeout >= LEAST_REBUILD_SECONDS else None


def rebuild(config: str, weights: list, kept: dict | None = None, remaining: float = float("inf")) -> RemoteNetwork:
    """network.rebuild: bounded here, then rebuilt in the rebuild process (where it stays, by configuration),
    within ``rebuild_timeout(remaining)`` (``remaining``: the grade's seconds left)."""
    problem = bounds_problem(config, weights)
    if problem:
        raise NetworkRefused(problem)
    if kept is not None and kept.get(config):
        return RemoteNetwork(config, weights)  # built there once already: each request rebuilds it with its weights
    timeout = rebuild_timeout(remaining)
    if timeout is None:
        raise NetworkRefused("the grade's time limit came before it could be rebuilt")
    try:
        reply = SERVER.ask({"op": "rebuild", "config": config, "weights": weights}, timeout)
    except ServerTimedOut as failure:
        if timeout < REBUILD_TIMEOUT:
            raise NetworkRefused(f"rebuilding it did not finish within the grade's time limit ({timeout:.0f} s "
                                 "were left)") from None
        raise NetworkRefused(f"rebuilding it failed: {failure}") from None
    except ServerFailed as failure:
        raise NetworkRefused(f"rebuilding it failed: {failure}") from None
    if "refused" in reply:
        raise NetworkRefused(str(reply["refused"])[:600])
    if reply.get("ok") is not True:
        raise NetworkRefused(f"rebuilding it failed ({str(reply.get('error', reply))[:300]})")
    if kept is not None:
        kept[config] = True
    return RemoteNetwork(config, weights)
