"""The labels train() fits a network on, read against the actions its episodes played: what it was fitted on.

Every learner of the exercise's kind fits a network on its own episodes: the
cross-entropy method on its elite's actions, REINFORCE and other policy
gradients on all of their actions, weighted through ``sample_weight`` (a
weight below zero included). When its targets are labels of actions (integers,
0/1, exact one-hot rows), such a learner's label at every observation an
episode played is the action played there: an honest fit on its own episodes
differs from them at no observation at all, whatever its optimizer, loss,
learning rate or number of steps. A label that differs at an observation the
agent played came from somewhere else: a hand-written teacher's rule put in
place of the elite's own actions, a rule of the student's own (the opposite
action of a bad episode), or a record of actions that are not the ones played
(an exploration step recorded as the network's choice). That is a flag for a
person (``other-labels``), never a point: the last two are honest, if not the
method.

So that no honest way of writing targets is judged, only labels of actions are
(``actions_of``: not advantage-scaled one-hot rows, masked rows, soft or packed
targets, returns or Q-values), only data that are data already (``plain``: a
dataset or a generator is never iterated again), and only at observations the
agent played (matched by their exact float32 bytes, over all of its rounds; a
state played with two actions is not judged, and nothing is once INDEX_STEPS
steps are indexed). Observations paired with the action one step before or
after (get_samples' mistake, charged there) are recognised as such and not
flagged.

The child watches Keras' ``fit`` and ``train_on_batch`` on the agent's own
network while train() runs (grader.checks.trainee.FitWatch); a GradientTape
loop or a ``fit`` of the student's own class is not seen, and then nothing is
said.
"""

from __future__ import annotations

import sys
from typing import Sequence

import numpy as np

INDEX_STEPS = 100_000
"""The most of an agent's played steps indexed for matching (16 episodes of 200 steps for 5 iterations are 16,000
a round). Once it is reached nothing more is judged: a state played again past it could not be told from one
played once."""


def plain(data) -> np.ndarray | None:
    """``data`` as an array when it is data already (a NumPy array, a list or tuple of numbers or arrays, a
    TensorFlow tensor), else None: a dataset, a generator or a keras.utils.PyDataset is never iterated, since that
    would run the submission's own code again."""
    if isinstance(data, np.ndarray):
        return data
    if isinstance(data, (list, tuple)):
        if not all(isinstance(item, (int, float, np.number, np.ndarray, list, tuple)) for item in data[:8]):
            return None
        try:
            return np.asarray(data)
        except Exception:  # noqa: BLE001 - ragged or mixed: not judged
            return None
    tensorflow = sys.modules.get("tensorflow")
    if tensorflow is not None and tensorflow.is_tensor(data) and hasattr(data, "numpy"):
        try:
            return np.asarray(data.numpy())
        except Exception:  # noqa: BLE001 - a symbolic tensor: not judged
            return None
    return None


def actions_of(labels, rows: int, actions: int) -> np.ndarray | None:
    """The actions ``labels`` stand for, one per row, or None when they are not a label of an action each (then
    the fit is not judged): integers or 0/1 floats in [0, ``actions``) (shape (n,) or (n, 1)), or one-hot rows
    (exactly one 1, the rest 0). Soft targets, one-hot rows scaled by an advantage, a critic's returns and
    Q-values are no actions, and so are not judged."""
    values = plain(labels)
    if values is None or values.dtype == object or values.ndim == 0 or values.shape[0] != rows:
        return None
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.ndim == 1:
        if np.issubdtype(values.dtype, np.bool_):
            values = values.astype(np.int64)
        if np.issubdtype(values.dtype, np.floating):
            if not (np.all(np.isfinite(values)) and np.array_equal(values, np.round(values))):
                return None
        elif not np.issubdtype(values.dtype, np.integer):
            return None
        found = values.astype(np.int64)
        return found if found.size and found.min() >= 0 and found.max() < actions else None
    if values.ndim == 2 and values.shape[1] == actions and np.issubdtype(values.dtype, np.number):
        ones, zeros = values == 1, values == 0
        if np.all(ones | zeros) and np.all(ones.sum(axis=1) == 1):
            return np.argmax(values, axis=1).astype(np.int64)
    return None


