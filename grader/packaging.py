"""``python -m grader bundle`` (Gradescope's autograder zip) and ``python -m grader handout`` (the students' kit)."""

from __future__ import annotations

import argparse
import json
import os
import re
import secrets
import zipfile
from pathlib import Path

KIT = Path(__file__).resolve().parent.parent
COMMANDS = ("bundle", "handout")
"""``python -m grader bundle ...`` and ``python -m grader handout ...``."""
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


def grader_files() -> list[Path]:
    return sorted(p for p in GRADER.rglob("*.py") if "__pycache__" not in p.parts)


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
        seed = secrets.randbelow(2**31)  # the instructor's secret: it lives only inside the bundle
    files: dict[str, bytes | str] = {
        "setup.sh": SETUP_SH,
        "run_autograder": RUN_AUTOGRADER,
        "requirements.txt": (KIT / "requirements.txt").read_text(encoding="utf-8"),
        "config.json": json.dumps({"seed": seed, "budget": budget}, indent=2),
    }
    for path in grader_files():
        files[path.relative_to(KIT).as_posix()] = path.read_bytes()
    write_zip(out, files, executable={"setup.sh", "run_autograder"})
    return f"Wrote {out} (seed {seed}, budget {budget:g} s): upload it as the assignment's autograder."


def _section(markdown: str, heading: str) -> str:
    """One '## ' section of the kit's README, heading included."""
    match = re.search(rf"^## {re.escape(heading)}\n.*?(?=^## |\Z)", markdown, flags=re.M | re.S)
    if not match:
        raise ValueError(f"README.md has no section '## {heading}'")
    return match.group(0).rstrip() + "\n"


def student_readme() -> str:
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
        "python -m grader my_agent.ipynb        # a notebook\n```\n",
        "Work through the TODOs in order: `__init__`, `generate_model`, `get_action`, `get_samples`,",
        "`filter_episodes`, `train`. Each failing check says what was called, what was expected and",
        "what came back.\n",
        _section(readme, "CartPole-v0, as the env itself says"),
        _section(readme, "The cross-entropy method"),
        _section(readme, "The contract"),
        _section(readme, "Old gym (the slides) versus gymnasium (this kit)"),
        "## The gym basics of the lectorial\n",
        "`python gym_basics.py random | loop | spaces | play` runs the lectorial's demos; "
        "`python gym_basics.py play pong` needs `pip install ale-py`.\n",
    ])


def handout(out: str) -> str:
    """What students receive: the template, the grader, the demos, the requirements, their README."""
    files: dict[str, bytes | str] = {
        "agent_template.py": (KIT / "agent_template.py").read_bytes(),
        "gym_basics.py": (KIT / "gym_basics.py").read_bytes(),
        "requirements.txt": (KIT / "requirements.txt").read_bytes(),
        "environment.yml": (KIT / "environment.yml").read_bytes(),
        "README.md": student_readme(),
    }
    for path in grader_files():
        files[path.relative_to(KIT).as_posix()] = path.read_bytes()
    for name, content in files.items():
        text = content.decode("utf-8") if isinstance(content, bytes) else content
        if any(marker in text for marker in SOLUTION_MARKERS):
            raise RuntimeError(f"{name} names or contains the solution: it must not go to students")
    write_zip(out, files)
    return f"Wrote {out}: {len(files)} files for students (no solution, no tests, no benchmarks)."


def main(argv: list[str], out, err) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m grader {argv[0]}")
    parser.add_argument("--out", required=True, metavar="PATH.zip")
    if argv[0] == "bundle":
        parser.add_argument("--seed", type=int, default=None,
                            help="the instructor's grading seed (default: $GRADER_SEED, else a new secret one)")
        parser.add_argument("--budget", type=float, default=600.0, help="training seconds for the solved check")
    try:
        arguments = parser.parse_args(argv[1:])
    except SystemExit as exit_request:
        return int(exit_request.code or 0)
    if not arguments.out.endswith(".zip"):
        print(f"python -m grader {argv[0]}: error: --out must name a .zip file", file=err)
        return 2
    if argv[0] == "bundle":
        seed = arguments.seed
        if seed is None and os.environ.get("GRADER_SEED", "").strip():
            seed = int(os.environ["GRADER_SEED"])
        print(bundle(arguments.out, seed, arguments.budget), file=out)
    else:
        print(handout(arguments.out), file=out)
    return 0
