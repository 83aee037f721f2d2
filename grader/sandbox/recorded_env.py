"""The grader's own envs: each reset and step of a submission's episodes happens here, and is recorded.

``get_samples`` and ``play`` are checked against such a record; the child
sees observations and answers with actions (through ``grader.sandbox.child.ProxyEnv``),
so nothing the submission does to gymnasium in its own process changes it.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from grader.sandbox import wire
from grader.messages import Messages, Said
from kitcore.envs import make_env

MESSAGES = Messages(
    "env",
    invalid_action="env.step() got {action}; an action is one int in range({actions})",
    step_before_reset="env.step() was called before env.reset()",
    recorded="The env recorded: {problem}",
)
"""What the grader's env refuses, and the line a check adds when a call it refused made the submission fail."""
STEP_BEFORE_RESET_ERROR = "Cannot call env.step() before calling env.reset()"
"""What the submission's code is raised for a step before any reset: gymnasium's own words, so that the hint for
them (error.reset-first) follows."""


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
        self.refused: list[Said] = []
        """What the env refused, in order (env.invalid-action, env.step-before-reset)."""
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
            valid = as_action(action, int(self.env.action_space.n))
            if valid is None:
                refusal = MESSAGES.invalid_action(action=action_text(action), actions=int(self.env.action_space.n))
                self.refused.append(refusal)
                return "env_error", refusal.text
            if not self.events:
                self.refused.append(MESSAGES.step_before_reset())
                return "env_error", STEP_BEFORE_RESET_ERROR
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


def as_action(action: Any, num_actions: int) -> int | None:
    if isinstance(action, (bool, np.bool_)):
        return None
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        action = action[()]
    if isinstance(action, (int, np.integer)) and 0 <= int(action) < num_actions:
        return int(action)
    return None


def action_text(action: Any) -> str:
    if isinstance(action, np.ndarray):
        return f"a numpy array of shape {action.shape}"
    if isinstance(action, wire.Opaque):
        return f"a {action.type_name} ({action.text[:60]})"
    return f"{type(action).__name__} {action!r}"[:100]


def add_env_problems(result, recorded: RecordedEnv) -> None:
    """The first thing the env refused (an invalid action, a step before reset), as a line of the check's result."""
    for refusal in recorded.refused[:1]:
        result.fail(MESSAGES.recorded(problem=refusal.text))
