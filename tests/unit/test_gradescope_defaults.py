"""The Gradescope bundle's defaults fit a new assignment's (768 MB, half a CPU, a 10-minute timeout), and the
bundle says which settings to raise for more. tests/test_gradescope_limits.py grades under those limits."""

from __future__ import annotations

import json
import zipfile

from grader.hosting import gradescope_defaults
from grader.check import GRADE_MARGIN


def config_of(bundle) -> dict:
    with zipfile.ZipFile(bundle) as zipped:
        return json.loads(zipped.read("config.json"))


def test_the_default_budget_ends_every_run_inside_the_default_timeout_with_room():
    budget = gradescope_defaults.BUDGET
    assert gradescope_defaults.run_seconds(budget) == gradescope_defaults.START_SECONDS + GRADE_MARGIN + budget
    assert gradescope_defaults.run_seconds(budget) <= 9 * 60  # a minute or more inside the 10
    assert gradescope_defaults.timeout_minutes(budget) <= gradescope_defaults.TIMEOUT_MINUTES
    assert gradescope_defaults.timeout_minutes(gradescope_defaults.largest_default_budget()) == 10
    assert gradescope_defaults.timeout_minutes(600) == 13  # the old default needed 13 minutes


def test_the_bundle_defaults_to_them_and_says_so(run_grader, tmp_path):
    run = run_grader("bundle", "--out", str(tmp_path / "a.zip"), "--seed", "7", json_report=False)
    assert run.code == 0
    assert config_of(tmp_path / "a.zip") == {"seed": 7, "budget": gradescope_defaults.BUDGET, "alongside": False}
    assert "fits Gradescope's defaults" in run.output and "raise the timeout" in run.output


def test_a_longer_budget_or_alongside_names_the_settings_to_raise(run_grader, tmp_path):
    run = run_grader("bundle", "--out", str(tmp_path / "b.zip"), "--seed", "7", "--budget", "900", json_report=False)
    assert run.code == 0 and "WARNING" in run.output and "at least 18 minutes" in run.output
    assert "fits Gradescope's defaults" not in run.output
    run = run_grader("bundle", "--out", str(tmp_path / "c.zip"), "--seed", "7", "--alongside", json_report=False)
    assert config_of(tmp_path / "c.zip")["alongside"] is True
    assert f"{gradescope_defaults.ALONGSIDE_MEMORY_MB} MB" in run.output and "fits" not in run.output
