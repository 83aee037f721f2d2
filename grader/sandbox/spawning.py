"""Starting a child's process, and the environment it gets: an allowlist of what Python, TensorFlow and the kit
need (``child_environment``), never the grader's seed nor whatever else the user's shell holds (a TA's
``GITHUB_TOKEN``, AWS keys).

The spawned interpreter inherits the C library's environment as it is at that moment (multiprocessing's spawn
passes none of its own), so ``spawn`` sets that environment, under a lock, to the allowlist for the instant of the
start and back afterwards, with ``os.putenv``/``os.unsetenv``: Python's ``os.environ``, which the grader's other
threads read, is never changed.
"""

from __future__ import annotations

import os
import threading
from typing import Mapping

from grader.seed import SEED_VARIABLE

ALLOWED = frozenset({
    # Where programs and libraries are, and who and where the process is (HOME, TMPDIR: the child's own folder).
    "PATH", "HOME", "TMPDIR", "USER", "LOGNAME", "LD_LIBRARY_PATH",
    # The language and the time zone: Python's and the C library's text encoding, dates in a student's output.
    "LANG", "LANGUAGE", "TZ",
    # The interpreter's own settings, those that decide where it finds itself and its packages and how it reads
    # and writes text (not PYTHONSTARTUP, PYTHONBREAKPOINT and the like: no use to a child).
    "PYTHONHOME", "PYTHONPATH", "PYTHONNOUSERSITE", "PYTHONSAFEPATH", "PYTHONUTF8", "PYTHONIOENCODING",
    "PYTHONHASHSEED", "PYTHONDONTWRITEBYTECODE", "PYTHONWARNINGS", "PYTHONPYCACHEPREFIX",
    # TensorFlow and Keras: their logging, their backend, their threads, the GPUs they may use.
    "TF_CPP_MIN_LOG_LEVEL", "TF_ENABLE_ONEDNN_OPTS", "TF_NUM_INTEROP_THREADS", "TF_NUM_INTRAOP_THREADS",
    "TF_FORCE_GPU_ALLOW_GROWTH", "KERAS_BACKEND", "CUDA_VISIBLE_DEVICES",
    # NumPy's BLAS and OpenMP threads (OPENBLAS_* and OMP_* by prefix, below).
    "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
    # Windows: what its Python and C runtime need to start at all (random numbers, the temporary folder).
    "SYSTEMROOT", "SYSTEMDRIVE", "WINDIR", "COMSPEC", "PATHEXT", "TEMP", "TMP", "USERPROFILE",
    "NUMBER_OF_PROCESSORS", "PROCESSOR_ARCHITECTURE",
})
"""The variables a child inherits from the grader's environment (docs/containment.md says why each)."""
ALLOWED_PREFIXES = ("LC_", "OPENBLAS_", "OMP_")
"""And those that start so: the locale's categories, OpenBLAS's and OpenMP's settings (threads, above all)."""


def child_environment(environ: Mapping[str, str], plan: dict | None = None) -> dict[str, str]:
    """What of ``environ`` a child (or the rebuild process) gets: the allowlist, never the grader's seed; with
    ``plan`` (it is to confine itself), one OpenBLAS thread until it has (NumPy's starts its own at import)."""
    kept = {key: value for key, value in environ.items()
            if (key.upper() in ALLOWED or key.upper().startswith(ALLOWED_PREFIXES)) and key != SEED_VARIABLE}
    if plan:
        kept["OPENBLAS_NUM_THREADS"] = "1"
    return kept


_SPAWNING = threading.Lock()
"""Held while a child is started with the C library's environment set to its own."""


def spawn(process, plan: dict | None) -> None:
    """``process.start()`` with the environment the child must inherit (``child_environment``); the C library's
    environment as it was afterwards, and os.environ untouched throughout."""
    with _SPAWNING:
        current = dict(os.environ)
        wanted = child_environment(current, plan)
        try:
            for key in current:
                if key not in wanted:
                    os.unsetenv(key)
            for key, value in wanted.items():
                os.putenv(key, value)
            process.start()
        finally:
            for key, value in os.environ.items():  # as os.environ says, which another thread may have changed
                os.putenv(key, value)
            for key in wanted:
                if key not in os.environ:
                    os.unsetenv(key)
