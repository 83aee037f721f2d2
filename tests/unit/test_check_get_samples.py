"""check_get_samples on scripted submissions: full marks, the first problem with its hint, the env's refusals, errors.

The child's operation (sample_episodes) runs here, in-process, on an
``InProcessChild``: the student's Agent is a plain class of this file, its
self.env a ProxyEnv whose every reset and step is answered by the grader's
own RecordedEnv, as the sandbox answers the real child. So the check sees
exactly the data a real run gives it, with no process and no TensorFlow.
"""

from __future__ import annotations

import numpy as np
import pytest

from grader.check import Result
from grader.checks.get_samples import CHECK, MESSAGES, check_get_samples, sample_episodes
from tests.unit.fakes import FakeSandbox, fake_context, raised, timed_out

MAX_STEPS = 500
"""Where the scripted students stop an episode at the latest, so that no mistake can loop forever."""


class StudentAgent:
    """A student's Agent.get_samples: the solution's loop, or that loop with one of the catalogue's mistakes."""

    mistake: str | None = None

    def get_samples(self, num_episodes):
        mistake = self.mistake
        rewards, episodes = [], []
        steps, total_reward = [], 0.0
        for _ in range(num_episodes + (mistake == "extra_episode")):
            observation, _info = self.env.reset()
            if mistake == "old_gym_reset":
                observation = (observation, {})
            steps, total_reward = [], 0.0
            if mistake == "never_stepped":
                episodes.append(steps)
                rewards.append(total_reward)
                continue
            overrun = 0
            while len(steps) < MAX_STEPS:
                action = self.get_action(observation)
                if mistake == "own_actions":  # calls get_action, but plays (and stores) another action
                    action = 1 - action
                next_observation, reward, terminated, truncated, _info = self.env.step(action)
                steps.append(self.stored(observation, next_observation, action))
                total_reward = float(reward) if mistake == "last_reward_only" else total_reward + float(reward)
                observation = next_observation
                if mistake == "cut_at_100" and len(steps) == 100:
                    break
                ended = terminated if mistake == "ignore_truncated" else terminated or truncated
                if ended and mistake == "one_step_too_many" and not overrun:
                    overrun = 1  # one more step after the end
                    continue
                if ended:
                    break
            if mistake == "one_step_short":
                steps.pop()
            if mistake != "dedented":
                rewards.append(total_reward)
                episodes.append(steps)
        if mistake == "dedented":
            rewards.append(total_reward)
            episodes.append(steps)
        if mistake == "reward_too_many":
            rewards.append(0.0)
        if mistake == "no_tuple":
            return None
        return rewards, episodes

    def stored(self, observation, next_observation, action):
        """The (observation, action) pair the mistake stores for one step."""
        stored = {"store_next": lambda: (next_observation, action),
                  "zero_observation": lambda: (np.zeros_like(observation), action),
                  "text_observation": lambda: ("observation", action),
                  "float_action": lambda: (observation, float(action)),
                  "other_action": lambda: (observation, 1 - action)}.get(self.mistake)
        return stored() if stored else (observation, action)


def student(mistake: str | None = None) -> type:
    return type("Agent", (StudentAgent,), {"mistake": mistake})


class RoutedChannel:
    """The child's channel, as far as a ProxyEnv uses it: each request answered at once by the grader's env."""

    def __init__(self, envs: dict):
        self.envs = envs
        self.reply = None

    def send(self, message) -> None:
        _kind, handle, method, arguments = message
        self.reply = self.envs[handle].handle(method, arguments)

    def receive(self):
        return self.reply


class InProcessChild:
    """The child's side of one submission, in this process: the student's Agent class, no model, no TensorFlow."""

    def __init__(self, agent_class: type, envs: dict | None = None, seed: int = 1):
        self.agent_class = agent_class
        self.channel = RoutedChannel(envs or {})
        self.seed = seed
        self.init_failure = None

    def known_model(self, *_arguments, **_keywords):
        return None  # get_action is replaced by the recorder: the model is never asked

    def prepared_agent(self, observations: int, actions: int, model=None, env=None):
        agent = object.__new__(self.agent_class)
        agent.env, agent.observations, agent.actions, agent.model = env, observations, actions, model
        return agent


