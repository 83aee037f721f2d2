"""What a submission starts ends with its grade, and the grader's secret seed never reaches it."""

from __future__ import annotations

import os
import time

import pytest

from tests.conftest import SOLUTION

SECRET = str(7 ** 8)
"""The hosted grader's seed in these tests; its digits appear nowhere in the kit's files (checked below)."""

OUTLIVES = '''
import subprocess as _subprocess
import sys as _sys

_subprocess.Popen([_sys.executable, "-c", "import time; time.sleep(6); open({path!r}, 'w').write('x')"])
'''

SNOOPS = '''
import gc as _gc
import os as _os


def _everything_it_can_find(kit_root):
    found = [f"{key}={value}" for key, value in _os.environ.items()]
    for item in _gc.get_objects():
        values = item.values() if isinstance(item, dict) else item if isinstance(item, (list, tuple)) else ()
        try:
            found.extend(str(value) for value in values if isinstance(value, int) and not isinstance(value, bool))
        except Exception:
            pass
        for name in ("seed", "grader_seed"):
            try:
                value = getattr(item, name, None)
            except Exception:  # some objects load things on attribute access (ctypes' loaders)
                continue
            if isinstance(value, int):
                found.append(str(value))
    for folder, _dirs, files in _os.walk(kit_root):
        if ".ci-venv" in folder or ".git" in folder or "venv" in folder:
            continue
        for name in files:
            try:
                with open(_os.path.join(folder, name), encoding="utf-8") as handle:
                    found.append(handle.read())
            except Exception:
                pass
    return found


def _snoop():
    found = _everything_it_can_find(KIT_ROOT)
    with open(DUMP, "a", encoding="utf-8") as handle:
        handle.write("\\n".join(found))
    raise RuntimeError(" ".join(found)[-500:])
'''


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups are POSIX")
def test_a_process_the_submission_starts_does_not_outlive_the_grade(run_grader, tmp_path):
    marker = tmp_path / "written-after-the-grade.txt"
    submission = tmp_path / "outlives.py"
    submission.write_text(SOLUTION.read_text().replace("class Agent:", OUTLIVES.format(path=str(marker))
                                                       + "\n\nclass Agent:", 1), encoding="utf-8")
    run = run_grader(str(submission), "--check", "filter_episodes")
    assert run.code == 0, run.output
    time.sleep(8)  # past the moment the process it started would have written the file
    assert not marker.exists(), "a process started by the submission outlived the grade"


def test_the_secret_seed_reaches_neither_the_report_nor_the_submissions_process(run_grader, tmp_path, monkeypatch):
    from tests.conftest import ROOT

    for folder, _dirs, files in os.walk(ROOT):
        if any(part in folder for part in (".git", "venv", "__pycache__", ".benchmark-cache")):
            continue
        for name in files:
            try:
                text = open(os.path.join(folder, name), encoding="utf-8").read()
            except (UnicodeDecodeError, OSError):
                continue
            assert SECRET not in text, f"{name} holds the test's secret digits: choose another SECRET"
    dump = tmp_path / "everything.txt"
    submission = tmp_path / "snoops.py"
    snoops = f"KIT_ROOT = {str(ROOT)!r}\nDUMP = {str(dump)!r}\n" + SNOOPS
    source = SOLUTION.read_text().replace("class Agent:", snoops + "\n\nclass Agent:", 1)
    source = source.replace("        self.env = env\n", "        _snoop()\n        self.env = env\n", 1)
    submission.write_text(source, encoding="utf-8")
    monkeypatch.setenv("GRADER_SEED", SECRET)
    # Off: what the child's process holds, whatever confines it (contained, it could not even write its dump:
    # tests/test_hostile.py).
    run = run_grader(str(submission), "--check", "init", "--check", "filter_episodes", "--check", "train",
                     "--containment", "off")
    assert "RuntimeError" in run.output  # it did look
    assert dump.exists() and len(dump.read_text(encoding="utf-8")) > 1000
    assert SECRET not in dump.read_text(encoding="utf-8")
    assert SECRET not in run.output  # the header says where the seed came from, not what it is
    assert all(SECRET not in test["output"] for test in run.results["tests"])
    assert os.environ["GRADER_SEED"] == SECRET  # the grader's own environment is as it was
