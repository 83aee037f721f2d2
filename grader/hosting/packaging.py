"""What the kit hands out: ``python -m grader bundle`` (Gradescope's autograder zip, fitted to a new assignment's
limits), ``python -m grader handout`` (the students' kit, as a .zip or as a repository folder; ``--classroom``: a
Classroom 50 template). Classroom 50's autograder and the plain Actions workflow are ``grader.hosting.classroom50`` and
``grader.hosting.actions``. ``grader.cli`` parses their command lines."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

from grader import seed as grader_seed
from grader.hosting import classroom50, gradescope_defaults

KIT = Path(__file__).resolve().parents[2]
GRADER = KIT / "grader"
SHIPPED_PACKAGES = (GRADER, KIT / "kitcore")
"""What the grader runs on: itself and the neutral core it shares with the lecture's tooling."""
TEMPLATES = "templates"
"""A package's folder of the text files its code fills in (grader/hosting/templates/classroom50-README.md): shipped
with the .py files, since the commands that read them run wherever the grader is."""

SETUP_SH = """#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image.
set -euo pipefail
apt-get update
apt-get install -y python3 python3-pip python3-venv
python3 -m pip install -r /autograder/source/requirements.txt \\
  || python3 -m pip install --break-system-packages -r /autograder/source/requirements.txt
"""

RUN_AUTOGRADER = """#!/usr/bin/env bash
# Gradescope runs this for every submission; GRADESCOPE_ROOT moves /autograder (for testing).
cd "${GRADESCOPE_ROOT:-/autograder}/source"
exec python3 -m grader.hosting.gradescope
"""

_SOLUTION_MODULE = "agent" + "_solution"  # spelled in two parts so that this file does not match itself
SOLUTION_MARKERS = (_SOLUTION_MODULE, "elite_observations" + ".extend", "play_in" + "_lockstep(agent")


def grader_files() -> dict[str, bytes]:
    """The grader's source and the core it runs on, by path in the kit (grader/..., kitcore/...), its templates
    too: what the bundle, the handout and a Classroom template repository all carry."""
    paths = sorted(p for package in SHIPPED_PACKAGES for p in package.rglob("*") if p.is_file()
                   and (p.suffix == ".py" or p.parent.name == TEMPLATES) and "__pycache__" not in p.parts)
    return {path.relative_to(KIT).as_posix(): path.read_bytes() for path in paths}


GITIGNORE = """# Python's and the kit's by-products: not part of the assignment.
__pycache__/
*.pyc
.venv/
venv/
.ipynb_checkpoints/
learning-curve.png
# what a live run of the agent writes (--save, --gif, --json, the sweep's --csv)
*.keras
*.gif
run.json
sweep.csv
"""


def write_zip(path: str, files: dict[str, bytes | str], executable: set[str] = frozenset()) -> None:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, content in sorted(files.items()):
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name in executable else 0o644) << 16
            archive.writestr(info, content)


def bundle(out: str, seed: int | None, budget: float, alongside: bool = False, leaderboard: bool = False) -> str:
    """Gradescope's layout: setup.sh and run_autograder at the top, the grader and its requirements; by default
    fitted to a new assignment's limits (grader.hosting.gradescope_defaults). ``leaderboard``: results.json fills
    Gradescope's leaderboard (grader.hosting.leaderboard; the assignment's leaderboard setting must be on)."""
    if seed is None:
        seed = grader_seed.new_secret()  # the instructor's secret: only inside the bundle
    files: dict[str, bytes | str] = {
        "setup.sh": SETUP_SH,
        "run_autograder": RUN_AUTOGRADER,
        "requirements.txt": (KIT / "requirements.txt").read_text(encoding="utf-8"),
        "config.json": json.dumps({"seed": seed, "budget": budget, "alongside": alongside,
                                   **({"leaderboard": True} if leaderboard else {})}, indent=2),
    }
    files.update(grader_files())
    write_zip(out, files, executable={"setup.sh", "run_autograder"})
    return "\n".join([f"Wrote {out} (seed {seed}, budget {budget:g} s): upload it as the assignment's autograder.",
                      *gradescope_defaults.advice(budget, alongside),
                      *(["Leaderboard: on (iterations to solve, evaluation mean); turn on the assignment's "
                         "leaderboard setting on Gradescope, where each student chooses a pseudonym."]
                        if leaderboard else [])])


STUDENT_README = KIT / "docs" / "student.md"
"""The students' README (the handout's README.md), a file of its own; its Classroom 50 section stands
between the two marker lines below and is shipped only in a Classroom handout."""
CLASSROOM_ONLY = ("<!-- Classroom 50 only -->", "<!-- end of Classroom 50 only -->")


def student_readme(on_classroom: bool = False) -> str:
    """docs/student.md as the students get it: its Classroom 50 section only in a Classroom 50 handout, and
    never the marker lines themselves."""
    text = STUDENT_README.read_text(encoding="utf-8")
    opening, closing = CLASSROOM_ONLY
    begin, end = text.index(opening), text.index(closing) + len(closing)
    section = text[begin + len(opening):end - len(closing)].strip("\n") + "\n\n"
    return text[:begin] + (section if on_classroom else "") + text[end:].lstrip("\n")


def handout_files(on_classroom: bool = False, budget: float = 600.0) -> dict[str, bytes | str]:
    """What students receive: the template, the grader, the demos, the requirements, their README (for a
    Classroom 50 template, with how Classroom 50 grades it, and never the workflow Classroom 50 writes); refused
    if anything names or contains the solution."""
    files: dict[str, bytes | str] = {
        "agent_template.py": (KIT / "agent_template.py").read_bytes(),
        "gym_basics.py": (KIT / "gym_basics.py").read_bytes(),
        "requirements.txt": (KIT / "requirements.txt").read_bytes(),
        "environment.yml": (KIT / "environment.yml").read_bytes(),
        "README.md": student_readme(on_classroom),
        ".gitignore": GITIGNORE,
    }
    files.update(grader_files())
    if on_classroom:
        classroom50.check_template(files)
    for name, content in files.items():
        text = content.decode("utf-8") if isinstance(content, bytes) else content
        if any(marker in text for marker in SOLUTION_MARKERS):
            raise RuntimeError(f"{name} names or contains the solution: it must not go to students")
    return files


def write_folder(folder: str, files: dict[str, bytes | str]) -> None:
    for name, content in files.items():
        path = Path(folder) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        else:
            path.write_bytes(content)


def handout(out: str, on_classroom: bool = False, budget: float = 600.0) -> str:
    """The students' kit as a .zip, or as a folder laid out as a repository (to push as Classroom's template)."""
    files = handout_files(on_classroom, budget)
    if out.endswith(".zip"):
        write_zip(out, files)
        return f"Wrote {out}: {len(files)} files for students (no solution, no tests, no benchmarks)."
    write_folder(out, files)
    lines = [f"Wrote {out}/: {len(files)} files for students (no solution, no tests, no benchmarks), laid out as a "
             "repository."]
    if on_classroom:
        lines.append(f"It is a Classroom 50 template (without {classroom50.RESERVED_WORKFLOW}, which Classroom 50 "
                     "writes). Push it, mark it as a template repository on GitHub, and make the autograder with "
                     "python -m grader classroom50 --classroom C --assignment SLUG --out YOUR-classroom50-REPO:")
    else:
        lines.append("To push it as a template repository:")
    lines.append(f"  cd {out} && git init -b main && git add . && git commit -m 'The CartPole kit' && "
                 "git remote add origin <the template repository's URL> && git push -u origin main")
    return "\n".join(lines)