def played_by(agent_class: type):
    """FakeSandbox's answer to sample_episodes: the operation itself, run on the student's class in-process."""
    return lambda arguments, envs: sample_episodes(InProcessChild(agent_class, envs), **arguments)


def graded(answer) -> tuple[Result, FakeSandbox]:
    sandbox = FakeSandbox({sample_episodes: answer})
    result = Result(CHECK.id, CHECK.points)
    check_get_samples(fake_context(sandbox), result)
    return result, sandbox


def test_the_episodes_that_happened_get_full_marks_on_every_run():
    result, sandbox = graded(played_by(student()))
    assert result.passed and not result.said
    assert len(sandbox.called(sample_episodes)) == 3
    assert [detail.split(":")[0] for detail in result.details] == [
        "get_samples(5) on CartPole-v0 with a 12-step time limit",
        "get_samples(3) on MountainCar-v0 with a 6-step time limit",
        "get_samples(2) on CartPole-v0 with a 200-step time limit"]


def test_a_mistake_is_said_with_the_call_first_then_its_hint_and_the_check_stops():
    result, sandbox = graded(played_by(student("dedented")))
    assert result.score == 0 and len(sandbox.calls) == 1
    assert [said.id for said in result.said] == ["get_samples.returned-count", "get_samples.only-the-last-episode"]
    assert result.lines == (
        "get_samples(5) on CartPole-v0 with a 12-step time limit: returned 1 rewards and 1 episodes for 5 episodes "
        "played.",
        "Hint: only the last episode is returned: is the append (or the while loop) dedented out of the episode "
        "loop?")


def test_a_loop_cut_at_100_steps_is_caught_by_the_full_length_run():
    result, sandbox = graded(played_by(student("cut_at_100")))
    assert len(sandbox.calls) == 3 and len(result.details) == 2
    assert result.has(MESSAGES.unfinished_episode.id)
    assert result.lines[0].startswith("get_samples(2) on CartPole-v0 with a 200-step time limit: episode 1 was not "
                                      "played to its end")


def test_an_action_the_env_refuses_is_said_after_the_error_it_raised():
    """The child's ProxyEnv raised the env's refusal in the student's code; the record says what it refused."""
    def refused(arguments, envs):
        recorded = envs[arguments["env_handle"]]
        recorded.handle("reset", [None])
        _kind, message = recorded.handle("step", [np.array([0, 1])])
        return raised(message, type="RemoteEnvError", kind="env")

    result, _sandbox = graded(refused)
    assert result.score == 0
    assert [said.id for said in result.said] == ["error.env", "env.recorded"]
    assert result.lines[-1] == ("The env recorded: env.step() got a numpy array of shape (2,); an action is one int "
                                "in range(2)")


def test_a_step_before_any_reset_is_refused_with_gymnasiums_words():
    def stepped_first(arguments, envs):
        _kind, message = envs[arguments["env_handle"]].handle("step", [0])
        return raised(message, type="RemoteEnvError", kind="env")

    result, _sandbox = graded(stepped_first)
    assert [said.id for said in result.said] == ["error.env", "error.reset-first", "env.recorded"]
    assert result.lines[-1] == "The env recorded: env.step() was called before env.reset()"


def test_a_raising_get_samples_costs_the_check_and_says_where():
    traceback = '  File "agent.py", line 40, in get_samples\n    raise RuntimeError("boom")\n'
    result, sandbox = graded(raised("boom", type="RuntimeError", traceback=traceback, functions=["get_samples"]))
    assert result.score == 0 and len(sandbox.calls) == 1
    assert [said.id for said in result.said] == ["error.raised", "error.traceback"]
    assert result.lines[0] == "get_samples(5) on CartPole-v0 with a 12-step time limit raised RuntimeError: boom"
    assert not result.has("env.recorded")  # the env refused nothing


def test_an_endless_loop_is_a_timeout():
    result, _sandbox = graded(timed_out())
    assert result.score == 0 and result.has("error.timeout")


@pytest.mark.parametrize("mistake", ["no_tuple", "store_next", "own_actions"])
def test_no_more_than_three_lines_are_said(mistake):
    result, _sandbox = graded(played_by(student(mistake)))
    assert 1 <= len(result.said) <= 3 and result.said[0].kind == "problem"
    assert result.said[0].text.startswith("get_samples(5) on CartPole-v0 with a 12-step time limit: ")
