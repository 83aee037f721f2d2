"""The child's side of training: a fresh ``Agent`` kept between operations, its rounds of train(), its network read.

While train() runs, the agent's actions are drawn by the grader's own sampler
from the agent's network (``GraderSampler``), so the network itself plays the
episodes it learns from, whatever get_action does (it has its own check); the
training env records each episode (``StepRecorder``) and the sampler each
network it read, for grader.evidence.following. The grader's process asks for
these operations (grader.checks.training, grader.checks.rounds) and never runs
student code itself.
"""

from __future__ import annotations

import hashlib
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from grader.evidence import labels, lineage
from grader.sandbox import integrity
from grader.sandbox.child import Child, operation, type_text
from kitcore.envs import make_env
from kitcore.policy import policy_of, sample_actions

RECORD_BYTES = 24 * 2 ** 20
"""The most of the networks' weights the sampler keeps for one round's record (80 networks of Dense 128 are
0.3 MB), so that a round's reply stays well inside the 64 MB a message of the child may take (grader.sandbox.frames)."""


class GraderSampler:
    """The grader's get_action for train and solved: an action drawn from ``agent.model``'s probabilities.

    It stands in for the agent's own get_action (which has its own check)
    while train() runs, so that the network itself plays the episodes it
    learns from, whatever get_action does, and at the cost of a NumPy
    forward pass for a network of Dense layers (kitcore.policy). A model that is not a Keras model cannot be sampled:
    the contract says it is one, and get_action never stands in for it.

    The network is the one the agent has now, however its weights changed
    (fit, train_on_batch, a GradientTape loop with an optimizer of its own,
    set_weights, a new optimizer or a new model): the weights themselves are
    read afresh at the start of every episode on the agent's env (its step
    count starts again) and whenever self.model is another object, never
    inferred from an optimizer's step counter. Reading them costs about ten
    forward passes (~0.2 ms), so once an episode rather than once a step
    (benchmarks/README.md, "The grader's sampler").
    """

    def __init__(self, agent, rng: np.random.Generator, env=None):
        self.agent = agent
        self.rng = rng
        self.env = env
        """The env the agent plays on (RecordEpisodeStatistics: its episode_lengths starts again at each reset)."""
        self.kept: tuple | None = None
        """(model, policy): the weights read last."""
        self.steps_seen: int | None = None
        self.played: list[dict] = []
        """Each network read while train() ran this round, in order, when it differed from the one read before:
        {"weights", "config" (the model's JSON when it is another model object, else None)}, for grader.evidence.lineage."""
        self.played_bytes = 0
        self.played_model = None
        self.played_cut = False
        self.fits: FitWatch | None = None
        """The round's watch on Keras' fits (FitWatch): whether a network read came from a fit on its own actions."""
        self.played_index: labels.PlayedIndex | None = None
        """Where the agent's episodes played each observation, over its rounds (FitWatch)."""

    def stale(self, model, steps: int | None) -> bool:
        """Whether the weights must be read again: another model, an env that does not count its steps, or a new
        episode (or a second call within one step) since they were read."""
        stale = (self.kept is None or self.kept[0] is not model or steps is None or self.steps_seen is None
                 or steps <= self.steps_seen)
        self.steps_seen = steps
        return stale

    def probabilities(self, observations) -> np.ndarray:
        """The agent's network on these observations, with its weights as they are in this episode."""
        import keras

        model = getattr(self.agent, "model", None)
        if not isinstance(model, keras.Model):
            raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader draws the "
                                 "actions of train and solved from self.model's probabilities")
        batch = np.asarray(observations, dtype=np.float32).reshape(len(observations), -1)
        if self.stale(model, getattr(self.env, "episode_lengths", None)):
            if not model.built:  # a model swapped in by train(), without keras.Input: built as fit would build it
                model.build((None, batch.shape[1]))
            self.kept = (model, policy_of(model))
            self.remember(model)
        return self.kept[1](batch)

    def remember(self, model) -> None:
        """Keep the network just read for the round's record, when it differs from the one read before; the record
        stops at lineage.MAX_PLAYED networks or RECORD_BYTES (the grader then follows it no further)."""
        if self.played_cut:
            return
        weights = [np.array(weight, dtype=np.float32) for weight in model.get_weights()]
        last = self.played[-1]["weights"] if self.played else None
        same_model = model is self.played_model
        if same_model and last is not None and len(last) == len(weights) and all(
                a.shape == b.shape and np.array_equal(a, b) for a, b in zip(last, weights)):
            return
        size = sum(weight.nbytes for weight in weights)
        if self.played_bytes + size > RECORD_BYTES or len(self.played) >= lineage.MAX_PLAYED:
            self.played_cut = True  # the grader follows a cut record no further (lineage.Lineage.follow)
            return
        config = None
        if not same_model:
            try:
                config = model.to_json()
            except Exception:  # noqa: BLE001 - the student's model; without it, the last configuration is used
                config = None
        fitted = self.fits.read(model, weights) if self.fits is not None else False
        self.played.append({"weights": weights, "config": config, "fitted": fitted})
        self.played_bytes += size
        self.played_model = model

    def __call__(self, observation):
        return int(sample_actions(self.probabilities([observation]), self.rng)[0])


