"""Classroom 50's autograder, piece by piece: the folder it writes, the budget it fits, the result.json it makes
(schema-valid, whole points), the install it skips or runs, the release body; and the retired GitHub Classroom.

tests/test_classroom50.py runs the written autograder.py as Classroom 50's runner does, on real checkouts.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from grader.messages import Messages
from grader import registry, seed as grader_seed
from grader.hosting import classroom50, classroom50_runner, packaging
from grader.check import GRADE_MARGIN, Result
from tests.classroom50_contract import problems

ENVIRONMENT = {"CLASSROOM": "cartpole-class", "ASSIGNMENT": "cartpole", "OWNER": "alice", "USERNAME": "alice",
               "ASSIGNMENT_TYPE": "individual", "SUBMISSION_TAG": "submit/2026-12-15T10-00-00Z-0123456",
               "GITHUB_SHA": "0123456789abcdef0123456789abcdef01234567",
               "COMMIT_URL": "https://github.com/org/cartpole-class-cartpole-alice/commit/0123456",
               "RELEASE_URL": "https://github.com/org/cartpole-class-cartpole-alice/releases/tag/submit%2F...",
               "REVIEW_URL": "https://github.com/org/cartpole-class-cartpole-alice/compare/a...0123456"}
SETTINGS = {"classroom": "cartpole-class", "assignment": "cartpole", "budget": 360.0, "file": "agent_template.py"}


def write(run_grader, tmp_path, *extra):
    return run_grader("classroom50", "--classroom", "cartpole-class", "--assignment", "cartpole", "--out",
                      str(tmp_path / "config"), *extra, json_report=False)


def test_the_folder_holds_the_autograder_its_grader_requirements_runtime_and_the_teachers_commands(run_grader,
                                                                                                   tmp_path):
    run = write(run_grader, tmp_path, "--org", "my-org", "--template", "my-org/cartpole-template")
    assert run.code == 0, run.errors
    folder = tmp_path / "config" / "cartpole-class" / "autograders" / "cartpole"
    names = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
    assert {"autograder.py", "settings.json", "requirements.txt", "runtime.json", "README.md",
            "grader/cli.py", "grader/hosting/classroom50.py", "grader/hosting/classroom50_runner.py",
            "grader/hosting/templates/classroom50-README.md"} <= names
    assert not any(name.startswith((".github", "tests", "benchmarks")) or "solution" in name for name in names)
    for path in folder.rglob("*"):
        if path.is_file():
            assert not any(marker in path.read_text(encoding="utf-8") for marker in packaging.SOLUTION_MARKERS), path
    requirements = (folder / "requirements.txt").read_text()
    assert "tensorflow-cpu>=2.16,<3" in requirements and "gymnasium[classic-control]>=1.0,<2" in requirements
    assert not any(name in requirements.lower() for name in ("pytest", "pyyaml", "jsonschema"))
    assert json.loads((folder / "runtime.json").read_text()) == {"runs-on": "ubuntu-latest", "python": "3.11"}
    settings = json.loads((folder / "settings.json").read_text())
    assert settings["budget"] == classroom50.DEFAULT_BUDGET and settings["file"] == "agent_template.py"
    command = ('gh teacher assignment add my-org cartpole-class cartpole --name "CartPole" --template '
               "my-org/cartpole-template --runtime cartpole-class/autograders/cartpole/runtime.json")
    readme = (folder / "README.md").read_text()
    assert command in readme and command in run.output
    assert '["learning-curve.png"]' in readme and "Submission release files" in readme
    assert "secret" in readme and "Gradescope" in readme and "round down" in readme
    assert (folder / "autograder.py").read_text() == classroom50.AUTOGRADER_PY
    # Run again (a newer kit): it replaces its own folder, and says so.
    assert "Replaced" in write(run_grader, tmp_path).output


def test_an_autograder_of_the_teachers_own_is_never_overwritten(run_grader, tmp_path):
    folder = tmp_path / "config" / "cartpole-class" / "autograders" / "cartpole"
    folder.mkdir(parents=True)
    (folder / "autograder.py").write_text("print('my own')\n")
    run = write(run_grader, tmp_path)
    assert run.code == 2 and "of your own" in run.errors
    assert (folder / "autograder.py").read_text() == "print('my own')\n"


def test_the_default_budget_fits_the_15_minute_job_and_a_longer_one_is_refused_with_the_largest(run_grader,
                                                                                               tmp_path):
    largest = classroom50.largest_budget()
    assert largest == 15 * 60 - classroom50.INSTALL_SECONDS - classroom50.OTHER_STEPS_SECONDS \
        - classroom50.START_SECONDS - GRADE_MARGIN == 450
    assert classroom50.DEFAULT_BUDGET < largest  # room to spare
    assert classroom50.budget_refusal(largest) is None
    run = write(run_grader, tmp_path, "--budget", str(largest + 1))
    assert run.code == 2 and f"at most {largest:g} s" in run.errors
    assert not (tmp_path / "config").exists()
    for text in ("abc", "-1"):  # no number, or none above 0: one line in words, never "invalid _positive value"
        run = write(run_grader, tmp_path, "--budget", text)
        assert run.code == 2 and f"--budget: must be a positive number of seconds, got {text}" in run.errors


@pytest.mark.parametrize("arguments", [["--classroom", "Bad_Name"], ["--assignment", "x"],
                                       ["--file", "../agent.py"], ["--file", "agent.txt"]])
def test_what_classroom50_would_refuse_is_refused_here(run_grader, tmp_path, arguments):
    given = {"--classroom": "cartpole-class", "--assignment": "cartpole"}
    given.update(dict(zip(arguments[::2], arguments[1::2])))
    run = run_grader("classroom50", *[part for pair in given.items() for part in pair], "--out",
                     str(tmp_path / "config"), json_report=False)
    assert run.code == 2


def test_the_commit_is_the_seed_public_and_repeatable():
    assert grader_seed.from_commit("0123456789abcdef0123456789abcdef01234567") == 0x0123456
    assert grader_seed.from_commit("ABCDEF1") == 0xABCDEF1
    assert grader_seed.from_commit("") is None and grader_seed.from_commit("not-a-sha") is None


SAY = Messages("test_classroom50", short="{check} fell short | with a pipe")


def results_of(scores: dict[str, float]) -> list[Result]:
    results = []
    for check in registry.CHECKS:
        result = Result(check.id, check.points, score=scores.get(check.id, check.points))
        if not result.passed:
            result.fail(SAY.short(check=check.id))
        results.append(result)
    return results


def test_result_json_is_classroom50s_schema_with_whole_points_rounded_down(tmp_path):
    results = results_of({"solved": 25 * 0.924, "train": 5.0, "play": 0.0})
    fields = classroom50_runner.identity(ENVIRONMENT, SETTINGS, tmp_path)
    document = classroom50_runner.result_document(fields, classroom50_runner.tests_of(results))
    assert problems(document) == []
    assert set(document) <= set(classroom50_top_fields())
    by_name = {test["test-name"]: test for test in document["tests"]}
    assert [test["test-name"] for test in document["tests"]] == registry.check_ids()
    assert by_name["solved"]["score"] == 23 and by_name["solved"]["exact-score"] == 23.1  # 23.1 rounds down
    assert by_name["train"]["score"] == 5 and by_name["play"]["score"] == 0
    assert not by_name["solved"]["passed"] and by_name["init"]["passed"]
    assert document["score"] == 100 - 25 - 10 - 5 + 23 + 5 == 88 and document["max-score"] == 100
    assert document["submission"] == ENVIRONMENT["SUBMISSION_TAG"] and document["owner"] == "alice"
    assert "fell short" in by_name["solved"]["output"]


def classroom50_top_fields():
    from tests.classroom50_contract import SCHEMA

    return SCHEMA["properties"].keys()


def test_without_classroom50s_environment_the_fields_are_stand_ins_that_still_validate(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "agent_template.py").write_text("x = 1\n")
    subprocess.run(["git", "-C", str(tmp_path), "add", "."], check=True)
    subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=s", "-c", "user.email=s@example.org", "commit",
                    "-q", "-m", "work", "--date", "2026-12-01T10:00:00+01:00"],
                   check=True, env={"GIT_COMMITTER_DATE": "2026-12-01T10:00:00+01:00", "PATH": "/usr/bin:/bin"})
    fields = classroom50_runner.identity({}, SETTINGS, tmp_path)
    assert fields["datetime"] == "2026-12-01T09:00:00Z"  # the commit's committer date, in UTC
    assert len(fields["sha"]) == 40 and fields["submission"] == f"submit/local-{fields['sha'][:7]}"
    document = classroom50_runner.result_document(fields, classroom50_runner.tests_of(results_of({})))
    assert problems(document) == [] and document["classroom"] == "cartpole-class"


def test_the_install_command_is_pip_for_this_python_with_the_kits_ranges():
    command = classroom50_runner.install_command(Path("/bundle/requirements.txt"), python="/opt/python3.11")
    assert command[:4] == ["/opt/python3.11", "-m", "pip", "install"]
    assert command[-2:] == ["-r", "/bundle/requirements.txt"] and "--quiet" in command


class Runs:
    def __init__(self, code: int):
        self.code, self.commands = code, []

    def __call__(self, command, **keywords):
        self.commands.append(command)
        return subprocess.CompletedProcess(command, self.code)


@pytest.mark.parametrize("requirement, mode, runs", [
    ("numpy>=1", "auto", False),  # installed already: no install
    ("numpy>=1", "never", False),
    ("numpy>=1", "always", True),
    ("numpy<1", "auto", True),  # outside the range
    ("surely-not-a-package-of-this-kit>=1", "auto", True),
    ('surely-not-a-package-of-this-kit>=1; sys_platform == "no-such-platform"', "auto", False),  # not for here
])
def test_the_install_is_skipped_when_the_packages_are_there_and_run_otherwise(tmp_path, requirement, mode, runs):
    (tmp_path / "requirements.txt").write_text(requirement + "\n")
    pip = Runs(0)
    said = classroom50_runner.install(tmp_path, {classroom50_runner.INSTALL_VARIABLE: mode}, FakeOut(), run=pip)
    assert bool(pip.commands) == runs
    assert ("installed the kit's packages" in said) == runs


def test_a_failed_install_is_an_infrastructure_error_naming_the_runtime_block(tmp_path):
    (tmp_path / "requirements.txt").write_text("surely-not-a-package-of-this-kit>=1\n")
    (tmp_path / "settings.json").write_text(json.dumps({**SETTINGS, "python": classroom50.PYTHON}))
    with pytest.raises(classroom50_runner.InstallFailed, match="runtime block"):
        classroom50_runner.install(tmp_path, {}, FakeOut(), run=Runs(1))
    out = FakeOut()
    assert classroom50_runner.autograde(tmp_path, {classroom50_runner.INSTALL_VARIABLE: "sometimes"}, tmp_path,
                                        out) == 1
    assert "::error::" in out.text and not (tmp_path / "result.json").exists()


class FakeOut:
    def __init__(self):
        self.text = ""

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_the_release_body_is_what_a_student_reads(tmp_path):
    results = results_of({"solved": 25 * 0.924})
    fields = classroom50_runner.identity(ENVIRONMENT, SETTINGS, tmp_path)
    document = classroom50_runner.result_document(fields, classroom50_runner.tests_of(results))
    report = "Grading agent_template.py\n```\nstudent output with a fence\n````\nNext step: fix solved: more."
    body = classroom50_runner.release_body(document, results, report, 0x0123456, ENVIRONMENT["GITHUB_SHA"],
                                           "agent_template.py", True, "Training ... ▁▂▃▄▅ ▆▇███",
                                           "Next step: fix solved: more.", 360.0)
    assert body.startswith("## CartPole grade: 98/100")
    assert "| `solved` | FAIL | 23/25 | solved fell short \\| with a pipe |" in body
    assert "| `init` | PASS | 10/10 |  |" in body
    assert "round down" in body and "▁▂▃▄▅ ▆▇███" in body and "learning-curve.png" in body
    assert "**Next step: fix solved: more.**" in body
    assert f"python -m grader --seed {0x0123456} --budget 360 agent_template.py" in body
    assert "`````text\n" in body  # a fence longer than any in the report


def test_the_next_step_is_the_reports_own_line_unwrapped():
    report = "table\nNext step: fix init: For Acrobot-v1 (6 observations, 3 actions): self.observations is 4\n" \
             "  (env.observation_space.shape[0]).\n"
    assert classroom50_runner.told_next_step(report) == (
        "Next step: fix init: For Acrobot-v1 (6 observations, 3 actions): "
        "self.observations is 4 (env.observation_space.shape[0]).")


def test_handout_classroom_is_a_classroom50_template_without_the_reserved_workflow():
    files = packaging.handout_files(on_classroom=True)
    assert classroom50.RESERVED_WORKFLOW not in files and ".github/workflows/classroom.yml" not in files
    assert not any(name.startswith(".github/") for name in files)
    readme = files["README.md"]
    assert "## Your grade on Classroom 50" in readme and "round down" in readme
    with pytest.raises(RuntimeError, match="autograde.yaml"):
        classroom50.check_template({**files, classroom50.RESERVED_WORKFLOW: "on: push"})


def test_what_autograder_py_imports_first_needs_only_the_standard_library():
    """On Classroom 50's runner the Python is bare until the install: the import that starts it must not need
    numpy, gymnasium or TensorFlow (python -S leaves site-packages out)."""
    import sys

    from tests.conftest import ROOT

    completed = subprocess.run([sys.executable, "-S", "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                                "import grader.hosting.classroom50_runner as c; assert 'numpy' not in sys.modules; "
                                "print(c.grader_seed.from_commit('abcdef1'), callable(c.autograde))", str(ROOT)],
                               capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.split() == [str(0xABCDEF1), "True"]
    assert "\nfrom grader.hosting.classroom50_runner import autograde  " in classroom50.AUTOGRADER_PY  # what autograder.py imports


def test_result_json_replaces_a_link_planted_there_and_leaves_its_target_alone(tmp_path, monkeypatch):
    (tmp_path / "settings.json").write_text(json.dumps({**SETTINGS, "python": classroom50.PYTHON}))
    monkeypatch.setattr(classroom50_runner, "install", lambda *arguments, **keywords: "nothing to install")
    monkeypatch.setattr(classroom50_runner, "grade_checkout",
                        lambda *arguments: ({"score": 1, "max-score": 2}, "the body"))
    target = tmp_path / "outside.txt"
    target.write_text("untouched")
    (tmp_path / "result.json").symlink_to(target)
    assert classroom50_runner.autograde(tmp_path, {}, tmp_path, FakeOut()) == 0
    assert target.read_text() == "untouched" and not (tmp_path / "result.json").is_symlink()
    assert json.loads((tmp_path / "result.json").read_text()) == {"score": 1, "max-score": 2}
