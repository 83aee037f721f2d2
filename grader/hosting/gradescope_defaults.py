"""What a new Gradescope assignment gives an autograder, and the bundle's defaults that fit it.

Gradescope's defaults (its autograder docs, "Troubleshooting"; ``../shared/FACTS.md``):
768 MB of memory, half a virtual CPU, and a 10-minute overall timeout, past
which the student gets 0 and sees no test at all. The bundle
(``python -m grader bundle``) fits them by default: a training budget whose
whole run ends by about 8.5 minutes, and the checks graded by one child
process at a time (the solved check alongside, in a second child, would need
a second TensorFlow, about 250 MB more, for no speed on half a CPU).
``benchmarks/gradescope_limits.py`` measures it inside a cgroup with those
limits; ``tests/test_gradescope_limits.py`` holds the bundle to them.
"""

from __future__ import annotations

import math

from grader.check import GRADE_MARGIN

MEMORY_MB = 768
CPUS = 0.5
TIMEOUT_MINUTES = 10
START_SECONDS = 30.0
"""Python, the grader and its first imports before the grade's own clock starts, and results.json after its
end, at half a CPU (about 5 s measured; six times that allowed)."""
BUDGET = 360.0
"""The bundle's default training budget: the run ends at most START_SECONDS + GRADE_MARGIN + 360 s = 8.5 minutes
after it starts, whatever the submission does, 1.5 minutes inside the default timeout."""
ALONGSIDE_MEMORY_MB = 1536
ALONGSIDE_CPUS = 1.0


def run_seconds(budget: float) -> float:
    """The longest a run of run_autograder takes (install excluded): the grade's own bound and the start."""
    return START_SECONDS + GRADE_MARGIN + budget


def timeout_minutes(budget: float) -> int:
    """The autograder timeout this budget needs, in whole minutes."""
    return math.ceil(run_seconds(budget) / 60.0)


def largest_default_budget() -> float:
    """The longest budget whose run fits the default 10-minute timeout."""
    return TIMEOUT_MINUTES * 60 - START_SECONDS - GRADE_MARGIN


def advice(budget: float, alongside: bool) -> list[str]:
    """What the bundle says of Gradescope's settings: whether it fits the defaults, and what to raise."""
    lines = []
    fits = timeout_minutes(budget) <= TIMEOUT_MINUTES and not alongside
    if fits:
        lines.append(f"It fits Gradescope's defaults for a new assignment ({MEMORY_MB} MB, {CPUS:g} CPU, a "
                     f"{TIMEOUT_MINUTES}-minute timeout): each run ends within {run_seconds(budget) / 60:.1f} minutes "
                     "whatever the submission does, the checks graded one child process at a time.")
    if timeout_minutes(budget) > TIMEOUT_MINUTES:
        lines.append(f"WARNING: a budget of {budget:g} s needs an autograder timeout of at least "
                     f"{timeout_minutes(budget)} minutes (Settings, Autograder, Timeout; the default is "
                     f"{TIMEOUT_MINUTES}): below it, every submission that trains until its budget runs out gets 0 "
                     f"and sees no test. The largest budget for the default timeout is {largest_default_budget():g} s.")
    if alongside:
        lines.append(f"--alongside runs the solved check in a second process: give the autograder at least "
                     f"{ALONGSIDE_MEMORY_MB} MB and {ALONGSIDE_CPUS:g} CPU (Settings, Autograder; the defaults, "
                     f"{MEMORY_MB} MB and {CPUS:g} CPU, are too little: two TensorFlows on half a CPU thrash).")
    else:
        lines.append(f"For a longer budget B: raise the timeout to at least B + {GRADE_MARGIN + START_SECONDS:g} s. "
                     f"With {ALONGSIDE_MEMORY_MB} MB and {ALONGSIDE_CPUS:g} CPU or more, --alongside makes a grade "
                     "faster.")
    return lines