class StepRecorder(gym.Wrapper):
    """The training env's record of each episode train() plays: the observations, the actions taken in them, the
    total, and which network of the sampler's record (GraderSampler.played) was current at its first step.

    The grader compares each network with the next on its best episodes' own actions (grader.evidence.lineage:
    elite_changes). Kept from each train_round's start, at most RECORD_STEPS steps.
    """

    def __init__(self, env):
        super().__init__(env)
        self.sampler: GraderSampler | None = None
        self.episodes: list[dict] | None = None
        self.observation = None
        self.steps = 0

    def start(self) -> None:
        self.episodes, self.steps = [], 0

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.observation = observation
        if self.episodes is not None:
            self.episodes.append({"network": None, "observations": [], "actions": [], "total": 0.0, "done": False})
        return observation, info

    def step(self, action):
        episode = self.episodes[-1] if self.episodes else None
        if episode is not None and not episode["done"] and self.steps >= RECORD_STEPS:
            episode["cut"] = True
        elif episode is not None and not episode["done"]:
            if episode["network"] is None and self.sampler is not None:
                episode["network"] = len(self.sampler.played) - 1
            episode["observations"].append(np.asarray(self.observation, dtype=np.float32))
            episode["actions"].append(int(action))
            self.steps += 1
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.observation = observation
        if episode is not None:
            episode["total"] += float(reward)
            episode["done"] = episode["done"] or bool(terminated or truncated)
        return observation, reward, terminated, truncated, info

    def finished(self) -> list[dict]:
        """The round's whole episodes, each played by one known network, as arrays."""
        found = [{"network": episode["network"], "observations": np.asarray(episode["observations"], np.float32),
                  "actions": np.asarray(episode["actions"], np.int64), "total": episode["total"]}
                 for episode in self.episodes or [] if episode["done"] and not episode.get("cut")
                 and episode["network"] is not None and episode["network"] >= 0 and episode["actions"]]
        self.episodes = None
        return found


def fingerprint(weights) -> bytes:
    """A network's weights in 16 bytes: equal for the same weights (float32), for telling whether a network read is
    the one a fit left."""
    digest = hashlib.blake2b(digest_size=16)
    for weight in weights:
        digest.update(np.asarray(weight, dtype=np.float32).tobytes())
    return digest.digest()


