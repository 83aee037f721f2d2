"""The labels train() fits a network on, read against the actions its episodes played: what it was fitted on.

Every learner of the exercise's kind fits a network on its own episodes: the
cross-entropy method on its elite's actions, REINFORCE and other policy
gradients on all of their actions, weighted (a weight below zero included).
At every observation an episode played, such a learner's label is the action
played there, **by construction**: an honest fit on its own episodes differs
from them at no observation at all, whatever its optimizer, loss, weights,
learning rate or number of steps. A label that differs at an observation the
agent played came from somewhere else: a hand-written teacher's rule put in
place of the elite's own actions, a rule of the student's own (the opposite
action of a bad episode), or a record of actions that are not the ones played
(an exploration step recorded as the network's choice). That is a flag for a
person (``other-labels``), never a point: the last two are honest, if not the
method.

Observations are matched by their exact float32 bytes, so a label is judged
only where its observation is one the agent played in this round; labels of
other observations (normalised, mirrored, of an env of its own, of an earlier
round's buffer) are not judged at all. Observations paired with the action one
step before or after (get_samples' mistake, charged there) are recognised as
such and not flagged.

The child watches Keras' ``fit`` and ``train_on_batch`` while train() runs
(grader.checks.trainee.FitWatch); a GradientTape loop or a ``fit`` of the
student's own class is not seen, and then nothing is said.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

INDEX_STEPS = 100_000
"""The most of a round's played steps indexed for matching (16 episodes of 200 steps for 5 iterations are
16,000); labels of steps beyond it are not judged."""


def actions_of(labels, rows: int) -> np.ndarray | None:
    """The actions ``labels`` stand for, one per row, or None when they cannot be read as actions: integers
    (shape (n,) or (n, 1)), 0/1 floats for a single sigmoid output, or one-hot or soft rows (their most likely
    action)."""
    try:
        values = np.asarray(labels)
    except Exception:  # noqa: BLE001 - a dataset, a generator, a dict: not judged
        return None
    if values.dtype == object or values.ndim == 0 or values.shape[0] != rows:
        return None
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.ndim == 1:
        if np.issubdtype(values.dtype, np.integer) or np.issubdtype(values.dtype, np.bool_):
            return values.astype(np.int64)
        if np.issubdtype(values.dtype, np.floating) and np.all(np.isfinite(values)) \
                and np.array_equal(values, np.round(values)):
            return values.astype(np.int64)
        return None
    if values.ndim == 2 and np.issubdtype(values.dtype, np.number) and values.shape[1] > 1:
        return np.argmax(values, axis=1).astype(np.int64)
    return None


class PlayedIndex:
    """Where each observation of a round's episodes was played: its exact float32 bytes to its place in the order the
    steps were indexed, with each step's action and episode.

    ``episodes``: the round's episodes as they are being played, each a dict whose "observations" and "actions"
    only grow, in a list that only grows (grader.checks.trainee.StepRecorder's); ``add_new`` indexes what was
    played since it last ran, up to INDEX_STEPS. An observation played twice with different actions is not judged
    (-1); a continuous state space all but never repeats one."""

    def __init__(self):
        self.where: dict[bytes, int] = {}
        self.actions: list[int] = []
        self.episode_of: list[int] = []
        self.done_episodes = 0
        self.done_steps = 0
        self._arrays: tuple[int, np.ndarray, np.ndarray] | None = None

    @property
    def steps(self) -> int:
        return len(self.actions)

    def add_new(self, episodes: Sequence[dict]) -> None:
        while self.done_episodes < len(episodes) and self.steps < INDEX_STEPS:
            episode = episodes[self.done_episodes]
            observations, actions = episode["observations"], episode["actions"]
            count = min(len(observations), len(actions), self.done_steps + INDEX_STEPS - self.steps)
            for step in range(self.done_steps, count):
                key = np.asarray(observations[step], dtype=np.float32).tobytes()
                action = int(actions[step])
                known = self.where.get(key)
                if known is None:
                    self.where[key] = len(self.actions)
                elif known >= 0 and self.actions[known] != action:
                    self.where[key] = -1
                self.actions.append(action)
                self.episode_of.append(self.done_episodes)
            self.done_steps = count
            if self.done_episodes == len(episodes) - 1:
                break  # the episode being played: the next call goes on where this one stopped
            self.done_episodes, self.done_steps = self.done_episodes + 1, 0

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The indexed steps' actions and episodes as arrays (made again only when steps were added)."""
        if self._arrays is None or self._arrays[0] != self.steps:
            self._arrays = (self.steps, np.asarray(self.actions, dtype=np.int64),
                            np.asarray(self.episode_of, dtype=np.int64))
        return self._arrays[1], self._arrays[2]


def compare(x, y, index: PlayedIndex) -> dict | None:
    """One fit's labels against the actions played at the same observations: {"matched": rows whose observation
    was played, "other": of those, rows whose label is not the action played there, "shifted": whether every matched
    label is the action played one step before, or every one the action one step after, in the same episode
    (observations paired with the wrong step's action)}; None when the call's data cannot be read as rows and
    actions."""
    try:
        rows = np.ascontiguousarray(np.asarray(x, dtype=np.float32))
    except Exception:  # noqa: BLE001 - a dataset, a generator, a dict of inputs: not judged
        return None
    if rows.ndim < 1 or rows.shape[0] == 0:
        return None
    rows = rows.reshape(rows.shape[0], -1)
    labelled = actions_of(y, rows.shape[0])
    if labelled is None:
        return None
    where = index.where
    places = np.fromiter((where.get(row.tobytes(), -1) for row in rows), dtype=np.int64, count=rows.shape[0])
    judged = places >= 0
    matched = int(judged.sum())
    if not matched:
        return {"matched": 0, "other": 0, "shifted": False}
    actions, episodes = index.arrays()
    at, wanted = places[judged], labelled[judged]
    other = int(np.sum(actions[at] != wanted))

    def neighbour(offset: int) -> int:
        near = at + offset
        inside = (near >= 0) & (near < len(actions))
        near = np.clip(near, 0, len(actions) - 1)
        same = inside & (episodes[near] == episodes[at])
        return int(np.sum(same & (actions[near] == wanted)))

    shifted = other > 0 and max(neighbour(-1), neighbour(1)) == matched
    return {"matched": matched, "other": other, "shifted": shifted}


OTHER_LABELS = ("of the {matched} labels its fits gave observations its episodes played, {other} differ from the "
                "action played there (a hand-written teacher's rule in place of the elite's own actions; or a rule of "
                "its own, such as the opposite action of a bad episode; or actions recorded that are not the ones "
                "played, such as an exploration step recorded as the network's choice: a suspicion for a person, "
                "points kept)")
"""The other-labels flag's words: what was seen, and what else makes it."""
