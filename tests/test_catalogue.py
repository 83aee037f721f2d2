"""The grader against the catalogue: every mistake caught, every correct variant at full marks.

The catalogue's entries whose points are at stake (its mistakes and its
correct variants) are graded once per session, four submissions at a time
(on 2 cores: many entries wait on a time limit, idle), and each entry is then
its own test with a readable id. The entries a person must judge (points
kept, a flag or none) cost no point whatever the grader does: they are
graded in tests/test_catalogue_flags.py, slow, beside the flags' unit tests
that CI runs (tests/unit/test_lineage.py, test_training_lineage.py, test_review.py).
"""

from __future__ import annotations

import pytest

from tests.catalogue import CORRECT, LEFT_TO_A_PERSON, MISTAKES, NOT_TOLD, grade_all, report, verdict

AT_STAKE = MISTAKES + CORRECT
"""The entries whose points the grader decides: a mistake must lose them on its own check, a correct variant keep
them all (and stay unflagged)."""


@pytest.fixture(scope="module")
def outcomes():
    return grade_all(AT_STAKE, jobs=4)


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
    assert text.splitlines()[0].endswith(f"{len(MISTAKES)}/{len(MISTAKES)}")
    assert text.splitlines()[1].endswith(f"{len(CORRECT)}/{len(CORRECT)}")
