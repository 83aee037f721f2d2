"""Gradescope's ``run_autograder``: grade the student's file, write ``results/results.json``.

Gradescope lays out ``/autograder``: ``source/`` (this bundle), ``submission/``
(the student's upload) and ``results/`` (where ``results.json`` goes).
``GRADESCOPE_ROOT`` moves that root, for testing. The seed and budget come
from the bundle's ``config.json``, which students never see: it is made
readable by root alone, and student code runs as a user of its own
(``grader.sandbox.users.Unprivileged``), all of whose processes are killed before
``results.json`` is written, and which is contained (``grader.sandbox.containment``;
``config.json``'s ``"containment": "required"`` refuses to grade where it
cannot be; the log's first line says what is contained).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from grader import engine, registry, seed as grader_seed
from grader.sandbox import containment, runner as sandbox
from grader.hosting import designs, leaderboard
from grader.hosting.batch import CANDIDATE_SUFFIXES, PREFERRED_NAME
from grader.report import OUTPUT_FORMATS, CannotWrite, gradescope, write_json

VISIBILITY = "visible"
"""Students see each check's score and feedback as soon as it is graded: the feedback is the point."""
STDOUT_VISIBILITY = "hidden"
"""The autograder's log (progress, seeds) stays with the instructor."""


def find_candidate(folder: Path) -> tuple[Path | None, str | None]:
    """The file to grade, or why there is none."""
    if not folder.is_dir():
        return None, f"no submission folder ({folder})"
    files = [p for p in folder.rglob("*") if p.is_file() and p.suffix in CANDIDATE_SUFFIXES
             and not any(part.startswith((".", "__")) for part in p.relative_to(folder).parts)]
    preferred = [p for p in files if p.name == PREFERRED_NAME]
    if len(preferred) == 1:
        return preferred[0], None
    if len(files) == 1:
        return files[0], None
    if not files:
        found = ", ".join(sorted(p.name for p in folder.rglob("*") if p.is_file())) or "nothing"
        return None, (f"no .py or .ipynb file was submitted (found: {found}); submit {PREFERRED_NAME} "
                      "or your notebook")
    names = ", ".join(sorted(str(p.relative_to(folder)) for p in files))
    return None, f"{len(files)} files could be the agent ({names}); submit one, named {PREFERRED_NAME}"


def results_for_problem(problem: str) -> dict:
    tests = [{"name": check.id, "score": 0.0, "max_score": check.points, "status": "failed",
              "output": problem, "output_format": "text", "execution_time": 0.0, "visibility": VISIBILITY}
             for check in registry.CHECKS]
    return {"score": 0.0, "max_score": sum(c.points for c in registry.CHECKS), "execution_time": 0.0,
            "output": problem, **OUTPUT_FORMATS, "visibility": VISIBILITY, "stdout_visibility": STDOUT_VISIBILITY,
            "tests": tests}


def graded(candidate: Path, seed, budget: float, alongside: bool) -> tuple[list | None, dict]:
    """The candidate's results and results.json's data; a failure of the grader's own (whatever the file made
    it do) is results.json's problem, never a missing results.json."""
    try:
        results, elapsed = engine.grade(str(candidate), registry.CHECKS, seed, budget, False, out=sys.stdout,
                                        alongside=alongside)
        data = gradescope(results, elapsed, header=f"Graded {candidate.name}")
    except Exception as error:  # noqa: BLE001
        print(f"grader: error: the grader failed on this submission: {type(error).__name__}: {error}", flush=True)
        return None, results_for_problem(f"The autograder failed on this submission ({type(error).__name__}); "
                                         "please tell your instructor.")
    data["visibility"] = VISIBILITY
    data["stdout_visibility"] = STDOUT_VISIBILITY
    for test in data["tests"]:
        test["visibility"] = VISIBILITY
    return results, data


def run(root: Path) -> int:
    config_path = root / "source" / "config.json"
    config = json.loads(config_path.read_text(encoding="utf-8")) if config_path.exists() else {}
    if config_path.exists():
        os.chmod(config_path, 0o600)  # the seed: for root alone; student code runs as a user of its own
    seed = grader_seed.from_bundle(config)
    budget = float(config.get("budget", 600.0))
    alongside = bool(config.get("alongside", True))  # solved in a second child: twice the memory, for two CPUs
    containment.set_mode(config.get("containment"))  # else $GRADER_CONTAINMENT, else auto
    contained = sandbox.containment_summary()
    print(contained["summary"], flush=True)  # the autograder's log: the instructor's
    short = seed.warning()
    if short:
        print(f"grader: warning: {short}", flush=True)
    results_dir = root / "results"
    results_dir.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    candidate, problem = find_candidate(root / "submission")
    if contained["mode"] == "required" and contained["not_contained"]:
        candidate, problem = None, ("The autograder refused to grade: its configuration requires the submission's "
                                    "code to be contained, and here " + contained["summary"])
    results, data = (None, results_for_problem(problem)) if candidate is None else graded(candidate, seed, budget,
                                                                                            alongside)
    sandbox.end_every_child()  # nothing the submission started is left to touch results.json
    data["execution_time"] = round(time.monotonic() - start, 3)
    # not shown to students: what was contained, and the review list's flags (grader.evidence.review; never raises)
    design = designs.read(results) if results is not None else {}
    data["extra_data"] = {"containment": contained, "design": design,
                          "review": engine.review_of(results, str(candidate)) if results is not None else {}}
    if config.get("leaderboard"):  # the instructor's choice (bundle --leaderboard); students choose pseudonyms
        data["leaderboard"] = leaderboard.entries(design)
    try:
        write_json(str(results_dir / "results.json"), data)  # no symbolic link followed
    except CannotWrite as error:
        print(f"grader: error: {error}", flush=True)
        return 1  # no results: the autograder failed, and its log says why
    print(f"Wrote {results_dir / 'results.json'}: {data['score']:g}/{data['max_score']:g}")
    return 0  # a low score is a result, not an autograder failure


if __name__ == "__main__":
    sys.exit(run(Path(os.environ.get("GRADESCOPE_ROOT", "/autograder"))))