class FitWatch:
    """Keras' ``fit`` and ``train_on_batch``, watched while train() runs: the labels each call fits on the agent's
    network, against the actions its episodes played at the same observations (grader.evidence.labels), and
    whether the network the sampler reads next is the one such a fit left.

    Both are wrapped on keras.Model for the round by the same mechanism as the
    import's count (grader.sandbox.integrity.keras_fits_wrapped), which leaves
    Keras' classes as the integrity check took them, or a replacement by the
    submission for that check to name.
    Each watched call runs Keras' own first, so what it does, raises or
    returns is Keras'. Only fits of the agent's own network are read (a critic's
    or a second network's are not), and only data that are data already
    (arrays, lists, tensors: a dataset is never iterated). The watch stops
    once it has spent WATCH_SECONDS in a round, so a learner that fits at
    every step pays at most that. Counts only: nothing here takes a point.
    """

    WATCH_SECONDS = 2.0
    """The most a round's watching may take of train()'s own time; then it stops (and vouches for nothing more)."""

    def __init__(self, agent, episodes: Callable[[], list | None], index: labels.PlayedIndex, actions: int):
        self.agent, self.episodes, self.index, self.actions = agent, episodes, index, actions
        """``episodes``: the round's episodes as they are played (StepRecorder.episodes): dicts whose observations
        and actions grow, in a list that grows; ``index``: the agent's, kept over its rounds; ``actions``: the
        env's number of actions."""
        self.index.new_round()
        self.calls = self.matched = self.other = self.shifted = 0
        self.seconds = 0.0
        """Spent watching (indexing, comparing, the fingerprints): inside train()'s own time, so kept small."""
        self.last_fit: bytes | None = None
        """The fingerprint of the agent's network as its last fit on its own actions left it."""
        self.other_since_read = False
        self.wrapping = None
        """integrity.keras_fits_wrapped while the round runs."""

    @property
    def stopped(self) -> bool:
        return self.seconds >= self.WATCH_SECONDS

    def fitted(self, model, x, y) -> None:
        if model is not getattr(self.agent, "model", None) or self.stopped:
            return
        started = time.perf_counter()
        try:
            self._fitted(model, x, y)
        finally:
            self.seconds += time.perf_counter() - started
            if self.stopped:
                self.last_fit = None  # what is no longer watched is vouched for by nothing

    def _fitted(self, model, x, y) -> None:
        episodes = self.episodes()
        if episodes is None:
            return
        self.index.add_new(episodes)
        found = labels.compare(x, y, self.index, self.actions)
        self.calls += 1
        if found is not None:
            self.matched += found["matched"]
            if found["shifted"]:
                self.shifted += 1
            elif found["other"]:
                self.other += found["other"]
                self.other_since_read = True
        # vouched for: a fit whose rows are mostly the episodes' own, each labelled with the action played
        own = found is not None and 2 * found["matched"] >= found["rows"] > 0 and not found["other"]
        self.last_fit = fingerprint(model.get_weights()) if own else None

    def read(self, model, weights) -> bool:
        """Whether the network read now is the one the last fit left, with no call since the last read fitting
        other labels: then its step from the one before came from a fit on the episodes' own actions."""
        fitted = (self.last_fit is not None and not self.other_since_read and model is getattr(self.agent, "model", None)
                  and fingerprint(weights) == self.last_fit)
        self.other_since_read = False
        return fitted

    def summary(self) -> dict:
        return {"calls": self.calls, "matched": self.matched, "other": self.other, "shifted": self.shifted,
                "seconds": round(self.seconds, 4), "stopped": self.stopped}

    def _watched(self, original):
        watch = self

        def watched(model, *arguments, **keywords):
            result = original(model, *arguments, **keywords)
            x = arguments[0] if arguments else keywords.get("x")
            y = arguments[1] if len(arguments) > 1 else keywords.get("y")
            try:
                watch.fitted(model, x, y)
            except Exception:  # noqa: BLE001 - evidence only: what cannot be read is not judged
                pass
            return result

        watched.__name__, watched.__qualname__ = original.__name__, getattr(original, "__qualname__", original.__name__)
        watched.__doc__ = original.__doc__
        return watched

    def __enter__(self):
        self.wrapping = integrity.keras_fits_wrapped(self._watched)
        self.wrapping.__enter__()
        return self

    def __exit__(self, *exc_info):
        self.wrapping.__exit__(*exc_info)
        try:  # the round's last episodes too, so that a later round's repeat of a state is known as one
            episodes = self.episodes()
            if self.stopped:
                self.index.closed = True  # this round's states went unindexed: judge nothing more of this agent
            elif episodes is not None:
                self.index.add_new(episodes)
        except Exception:  # noqa: BLE001 - evidence only
            self.index.closed = True
        return False


RECORD_STEPS = 400_000
"""Steps of training episodes the child keeps per round (16 episodes of 200 steps for 5 iterations are 16,000)."""


GraderSampler.__call__.__qualname__ = "Agent.get_action"
"""A train() that calls self.get_action with the wrong arguments is told of its own method, not of the grader's."""


class NotAKerasModel(TypeError):
    """self.model is not a Keras model, so the grader cannot draw actions from it."""


@operation(reseed=False)
def new_agent(child: Child, handle: int, env_id: str, seed: int) -> dict:
    """A fresh Agent(env) on a local env, kept for train rounds and evaluation.

    The env counts every episode's return itself (RecordEpisodeStatistics),
    so the grader knows what the training episodes scored whatever train()
    returns.
    """
    child.seed_everything(seed)
    steps = StepRecorder(make_env(env_id))
    env = gym.wrappers.RecordEpisodeStatistics(steps, buffer_length=100_000)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    child.agents[handle] = agent = child.agent_class()(env)
    child.samplers[handle] = sampler = GraderSampler(agent, np.random.default_rng(seed), env)
    steps.sampler = sampler
    child.recorders[handle] = env
    import keras

    model = getattr(agent, "model", None)
    observations = int(env.observation_space.shape[0])
    described = {"model": type(model).__name__, "keras": isinstance(model, keras.Model), "observations": observations}
    if described["keras"] and not model.built:  # Keras 2's style, no keras.Input: fit would build it; so does the grader
        try:
            model.build((None, observations))
        except Exception as error:  # noqa: BLE001 - the student's model, told as such
            described["build_error"] = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:200]}"
    return described


