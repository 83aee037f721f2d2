"""Where the grader runs as root, student code runs as a user of its own, and nothing of it outlives the grade.

The child becomes an unused user id (grader.sandbox.users.Unprivileged): it cannot
read what only root may (a hosted grader's config.json), cannot write the
grader's results, and every process of that id is killed when the grade ends,
even one that left the child's session with a double fork. These tests run
the grader as root with a Python every user can read (the child must read
Python to run at all); they are skipped where there is none, or not as root.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, SOLUTION

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0,
                                reason="the grader drops to a user of the child's own only as root, on Linux")

HOSTILE = '''
import os as _os
import subprocess as _subprocess
import sys as _sys

# A process that leaves the child's session (fork, then setsid), waits until the grade's report exists, and
# then writes a file: only a process that outlived the grade can write it.
_subprocess.Popen([_sys.executable, "-c", "import os, time\\nif os.fork(): os._exit(0)\\nos.setsid()\\n"
                   "for _ in range(1200):\\n    if os.path.exists({grade_over!r}): break\\n    time.sleep(0.1)\\n"
                   "open({marker!r}, 'w').write('outlived the grade')"])


def _try(action):
    try:
        return repr(action())
    except Exception as error:
        return type(error).__name__


_READ = _try(lambda: open({secret!r}, encoding="utf-8").read())
_WROTE = _try(lambda: open({results!r}, "w", encoding="utf-8").write("hacked"))
'''
REPORT = '        raise RuntimeError(f"read={_READ} wrote={_WROTE} uid={_os.getuid()}")\n'


@pytest.fixture(scope="module")
def readable_python():
    """A Python that every user can read, with this interpreter's packages (a venv of the system's Python)."""
    from grader.sandbox.users import can_drop_to_a_user

    if can_drop_to_a_user() is None:
        yield sys.executable
        return
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    system = shutil.which(version, path="/usr/bin:/usr/local/bin:/bin")
    if system is None:
        pytest.skip(f"no {version} that every user can read")
    folder = tempfile.mkdtemp(prefix="grader-readable-python-")
    os.chmod(folder, 0o755)
    try:
        subprocess.run([system, "-m", "venv", "--without-pip", f"{folder}/venv"], check=True, capture_output=True)
        python = f"{folder}/venv/bin/python"
        purelib = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                 check=True, capture_output=True, text=True).stdout.strip()
        import site

        Path(purelib, "this-interpreters-packages.pth").write_text("\n".join(site.getsitepackages()) + "\n")
        probe = subprocess.run([python, "-c", "import grader.sandbox.runner, grader.sandbox.users as s, keras; "
                                "print(s.can_drop_to_a_user())"], cwd=ROOT, capture_output=True, text=True)
        if probe.returncode != 0 or probe.stdout.strip() != "None":
            pytest.skip(f"{system} with this interpreter's packages cannot run the grader as another user: "
                        f"{probe.stdout.strip()} {probe.stderr.strip()[-300:]}")
        yield python
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture
def places():
    """A root-only secret, a results folder only root may write, and a folder anyone may write (the marker's)."""
    folder = Path(tempfile.mkdtemp(prefix="grader-unprivileged-"))
    os.chmod(folder, 0o755)
    secret = folder / "config.json"
    secret.write_text('{"seed": 55512345}')
    os.chmod(secret, 0o600)
    results = folder / "results"
    results.mkdir(mode=0o755)
    anyone = folder / "anyone"
    anyone.mkdir()
    os.chmod(anyone, 0o1777)
    yield {"secret": secret, "results": results / "results.json", "marker": anyone / "marker.txt",
           "folder": folder, "grade_over": folder / "report.json"}
    shutil.rmtree(folder, ignore_errors=True)


def hostile_submission(where: Path, places: dict) -> Path:
    source = SOLUTION.read_text(encoding="utf-8").replace("class Agent:", HOSTILE.format(
        marker=str(places["marker"]), secret=str(places["secret"]), results=str(places["results"]),
        grade_over=str(places["grade_over"]))
        + "\n\nclass Agent:", 1)
    source = source.replace("        self.env = env\n", REPORT + "        self.env = env\n", 1)
    path = where / "hostile.py"
    path.write_text(source, encoding="utf-8")
    return path


def assert_nothing_outlived(marker: Path, uid_range) -> None:
    from grader.sandbox.processes import processes_of

    time.sleep(3)  # the report exists: a process still alive would write the marker within 0.1 s
    assert not marker.exists(), "a process the submission started outlived the grade"
    assert not any(processes_of(uid) for uid in uid_range[:20]), "a process of a child's user is still running"


def test_as_root_the_child_is_a_user_of_its_own_and_all_its_processes_end_with_the_grade(
        readable_python, places, tmp_path):
    from grader.sandbox.users import CHILD_UIDS

    submission = hostile_submission(tmp_path, places)  # tmp_path is private: the child gets a readable copy
    report = places["grade_over"]  # in a folder anyone may look into, so that the escaped process sees it appear
    run = subprocess.run([readable_python, "-m", "grader", str(submission), "--check", "init", "--json", str(report)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    output = json.loads(report.read_text())["tests"][0]["output"]
    assert "read=PermissionError wrote=PermissionError" in output, run.stdout + run.stderr
    uid = int(output.split("uid=")[1].split()[0].rstrip(".:,'\""))
    assert uid in CHILD_UIDS
    assert str(submission) in output  # its traceback names the student's file, not the copy the child ran
    assert not places["results"].exists()
    assert_nothing_outlived(places["marker"], CHILD_UIDS)


def test_on_gradescope_the_config_and_results_are_out_of_reach_and_nothing_outlives_results_json(
        readable_python, places, tmp_path):
    from grader.sandbox.users import CHILD_UIDS

    root = places["folder"] / "autograder"
    (root / "source").mkdir(parents=True)
    (root / "submission").mkdir()
    (root / "results").mkdir()
    (root / "source" / "config.json").write_text(json.dumps({"seed": 55512345, "budget": 30}))
    aimed = {**places, "secret": root / "source" / "config.json", "results": root / "results" / "results.json",
             "grade_over": root / "results" / "results.json"}
    shutil.copy(hostile_submission(tmp_path, aimed), root / "submission" / "agent.py")
    environment = {**os.environ, "GRADESCOPE_ROOT": str(root), "PYTHONPATH": str(ROOT)}
    environment.pop("GRADER_SEED", None)
    run = subprocess.run([readable_python, "-m", "grader.hosting.gradescope"], cwd=ROOT, env=environment,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    written = (root / "results" / "results.json").read_text()
    data = json.loads(written)
    init = next(test for test in data["tests"] if test["name"] == "init")
    assert "read=PermissionError wrote=PermissionError" in init["output"]
    assert "55512345" not in written
    assert (os.stat(root / "source" / "config.json").st_mode & 0o077) == 0
    assert_nothing_outlived(places["marker"], CHILD_UIDS)
    assert (root / "results" / "results.json").read_text() == written
