"""The Gradescope bundle, with its defaults, under a new Gradescope assignment's limits: run_autograder inside a
cgroup of 768 MB and half a CPU (benchmarks/gradescope_limits.py), on the solution. The report must be complete
and the memory of all its processes together must stay under the limit, with room; skipped where no memory and
cpu cgroup can be made (not root, no cgroup controllers)."""

from __future__ import annotations

import pytest

from benchmarks import gradescope_limits
from grader import registry
from tests.conftest import SOLUTION

WHY_NOT = gradescope_limits.available()


@pytest.mark.slow  # a whole grade at half a CPU, kept out of CI's 20 minutes: benchmarks/gradescope_limits.py's table
@pytest.mark.skipif(WHY_NOT is not None, reason=f"no memory and cpu cgroup here: {WHY_NOT}")
def test_the_bundle_grades_the_solution_completely_within_768_mb_and_half_a_cpu(tmp_path):
    root = tmp_path / "autograder"
    gradescope_limits.lay_out(root, SOLUTION, seed=99)
    outcome = gradescope_limits.run_limited(root)
    assert outcome["code"] == 0, outcome["errors"][-3000:]
    results = outcome["results"]
    assert results is not None, outcome["output"][-3000:]
    assert [test["name"] for test in results["tests"]] == registry.check_ids()
    assert all(test["output"] is not None for test in results["tests"])
    assert "stopped at the grade's time limit" not in outcome["output"]
    assert results["score"] == results["max_score"] == 100, outcome["output"][-3000:]
    assert outcome["oom_kills"] == 0
    # All its processes together: under the cap (the cgroup's own peak, page cache included), and the memory
    # the kernel cannot reclaim (anonymous) well under it: one TensorFlow in the grader, one in the child.
    assert outcome["peak_bytes"] < gradescope_limits.MEMORY_BYTES
    assert outcome["anonymous_peak_bytes"] < 640 * 2**20
