"""What the kit hands out: ``python -m grader bundle`` (Gradescope's autograder zip), ``python -m grader handout``
(the students' kit, as a .zip or as a repository folder) and ``python -m grader classroom`` (GitHub Classroom's
workflow, written into a template repository)."""

from __future__ import annotations

import argparse
import json
import os
import re
import secrets
import zipfile
from pathlib import Path

from grader import classroom

KIT = Path(__file__).resolve().parent.parent
COMMANDS = ("bundle", "handout", "classroom")
"""``python -m grader bundle ...``, ``python -m grader handout ...`` and ``python -m grader classroom ...``."""
GRADER = KIT / "grader"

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
exec python3 -m grader.gradescope
"""

_SOLUTION_MODULE = "agent" + "_solution"  # spelled in two parts so that this file does not match itself
SOLUTION_MARKERS = (_SOLUTION_MODULE, "elite_observations" + ".extend", "play_in" + "_lockstep(agent")


def grader_files() -> dict[str, bytes]:
    """The grader's source, by its path in the kit (grader/...): what the bundle, the handout and a Classroom
    template repository all carry."""
    paths = sorted(p for p in GRADER.rglob("*.py") if "__pycache__" not in p.parts)
    return {path.relative_to(KIT).as_posix(): path.read_bytes() for path in paths}


GITIGNORE = """# Python's and the kit's by-products: not part of the assignment.
__pycache__/
*.pyc
.venv/
venv/
.ipynb_checkpoints/
learning-curve.png
"""


def write_zip(path: str, files: dict[str, bytes | str], executable: set[str] = frozenset()) -> None:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, content in sorted(files.items()):
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name in executable else 0o644) << 16
            archive.writestr(info, content)


def bundle(out: str, seed: int | None, budget: float) -> str:
    """Gradescope's layout: setup.sh and run_autograder at the top, the grader and its requirements."""
    if seed is None:
        seed = secrets.randbits(128)  # the instructor's secret (128 bits: not to be guessed): only inside the bundle
    files: dict[str, bytes | str] = {
        "setup.sh": SETUP_SH,
        "run_autograder": RUN_AUTOGRADER,
        "requirements.txt": (KIT / "requirements.txt").read_text(encoding="utf-8"),
        "config.json": json.dumps({"seed": seed, "budget": budget}, indent=2),
    }
    files.update(grader_files())
    write_zip(out, files, executable={"setup.sh", "run_autograder"})
    return f"Wrote {out} (seed {seed}, budget {budget:g} s): upload it as the assignment's autograder."


def _section(markdown: str, heading: str) -> str:
    """One '## ' section of the kit's README, heading included."""
    match = re.search(rf"^## {re.escape(heading)}\n.*?(?=^## |\Z)", markdown, flags=re.M | re.S)
    if not match:
        raise ValueError(f"README.md has no section '## {heading}'")
    return match.group(0).rstrip() + "\n"


def student_readme(on_classroom: bool = False) -> str:
    readme = (KIT / "README.md").read_text(encoding="utf-8")
    return "\n".join([
        "# Implementing an intelligent agent: your CartPole kit\n",
        "Your task: fill in `agent_template.py` so that the agent learns CartPole-v0 by the cross-entropy",
        "method with a Keras network, reaching an average of 195 over 100 episodes. Work in the `.py`",
        "file, or in a Jupyter notebook if you prefer: the grader takes both.\n",
        "## Set up\n",
        "Python 3.10 to 3.13, in a fresh virtual environment or an Anaconda shell:\n",
        "```bash\npip install -r requirements.txt\npython agent_template.py\n```\n",
        "or with conda: `conda env create -f environment.yml`, then `conda activate cartpole-kit`.\n",
        "## Check your work, method by method\n",
        "```bash\npython -m grader                       # grades agent_template.py",
        "python -m grader --check get_samples   # one method",
        "python -m grader --quick               # everything but the long 'solved' check",
        "python -m grader --plot curve.png      # also draws the training the solved check saw",
        "python -m grader my_agent.ipynb        # a notebook\n```\n",
        "Work through the TODOs in order: `__init__`, `generate_model`, `get_action`, `get_samples`,",
        "`filter_episodes`, `train`. Each failing check says what was called, what was expected and",
        "what came back.\n",
        *([CLASSROOM_README] if on_classroom else []),
        _section(readme, "CartPole-v0, as the env itself says"),
        _section(readme, "The cross-entropy method"),
        _section(readme, "The contract"),
        _section(readme, "Old gym (the slides) versus gymnasium (this kit)"),
        "## The gym basics of the lectorial\n",
        "`python gym_basics.py random | loop | spaces | play` runs the lectorial's demos; "
        "`python gym_basics.py play pong` needs `pip install ale-py`.\n",
    ])


CLASSROOM_README = """## Your grade on GitHub

Every push runs the same grader on GitHub (the repository's **Actions** tab, workflow "Autograding
Tests"): one step per check, each earning its points when the check passes and none otherwise, so a
check with partial points here is worth nothing there until it passes. The step's log is the grader's
report; the picture of your training is the run's `learning-curve` artifact. Run `python -m grader`
here first: it is the same report, in seconds instead of a push. GitHub grades `agent_template.py`
only: if you work in a notebook, copy your finished agent into that file before you push. Do not edit
`.github/` or `grader/`: your lecturer sees the changes.
"""