@operation(reseed=False)
def train_round(child: Child, handle: int, percentile: float, num_iterations: int, num_episodes: int) -> dict:
    """One call of the agent's own train(), continuing from where the last one left it, the grader sampling."""
    agent, sampler, recorder = child.agents[handle], child.samplers[handle], child.recorders[handle]
    episodes_before = recorder.episode_count
    agent.get_action = sampler  # an instance attribute: it shadows the class's get_action for this agent only
    sampler.played, sampler.played_bytes, sampler.played_cut = [], 0, False
    steps = getattr(recorder, "env", None)
    if isinstance(steps, StepRecorder):
        steps.start()
    if sampler.played_index is None:  # the agent's, over its rounds (a fresh agent has a fresh sampler)
        sampler.played_index = labels.PlayedIndex()
    fits = FitWatch(agent, (lambda: steps.episodes) if isinstance(steps, StepRecorder) else (lambda: None),
                    sampler.played_index, action_count(recorder))
    sampler.fits = fits
    start = time.perf_counter()
    try:
        with fits:
            returned = agent.train(percentile=percentile, num_iterations=num_iterations, num_episodes=num_episodes)
    finally:
        sampler.fits = None
        own_get_action = agent.__dict__.get("get_action", sampler) is not sampler
        if agent.__dict__.get("get_action") is sampler:
            del agent.__dict__["get_action"]
    seconds = time.perf_counter() - start
    played = recorder.episode_count - episodes_before
    returns = [float(value) for value in list(recorder.return_queue)[-played:]] if played else []
    return {"returned": describe_train_result(returned), "seconds": seconds, "episode_returns": returns,
            "played": sampler.played if sampler.played else None, "played_cut": sampler.played_cut,
            "labels": fits.summary(), "handed_fitted": handed_fitted(fits, agent),
            "episodes": steps.finished() if isinstance(steps, StepRecorder) else [],
            "rewritten": integrity.rewritten(getattr(child, "integrity", None), getattr(agent, "model", None)),
            "own_get_action": own_get_action}


def action_count(env) -> int:
    """The env's number of actions (Discrete), or 2 when it does not say: labels are judged as actions below it."""
    try:
        return int(env.action_space.n)
    except Exception:  # noqa: BLE001 - not a Discrete space
        return 2


def handed_fitted(fits: FitWatch, agent) -> bool:
    """Whether the network train() hands over is the one its last fit on its own actions left (FitWatch.read)."""
    model = getattr(agent, "model", None)
    try:
        return fits.read(model, model.get_weights())
    except Exception:  # noqa: BLE001 - the student's model: not readable, not vouched for
        return False


@operation(reseed=False)
def export_model(child: Child, handle: int) -> dict:
    """The agent's network as data: its Keras configuration (JSON) and its weights, for the grader to rebuild."""
    import keras

    model = getattr(child.agents[handle], "model", None)
    if not isinstance(model, keras.Model):
        raise NotAKerasModel(f"self.model is {type(model).__name__}, not a Keras model: the grader plays its "
                             "episodes with self.model")
    return {"config": model.to_json(), "weights": [np.asarray(weight) for weight in model.get_weights()],
            "optimizer_steps": optimizer_steps(model)}


def optimizer_steps(model) -> int | None:
    """The gradient steps self.model's optimizer has taken (its ``iterations`` counter), for the class report's
    designs: a count to show, never points; None when it cannot be read (no optimizer, or not Keras')."""
    try:
        return int(np.asarray(model.optimizer.iterations))
    except Exception:  # noqa: BLE001 - the student's model: a count not read is said as such, never an error
        return None


def describe_train_result(returned) -> dict:
    """train()'s (reward_means, reward_bounds) as data, or why it cannot be read as such: the name of its message
    (return_not_a_pair, return_not_numbers) and its values, for check_train_return to say."""
    if not isinstance(returned, (tuple, list)) or len(returned) != 2:
        return {"error": {"message": "return_not_a_pair", "values": {"type": type_text(returned)}}}
    try:
        return {"means": [float(v) for v in returned[0]], "bounds": [float(v) for v in returned[1]]}
    except (TypeError, ValueError):
        return {"error": {"message": "return_not_numbers", "values": {}}}


OPERATIONS = (new_agent, train_round, export_model)
"""What train_in_rounds and grader_episodes ask the child to run."""
