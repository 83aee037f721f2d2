"""The grader against the catalogue: every mistake caught, every correct variant at full marks.

The catalogue's entries whose points are at stake (its mistakes and its
correct variants) are graded once per session, three submissions at a time
(on 2 cores beside the suite's other worker: many entries wait on a time
limit, idle), and each entry is then its own test with a readable id. Two
kinds are graded in tests/test_catalogue_slow.py, slow, to keep CI within 15
minutes: those that train for solved (SOLVED_IN_FULL, the costliest; the
solution's full grade and the solved check's decisions stay in CI, in
tests/test_grader.py and tests/unit/test_check_solved.py), and those a person
must judge (points kept, a flag or none; the flags' rules are unit-tested in
CI: tests/unit/test_lineage.py, test_training_lineage.py, test_labels.py, test_review.py), but for one of them
graded here too (FLAGGED_IN_CI).
"""

from __future__ import annotations

import pytest

from tests.catalogue import CORRECT, LEFT_TO_A_PERSON, MISTAKES, NOT_TOLD, SOLVED_IN_FULL, grade_all, report, verdict

FLAGGED_IN_CI = [entry for entry in LEFT_TO_A_PERSON if entry.id == "relabels-the-elite-from-the-second-iteration"]
"""One entry left to a person graded in CI as well: the other-labels flag end to end (the fits watched in a real
child, Keras left as the integrity check took it), on the cheat no weight flag catches."""
AT_STAKE = [entry for entry in MISTAKES + CORRECT if entry not in SOLVED_IN_FULL] + FLAGGED_IN_CI
"""The entries whose points the grader decides, but for those that train for solved: a mistake must lose them on
its own check, a correct variant keep them all (and stay unflagged); and FLAGGED_IN_CI, points kept and its flag
held."""


@pytest.fixture(scope="module")
def outcomes():
    return grade_all(AT_STAKE, jobs=3)


def test_the_catalogue_is_big_enough():
    assert len(MISTAKES) >= 30 and len(CORRECT) >= 8
    assert all(entry.said for entry in MISTAKES)  # each names the decision by message id, not only by words
    assert all(entry.flags and entry.correct for entry in LEFT_TO_A_PERSON)
    assert NOT_TOLD and all(entry.correct and not entry.flags for entry in NOT_TOLD)
    assert {check for entry in MISTAKES for check in entry.lose} >= {
        "init", "generate_model", "get_action", "get_samples", "filter_episodes", "train", "play", "solved"}


@pytest.mark.parametrize("entry", AT_STAKE, ids=[entry.id for entry in AT_STAKE])
def test_entry(entry, outcomes):
    assert verdict(entry, outcomes[entry.id]) == [], outcomes[entry.id]["output"][-3000:]


def test_catch_rate_report(outcomes, capsys):
    text = report(AT_STAKE, outcomes)
    with capsys.disabled():
        print("\n" + text)
    mistakes = [entry for entry in AT_STAKE if not entry.correct]
    correct = [entry for entry in AT_STAKE if entry.correct and not entry.flags]
    assert text.splitlines()[0].endswith(f"{len(mistakes)}/{len(mistakes)}")
    assert text.splitlines()[1].endswith(f"{len(correct)}/{len(correct)}")
    assert text.splitlines()[2].endswith(f"{len(FLAGGED_IN_CI)}/{len(FLAGGED_IN_CI)}")
