"""The grader's seed, in one room: where it comes from, how each purpose's seed derives from it, what the child
is given.

The walk goes one way. The command line (``--seed``, ``--seed-file``, ``$GRADER_SEED``), Gradescope's bundle
(its ``config.json``) or Classroom 50 (the commit) makes one ``GraderSeed``; the engine hands it to the checks'
``Context``, whose ``derived_seed(purpose)`` seeds each env and each case, and gives the child process
``for_child()`` only: a seed derived from the grader's, never the grader's own. The child seeds NumPy, Python and
Keras with ``numpy_seed`` of what it was given.

Every seed the grader derives is a hash of an scrypt key of its seed (``seed_key``), so a submission that sees
one derived seed (its own, an env's first observation) pays an scrypt per guess of the grader's seed.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import re
import secrets
from typing import Mapping

SEED_VARIABLE = "GRADER_SEED"
"""An instructor's seed for hosted graders; never in the environment of a child or of the rebuild process."""
DEFAULT_SEED = 2026
"""The seed when none is given: a student's grade is the same on every run."""
SHORT_SECRET_BITS = 100
"""A secret seed of fewer bits is short: ``secrets.randbits(128)`` gives fewer with a chance of 2**-28."""


class SeedError(ValueError):
    """A seed's text that is not an integer: the caller's usage error, with the source named."""


@functools.lru_cache(maxsize=64)
def seed_key(seed: int) -> bytes:
    """The grader's seed stretched by scrypt (16 MB, about 0.05 s, once per seed and process).

    A submission that tries to find the grader's seed from a derived one pays
    an scrypt per guess, not a SHA-256 (2**31 guesses: years of a core,
    against 45 minutes before). A 128-bit secret is out of reach either way;
    a short one only slower to find.
    """
    return hashlib.scrypt(str(int(seed)).encode(), salt=b"grader seed key", n=2**14, r=8, p=1, dklen=32)


def derive_seed(seed: int, purpose: str) -> int:
    """A 32-bit seed for one purpose from the grader's seed; it tells nothing of the grader's seed (SHA-256 of
    the seed's scrypt key, ``seed_key``)."""
    digest = hashlib.sha256(seed_key(seed) + b":" + purpose.encode()).digest()
    return int.from_bytes(digest[:4], "little")


def seed_for_child(seed: int) -> int:
    """The submission's process's own seed: 128 bits, derived like ``derive_seed``."""
    digest = hashlib.sha256(seed_key(seed) + b":child process").digest()
    return int.from_bytes(digest[:16], "little")


def numpy_seed(child_seed: int) -> int:
    """What the child seeds Python, NumPy and Keras with before an operation: its 128 bits cut to the 32 that
    NumPy's global seed takes."""
    return child_seed % 2**32


def short_secret(seed: int) -> str | None:
    """A warning when a secret seed is short enough to guess, or None."""
    bits = abs(int(seed)).bit_length()
    if bits >= SHORT_SECRET_BITS:
        return None
    return (f"the secret seed has only {bits} bits: a submission that learns one seed derived from it can search "
            "for it offline; use 128 random bits (python -c \"import secrets; print(secrets.randbits(128))\").")


def new_secret() -> int:
    """A new instructor's secret (a bundle made without ``--seed``): 128 random bits, not to be guessed."""
    return secrets.randbits(128)


@dataclasses.dataclass(frozen=True)
class GraderSeed:
    """The grader's seed for one grade, and whether it is a secret the report must not print."""

    value: int
    secret: bool = False

    def derived(self, purpose: str) -> int:
        """A seed for one purpose, fixed by the grader's seed: same seed, same report."""
        return derive_seed(self.value, purpose)

    def for_child(self) -> int:
        """What the submission's process is given: derived from the grader's seed, which it never receives."""
        return seed_for_child(self.value)

    def shown(self) -> str:
        """How the report's first line names it."""
        return "the secret seed" if self.secret else f"seed {self.value}"

    def warning(self) -> str | None:
        """A warning for a secret that is short enough to guess, or None."""
        return short_secret(self.value) if self.secret else None


def as_grader_seed(seed: "GraderSeed | int") -> GraderSeed:
    """A plain integer (a test's, a benchmark's) is a seed that may be printed."""
    return seed if isinstance(seed, GraderSeed) else GraderSeed(int(seed))


def parse(text: str, source: str) -> int:
    """A seed's text as an integer, or SeedError naming where it came from."""
    try:
        return int(text)
    except ValueError as error:
        raise SeedError(f"{source} must hold an integer, got {text[:20]!r}") from error


def from_command_line(flag: int | None, seed_file: str | None = None,
                      environ: Mapping[str, str] = os.environ) -> GraderSeed:
    """--seed, else --seed-file's contents, else $GRADER_SEED; where that is empty, the default seed.

    A seed from the file or the variable is a hosted grader's secret (the report does not print it); one given
    with --seed, or the default, is not.
    """
    if flag is not None:
        return GraderSeed(flag)
    if seed_file is not None:
        try:
            with open(seed_file, encoding="utf-8") as handle:
                text, source = handle.read().strip(), f"the seed file {seed_file}"
        except OSError as error:
            raise SeedError(f"cannot read the seed file {seed_file}: {error.strerror}") from error
    else:
        text, source = environ.get(SEED_VARIABLE, "").strip(), f"${SEED_VARIABLE}"
    value = parse(text, source) if text else DEFAULT_SEED
    return GraderSeed(value, secret=value != DEFAULT_SEED)


def for_bundle(flag: int | None, environ: Mapping[str, str] = os.environ) -> int | None:
    """The seed a new bundle carries: --seed, else $GRADER_SEED; None where neither is set (the bundle then makes
    a new secret)."""
    if flag is not None:
        return flag
    text = environ.get(SEED_VARIABLE, "").strip()
    return parse(text, f"${SEED_VARIABLE}") if text else None


def from_bundle(config: Mapping, environ: Mapping[str, str] = os.environ) -> GraderSeed:
    """Gradescope's grade: $GRADER_SEED, else the bundle's config.json; always a secret."""
    return GraderSeed(int(environ.get(SEED_VARIABLE) or config.get("seed", DEFAULT_SEED)), secret=True)


def from_commit(sha: str) -> int | None:
    """Classroom 50's grade: the commit's short SHA (7 hex digits) read as a number; None for no SHA.

    Public, as everything on Classroom 50 is: anyone can repeat the grade with ``--seed``; the same commit
    always gets the same seed, and two students' commits different ones.
    """
    sha = (sha or "").strip().lower()
    if not re.fullmatch(r"[0-9a-f]{7,64}", sha):
        return None
    return int(sha[:7], 16)