def handout_files(on_classroom: bool = False, budget: float = 600.0) -> dict[str, bytes | str]:
    """What students receive: the template, the grader, the demos, the requirements, their README (and, for
    GitHub Classroom, its workflow); refused if anything names or contains the solution."""
    files: dict[str, bytes | str] = {
        "agent_template.py": (KIT / "agent_template.py").read_bytes(),
        "gym_basics.py": (KIT / "gym_basics.py").read_bytes(),
        "requirements.txt": (KIT / "requirements.txt").read_bytes(),
        "environment.yml": (KIT / "environment.yml").read_bytes(),
        "README.md": student_readme(on_classroom),
        ".gitignore": GITIGNORE,
    }
    if on_classroom:
        files[classroom.WORKFLOW] = classroom.workflow(budget)
    files.update(grader_files())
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
        lines.append(f"It includes {classroom.WORKFLOW}. Push it as the assignment's template repository:")
    else:
        lines.append("To push it as a template repository:")
    lines.append(f"  cd {out} && git init -b main && git add . && git commit -m 'The CartPole kit' && "
                 "git remote add origin <the template repository's URL> && git push -u origin main")
    if on_classroom:
        lines.append("and add the secret GRADER_SEED (128 random bits as a number: python -c 'import secrets; "
                     "print(secrets.randbits(128))') to the repository or the organisation.")
    return "\n".join(lines)


def classroom_into(folder: str, budget: float) -> list[str]:
    """The workflow into a template repository, and the grader and requirements.txt where it lacks them; what
    was done, one line each."""
    root = Path(folder)
    workflow_path = root / classroom.WORKFLOW
    replaced = workflow_path.exists()
    write_folder(folder, {classroom.WORKFLOW: classroom.workflow(budget)})
    done = [f"{'replaced' if replaced else 'wrote'} {classroom.WORKFLOW}: one step per check, solved with a budget "
            f"of {budget:g} s"]
    if (root / "grader").exists():
        done.append("kept the grader/ that is there (delete it and run this again for this kit's own)")
    else:
        write_folder(folder, grader_files())
        done.append("wrote grader/")
    if (root / "requirements.txt").exists():
        done.append("kept requirements.txt (the workflow installs it: it must name the kit's packages)")
    else:
        write_folder(folder, {"requirements.txt": (KIT / "requirements.txt").read_bytes()})
        done.append("wrote requirements.txt")
    if not (root / classroom.STUDENT_FILE).exists():
        done.append(f"note: there is no {classroom.STUDENT_FILE}, the file the workflow grades "
                    "(python -m grader handout --out DIR --classroom lays out the whole kit)")
    return done


def _budget(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("must be a positive number of seconds")
    return value


def main(argv: list[str], out, err) -> int:
    command = argv[0]
    parser = argparse.ArgumentParser(prog=f"python -m grader {command}", description={
        "bundle": "Gradescope's autograder zip: the grader, its requirements and a secret seed.",
        "handout": "The students' kit (no solution): a .zip, or a folder laid out as a repository.",
        "classroom": "GitHub Classroom's autograding workflow, written into a template repository (a folder)."}[command])
    parser.add_argument("--out", required=True, metavar={"bundle": "PATH.zip", "handout": "PATH.zip or DIR",
                                                          "classroom": "DIR"}[command])
    if command == "bundle":
        parser.add_argument("--seed", type=int, default=None,
                            help="the instructor's grading seed (default: $GRADER_SEED, else a new secret one)")
    if command == "handout":
        parser.add_argument("--classroom", action="store_true",
                            help="include GitHub Classroom's workflow (.github/workflows/classroom.yml)")
    parser.add_argument("--budget", type=_budget, default=600.0,
                        help="training seconds for the solved check (default: 600)")
    try:
        arguments = parser.parse_args(argv[1:])
    except SystemExit as exit_request:
        return int(exit_request.code or 0)
    zipped = arguments.out.endswith(".zip")
    problem = None
    if command == "bundle" and not zipped:
        problem = "--out must name a .zip file"
    elif command != "bundle" and not zipped and os.path.isfile(arguments.out):
        problem = f"--out {arguments.out} is a file: name a folder (or, for handout, a .zip)"
    elif command == "handout" and not zipped and os.path.isdir(arguments.out) and any(Path(arguments.out).iterdir()):
        problem = f"--out {arguments.out} is a folder that is not empty: name a new one, so that nothing is overwritten"
    elif command == "classroom" and zipped:
        problem = "--out names the template repository's folder, not a .zip"
    elif command == "classroom" or getattr(arguments, "classroom", False):
        problem = classroom.budget_refusal(arguments.budget)
    if problem:
        print(f"python -m grader {command}: error: {problem}", file=err)
        return 2
    if command == "bundle":
        seed = arguments.seed
        if seed is None and os.environ.get("GRADER_SEED", "").strip():
            seed = int(os.environ["GRADER_SEED"])
        print(bundle(arguments.out, seed, arguments.budget), file=out)
    elif command == "handout":
        print(handout(arguments.out, arguments.classroom, arguments.budget), file=out)
    else:
        for line in classroom_into(arguments.out, arguments.budget):
            print(line, file=out)
        print(f"Commit and push {arguments.out} as the assignment's template repository, and add the secret "
              "GRADER_SEED (128 random bits as a number: python -c 'import secrets; print(secrets.randbits(128))') "
              "to the repository or the organisation.", file=out)
    return 0
