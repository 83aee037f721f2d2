"""check_play on scripted answers of play_episodes, played on the grader's own RecordedEnv.

Each answer plays its episodes on the env the check serves (as the child's
ProxyEnv would, through ``RecordedEnv.handle``), then returns what
play_episodes returns: the totals play returned, whether the model is
unchanged, and how many actions the recording get_action chose.
"""

from __future__ import annotations

import numpy as np

from grader.check import Result
from grader.checks.play import CHECK, EPISODES, check_play, play_episodes
from tests.unit.fakes import FakeSandbox, fake_context, raised


def played(episodes: int = EPISODES, to_the_end: bool = True, returned=None, model_unchanged: bool = True,
           actions_not_asked: int = 0, step_before_reset: bool = False):
    """play_episodes' answer: ``episodes`` episodes of random actions played on the check's env."""
    def answer(arguments: dict, envs: dict) -> dict:
        env, rng = envs[arguments["env_handle"]], np.random.default_rng(0)
        if step_before_reset:
            env.handle("step", [0])  # refused; a play that swallows the error goes on
        totals, steps = [], 0
        for _ in range(episodes):
            env.handle("reset", [])
            total, ended = 0.0, False
            while not ended:
                _kind, (_observation, reward, terminated, truncated, _info) = env.handle(
                    "step", [int(rng.integers(2))])
                total, steps = total + reward, steps + 1
                ended = terminated or truncated or (not to_the_end and steps % 5 == 0)
            totals.append(total)
        return {"returned": returned(totals) if callable(returned) else returned or {"rewards": totals},
                "model_unchanged": model_unchanged, "get_action_calls": steps - actions_not_asked}
    return answer


def graded(answer) -> Result:
    result = Result(CHECK.id, CHECK.points)
    check_play(fake_context(FakeSandbox({play_episodes: answer})), result)
    return result


def test_a_play_that_returns_the_totals_of_its_episodes_gets_full_marks():
    result = graded(played())
    assert result.score == CHECK.points and not result.said, result.lines
    assert result.details[0].startswith(f"play({EPISODES}) returned [")


def test_a_play_that_returns_none_is_told_to_return_the_list():
    result = graded(played(returned={"error": "returned None"}))
    assert result.has("play.not-a-list") and result.score == 0
    assert result.lines == ("play(3) returned None: return the list of the episodes' total rewards.",)


def test_a_play_that_changes_the_model():
    result = graded(played(model_unchanged=False))
    assert result.has("play.changed-model") and result.score == 0


def test_the_wrong_number_of_episodes_or_one_not_played_to_its_end():
    for answer in (played(episodes=2), played(to_the_end=False)):
        result = graded(answer)
        assert result.has("play.episode-count") and result.score == 0
    assert graded(played(episodes=2)).lines == (
        "play(3) played 2 episodes on self.env (each to its end?), expected 3.",)


def test_returned_totals_that_the_env_did_not_pay():
    result = graded(played(returned=lambda totals: {"rewards": [200.0] * len(totals)}))
    assert result.has("play.wrong-totals") and result.score == 0
    assert result.lines[0].startswith("play(3) returned [200.0, 200.0, 200.0], but the env's episodes paid [")
    assert graded(played(returned=lambda totals: {"rewards": totals[:2]})).has("play.wrong-totals")


def test_actions_not_chosen_by_get_action():
    result = graded(played(actions_not_asked=1))
    assert result.has("play.not-get-action") and result.score == 0


def test_what_the_env_refused_is_told():
    result = graded(played(step_before_reset=True))  # play swallowed the env's error
    assert result.has("play.env-recorded") and result.score == 0
    assert result.lines == ("play(3): the env recorded: env.step() was called before env.reset()",)

    def refused(arguments, envs):
        envs[arguments["env_handle"]].handle("step", [0])
        return raised("Cannot call env.step() before calling env.reset()", type="RemoteEnvError", kind="env")
    result = graded(refused)
    assert result.has("error.env") and result.score == 0
    assert "The env recorded: env.step() was called before env.reset()" in result.lines
