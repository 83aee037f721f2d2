"""The catalogue's slow part (python -m pytest -m slow): the entries that train for solved (SOLVED_IN_FULL, the
costliest grades), and those a person must judge (points kept, and the flags the review list must hold, or for
NOT_TOLD none; their rules are unit-tested in CI: tests/unit/test_lineage.py, test_training_lineage.py,
test_labels.py, test_review.py)."""

from __future__ import annotations

import pytest

from tests.catalogue import LEFT_TO_A_PERSON, NOT_TOLD, SOLVED_IN_FULL, grade_all, report, verdict

SLOW = SOLVED_IN_FULL + LEFT_TO_A_PERSON + NOT_TOLD

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def outcomes():
    return grade_all(SLOW, jobs=4)


@pytest.mark.parametrize("entry", SLOW, ids=[entry.id for entry in SLOW])
def test_entry(entry, outcomes):
    assert verdict(entry, outcomes[entry.id]) == [], outcomes[entry.id]["output"][-3000:]


def test_catch_and_flag_rate_report(outcomes, capsys):
    lines = report(SLOW, outcomes).splitlines()
    with capsys.disabled():
        print("\n" + "\n".join(lines))
    mistakes = [entry for entry in SOLVED_IN_FULL if not entry.correct]
    assert lines[0].endswith(f"{len(mistakes)}/{len(mistakes)}")
    assert lines[1].endswith(f"{len(SOLVED_IN_FULL) - len(mistakes)}/{len(SOLVED_IN_FULL) - len(mistakes)}")
    assert lines[2].endswith(f"{len(LEFT_TO_A_PERSON)}/{len(LEFT_TO_A_PERSON)}")
    assert lines[3].endswith(f"{len(NOT_TOLD)}/{len(NOT_TOLD)}")
