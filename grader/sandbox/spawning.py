"""Starting a child's process: the spawned interpreter inherits os.environ as it is at that moment, so it is
started, under a lock, without the grader's seed (and with one OpenBLAS thread while it is to confine itself)."""

from __future__ import annotations

import os
import threading

from grader.seed import SEED_VARIABLE

_SPAWNING = threading.Lock()
"""Held while a child is started without SEED_VARIABLE in the environment it inherits."""


def spawn(process, plan: dict | None) -> None:
    """``process.start()`` with the environment the child must inherit; os.environ as it was afterwards."""
    with _SPAWNING:  # the spawned interpreter inherits os.environ as it is now: without the grader's seed
        secret = os.environ.pop(SEED_VARIABLE, None)
        # One thread until the child has confined itself (NumPy's OpenBLAS starts its own at import).
        threads = os.environ.get("OPENBLAS_NUM_THREADS")
        if plan:
            os.environ["OPENBLAS_NUM_THREADS"] = "1"
        try:
            process.start()
        finally:
            if secret is not None:
                os.environ[SEED_VARIABLE] = secret
            if plan:
                if threads is None:
                    os.environ.pop("OPENBLAS_NUM_THREADS", None)
                else:
                    os.environ["OPENBLAS_NUM_THREADS"] = threads
