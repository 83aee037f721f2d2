"""The catalogue's entries a person must judge: points kept, and the flags the review list must hold (or, for
NOT_TOLD, none). Slow (run with python -m pytest -m slow): no point depends on them, and the flags' rules are
unit-tested in CI (tests/unit/test_lineage.py, test_training_lineage.py, test_review.py)."""

from __future__ import annotations

import pytest

from tests.catalogue import LEFT_TO_A_PERSON, NOT_TOLD, grade_all, report, verdict

FOR_A_PERSON = LEFT_TO_A_PERSON + NOT_TOLD

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def outcomes():
    return grade_all(FOR_A_PERSON, jobs=4)


@pytest.mark.parametrize("entry", FOR_A_PERSON, ids=[entry.id for entry in FOR_A_PERSON])
def test_entry(entry, outcomes):
    assert verdict(entry, outcomes[entry.id]) == [], outcomes[entry.id]["output"][-3000:]


def test_flag_rate_report(outcomes, capsys):
    lines = report(FOR_A_PERSON, outcomes).splitlines()
    with capsys.disabled():
        print("\n" + "\n".join(lines))
    assert lines[2].endswith(f"{len(LEFT_TO_A_PERSON)}/{len(LEFT_TO_A_PERSON)}")
    assert lines[3].endswith(f"{len(NOT_TOLD)}/{len(NOT_TOLD)}")