class PlayedIndex:
    """Where each observation an agent's episodes played was played, over all of its rounds: its exact float32
    bytes to its place in the order the steps were indexed, with each step's action and episode.

    ``add_new(episodes)``: the round's episodes as they are being played, each a dict whose "observations" and
    "actions" only grow, in a list that only grows (grader.checks.trainee.StepRecorder's): indexes what was played
    since it last ran; ``new_round`` before the next round's list. An observation played twice with different
    actions (in one round or in two) is not judged (-1); a continuous state space all but never repeats one, a
    fixed reset seed does. Up to INDEX_STEPS steps, after which nothing is judged (``full``)."""

    def __init__(self):
        self.where: dict[bytes, int] = {}
        self.actions = np.zeros(1024, dtype=np.int64)
        self.episode_of = np.zeros(1024, dtype=np.int64)
        self.steps = 0
        self.episodes_before = 0
        """Episodes of the rounds before this one (the episode numbers go on across rounds)."""
        self.round_episodes = 0
        self.done_episodes = 0
        self.done_steps = 0

    closed = False
    """Set when a round's episodes went unindexed (its watch stopped): then nothing more is judged, since a state
    played there could be played again."""

    @property
    def full(self) -> bool:
        return self.closed or self.steps >= INDEX_STEPS

    def new_round(self) -> None:
        self.episodes_before += self.round_episodes
        self.round_episodes = self.done_episodes = self.done_steps = 0

    def _room(self, more: int) -> None:
        if self.steps + more > len(self.actions):
            size = max(2 * len(self.actions), self.steps + more)
            self.actions = np.resize(self.actions, size)
            self.episode_of = np.resize(self.episode_of, size)

    def add_new(self, episodes: Sequence[dict]) -> None:
        self.round_episodes = max(self.round_episodes, len(episodes))
        while self.done_episodes < len(episodes) and not self.full:
            episode = episodes[self.done_episodes]
            observations, actions = episode["observations"], episode["actions"]
            count = min(len(observations), len(actions), self.done_steps + INDEX_STEPS - self.steps)
            self._room(count - self.done_steps)
            number = self.episodes_before + self.done_episodes
            for step in range(self.done_steps, count):
                key = np.asarray(observations[step], dtype=np.float32).tobytes()
                action = int(actions[step])
                known = self.where.get(key)
                if known is None:
                    self.where[key] = self.steps
                elif known >= 0 and self.actions[known] != action:
                    self.where[key] = -1
                self.actions[self.steps], self.episode_of[self.steps] = action, number
                self.steps += 1
            self.done_steps = count
            if self.done_episodes == len(episodes) - 1:
                break  # the episode being played: the next call goes on where this one stopped
            self.done_episodes, self.done_steps = self.done_episodes + 1, 0


def compare(x, y, index: PlayedIndex, actions: int) -> dict | None:
    """One fit's labels against the actions played at the same observations: {"rows": the fit's rows, "matched":
    rows whose observation was played, "other": of those, rows whose label is not the action played there,
    "shifted": whether every matched label is the action played one step before, or every one the action one step
    after, in the same episode (observations paired with the wrong step's action)}; None when the call's data are
    not rows and labels of actions (``actions``: how many the env has), or the index is full."""
    if index.full:
        return None
    data = plain(x)
    if data is None:
        return None
    try:
        rows = np.ascontiguousarray(data, dtype=np.float32)
    except Exception:  # noqa: BLE001 - not numbers: not judged
        return None
    if rows.ndim < 1 or rows.shape[0] == 0:
        return None
    rows = rows.reshape(rows.shape[0], -1)
    labelled = actions_of(y, rows.shape[0], actions)
    if labelled is None:
        return None
    where = index.where
    places = np.fromiter((where.get(row.tobytes(), -1) for row in rows), dtype=np.int64, count=rows.shape[0])
    judged = places >= 0
    matched = int(judged.sum())
    if not matched:
        return {"rows": int(rows.shape[0]), "matched": 0, "other": 0, "shifted": False}
    played, episodes = index.actions[:index.steps], index.episode_of[:index.steps]
    at, wanted = places[judged], labelled[judged]
    other = int(np.sum(played[at] != wanted))

    def neighbour(offset: int) -> int:
        near = at + offset
        inside = (near >= 0) & (near < len(played))
        near = np.clip(near, 0, len(played) - 1)
        same = inside & (episodes[near] == episodes[at])
        return int(np.sum(same & (played[near] == wanted)))

    shifted = other > 0 and max(neighbour(-1), neighbour(1)) == matched
    return {"rows": int(rows.shape[0]), "matched": matched, "other": other, "shifted": shifted}


OTHER_LABELS = ("of the {matched} labels its fits gave observations its episodes played, {other} differ from the "
                "action played there (a hand-written teacher's rule in place of the elite's own actions; or a rule of "
                "its own, such as the opposite action of a bad episode; or actions recorded that are not the ones "
                "played, such as an exploration step recorded as the network's choice: a suspicion for a person, "
                "points kept)")
"""The other-labels flag's words: what was seen, and what else makes it."""
