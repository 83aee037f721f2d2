"""The grader's seed in its one room (grader/seed.py): where it comes from, what derives from it, what the child
is given, and that the walk from the command line to the child goes one way."""

from __future__ import annotations

import io

import pytest

from grader import engine, registry, seed
from grader.seed import GraderSeed
from tests.unit.test_engine import FIRST, Scripted


def test_the_command_lines_seed_the_file_the_variable_or_the_default(tmp_path):
    assert seed.from_command_line(7, environ={"GRADER_SEED": "9"}) == GraderSeed(7)  # the flag wins, printed
    assert seed.from_command_line(None, environ={"GRADER_SEED": " 9 "}) == GraderSeed(9, secret=True)
    assert seed.from_command_line(None, environ={}) == GraderSeed(seed.DEFAULT_SEED)
    (tmp_path / "seed").write_text("123\n")
    assert seed.from_command_line(None, str(tmp_path / "seed"), environ={"GRADER_SEED": "9"}) == GraderSeed(
        123, secret=True)
    with pytest.raises(seed.SeedError, match=r"\$GRADER_SEED must hold an integer, got 'x'"):
        seed.from_command_line(None, environ={"GRADER_SEED": "x"})
    with pytest.raises(seed.SeedError, match="cannot read the seed file"):
        seed.from_command_line(None, str(tmp_path / "missing"))


def test_a_bundles_seed_and_a_hosted_grades_seed():
    assert seed.for_bundle(5, environ={"GRADER_SEED": "6"}) == 5
    assert seed.for_bundle(None, environ={"GRADER_SEED": "6"}) == 6
    assert seed.for_bundle(None, environ={}) is None  # the bundle makes a new secret
    assert seed.new_secret() != seed.new_secret() and seed.new_secret().bit_length() <= 128
    assert seed.from_bundle({"seed": 41}, environ={}) == GraderSeed(41, secret=True)
    assert seed.from_bundle({"seed": 41}, environ={"GRADER_SEED": "42"}) == GraderSeed(42, secret=True)


def test_what_derives_from_the_seed_and_what_the_report_shows():
    secret = GraderSeed(2026, secret=True)
    assert secret.derived("play") == seed.derive_seed(2026, "play") != secret.derived("get_action")
    assert secret.for_child() == seed.seed_for_child(2026) != 2026
    assert 0 <= seed.numpy_seed(secret.for_child()) < 2**32
    assert secret.shown() == "the secret seed" and GraderSeed(5).shown() == "seed 5"
    assert "only 11 bits" in secret.warning() and GraderSeed(5).warning() is None  # a printed seed is no secret


def test_the_engine_gives_the_child_the_derived_seed_never_the_graders(monkeypatch):
    monkeypatch.setattr(registry, "CHECKS", [FIRST])
    given = []

    class Recording(Scripted):
        def __call__(self, path, child_seed, operations):
            given.append(child_seed)
            return super().__call__(path, child_seed, operations)

    out = io.StringIO()
    engine.grade("student.py", [FIRST], GraderSeed(31337, secret=True), 30.0, False, out=out, alongside=False,
                 sandbox_factory=Recording(), warm_up=None)
    assert given == [seed.seed_for_child(31337)]
    assert "31337" not in out.getvalue() and "(the secret seed)" in out.getvalue()
