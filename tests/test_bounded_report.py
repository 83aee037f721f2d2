"""Whatever the submission does, the whole report exists at most the training budget plus 120 s after the grade started."""

from __future__ import annotations

import time

import pytest

from grader.check import GRADE_MARGIN
from tests.conftest import SOLUTION

HANGS = "        while True:  # never returns\n            time.sleep(1)\n"


@pytest.mark.slow  # two minutes of one grade's deadline, kept out of CI's 20 minutes: the deadline's paths are
# unit-tested (tests/unit/test_engine.py, test_sandbox_life.py, test_training_rounds.py); run it with -m slow
def test_a_submission_whose_methods_never_return_still_gets_its_whole_report_in_time(run_grader, tmp_path):
    source = SOLUTION.read_text(encoding="utf-8")
    for method in ("    def get_action(self, observation):\n", "    def train(self, percentile, num_iterations, num_episodes):\n"):
        start = source.index(method)
        body = source.index('"""', source.index('"""', start) + 3) + 4  # after the docstring
        source = source[:body] + HANGS + source[body:]
    submission = tmp_path / "never_returns.py"
    submission.write_text(source, encoding="utf-8")
    budget = 5
    started = time.monotonic()
    run = run_grader(str(submission), "--budget", str(budget))
    elapsed = time.monotonic() - started
    # Each hanging call alone may take up to 90-210 s (get_action's test, a round of train with its grace):
    # their sum is far beyond the bound, so only the grade's deadline keeps it.
    assert elapsed <= budget + GRADE_MARGIN, f"the report took {elapsed:.0f} s"
    assert [t["name"] for t in run.results["tests"]] == ["init", "generate_model", "get_action", "get_samples",
                                                        "filter_episodes", "train", "play", "solved"]
    passed = {t["name"] for t in run.results["tests"] if t["status"] == "passed"}
    assert {"init", "generate_model"} <= passed
    # filter_episodes runs after get_action's 90 s: on a quiet machine it passes; on a loaded one the grade's
    # deadline may come first, and then it must say so, never fail for another reason
    assert "filter_episodes" in passed or "stopped at the grade's time limit" in run.test("filter_episodes")["output"]
    assert "did not finish" in run.test("get_action")["output"]
    assert "time limit" in run.output
    assert run.results["score"] < 100
