"""The documents against the code: every flag of every command is listed where the command is described, no
document names a flag that does not exist, the README's table of checks is the registry's, links lead
somewhere, and the students' README is docs/student.md.

No TensorFlow: the parsers of modules that import it (the sweep, the template, the benchmarks) are read from
their source, every ``add_argument`` call; the others are built, as argparse builds them.
"""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import pytest

import gym_basics
from grader import cli, registry
from grader.hosting import packaging
from teaching import settings

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]
README_LIMIT = 250
"""Lines: a README each reader can finish."""
FOREIGN_FLAGS = {
    "--no-cache-dir": "pip's, in the fresh install the Classroom 50 benchmark times",
    "--dry-run": "pip's, in platforms.md's check of the wheels for a Python",
    "--only-binary": "pip's, likewise",
    "--python-version": "pip's, likewise",
    "--noprofile": "bash's, as Actions runs a step",
    "--norc": "bash's, likewise",
    "--runtime": "gh teacher's, in the assignment's command",
    "--dist": "pytest-xdist's, in the test command (each file on one worker)",
}
"""Flags the documents quote from other programs."""
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
HELP = {"-h", "--help"}
"""Every command has them; the documents may name them."""


class Built(Exception):
    """Raised in place of parsing, carrying the parser that was about to parse."""


def parser_built_by(function, monkeypatch) -> argparse.ArgumentParser:
    """The parser that ``function([])`` builds and parses with, for a module that builds its parser inline."""
    def stop(parser, *args, **kwargs):
        raise Built(parser)

    with monkeypatch.context() as patch:
        patch.setattr(argparse.ArgumentParser, "parse_known_args", stop)
        with pytest.raises(Built) as built:
            function([])
    return built.value.args[0]


def lecture_agent_stand_in() -> type:
    """A class holding the lecture Agent's settings (its annotated class attributes that hold a number), read
    from agent_solution.py's source: importing the lecture imports Keras."""
    tree = ast.parse((ROOT / "agent_solution.py").read_text(encoding="utf-8"))
    agent = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "Agent")
    values = {node.target.id: node.value.value for node in agent.body
              if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
              and isinstance(node.value, ast.Constant) and type(node.value.value) in (int, float)}
    return type("Agent", (), {"__annotations__": {name: type(value) for name, value in values.items()}, **values})


def options_of(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string of the parser and of its sub-commands, and every choice of a positional
    argument (gym_basics' games), but not --help."""
    found = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_parser in action.choices.values():
                found |= options_of(sub_parser)
        elif action.help is not argparse.SUPPRESS:
            found.update(action.option_strings)
            if not action.option_strings and action.choices:
                found.update(action.choices)
    return found - HELP


def options_in_source(path: Path) -> set[str]:
    """The option strings of every ``add_argument`` call in a file (for files that import TensorFlow)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "add_argument"):
            continue
        hidden = any(keyword.arg == "help" and isinstance(keyword.value, ast.Attribute)
                     and keyword.value.attr == "SUPPRESS" for keyword in node.keywords)
        if not hidden:
            found.update(arg.value for arg in node.args
                         if isinstance(arg, ast.Constant) and str(arg.value).startswith("-"))
    return found - HELP


def section(path: Path, heading: str) -> str:
    """A '## ' section of a Markdown file, its '### ' subsections included."""
    text = path.read_text(encoding="utf-8")
    match = re.search(rf"^## {re.escape(heading)}\n.*?(?=^## |\Z)", text, flags=re.M | re.S)
    assert match, f"{path.name} has no section '## {heading}'"
    return match.group(0)


def kit_commands(monkeypatch) -> dict[str, tuple[set[str], list[tuple[Path, str]]]]:
    """Each command: its options, and the sections that describe it (which must name every one)."""
    readme = ROOT / "README.md"
    student, lecturer, staff = "For the student", "For the lecturer in class", "For course staff grading"
    return {
        "python -m grader": (options_of(cli.build_parser()), [(readme, student), (readme, staff)]),
        **{f"python -m grader {name}": (options_of(build()), [(readme, staff)]) for name, build in cli.COMMANDS.items()},
        "python agent_template.py": (options_in_source(ROOT / "agent_template.py"), [(readme, student)]),
        "python agent_solution.py": (options_of(parser_built_by(
            lambda argv: settings.parse_settings(lecture_agent_stand_in(), argv), monkeypatch)), [(readme, lecturer)]),
        "python agent_solution.py sweep": (options_in_source(ROOT / "teaching" / "sweep.py"), [(readme, lecturer)]),
        "python gym_basics.py": (options_of(gym_basics.build_parser()), [(readme, lecturer)]),
    }


def benchmark_commands() -> dict[str, tuple[set[str], list[tuple[Path, str]]]]:
    """Each benchmark script: its options, and its section of benchmarks/README.md."""
    readme = ROOT / "benchmarks" / "README.md"
    headings = re.findall(r"^## (.*)$", readme.read_text(encoding="utf-8"), re.M)
    commands = {}
    for script in sorted((ROOT / "benchmarks").glob("*.py")):
        options = options_in_source(script)
        if options:
            heading = next((h for h in headings if f"`benchmarks/{script.name}`" in h), None)
            assert heading, f"benchmarks/README.md has no section for {script.name}"
            commands[f"python benchmarks/{script.name}"] = (options, [(readme, heading)])
    return commands


def test_every_flag_of_every_command_is_listed_where_the_command_is_described(monkeypatch):
    missing = {}
    for command, (options, places) in {**kit_commands(monkeypatch), **benchmark_commands()}.items():
        described = "".join(section(path, heading) for path, heading in places)
        lacking = sorted(option for option in options if f"`{option}" not in described and f" {option}" not in described)
        if lacking:
            missing[command] = lacking
    assert not missing, f"list these flags where their command is described: {missing}"


def test_every_flag_the_documents_name_exists(monkeypatch):
    known = set(FOREIGN_FLAGS) | HELP
    for options, _places in [*kit_commands(monkeypatch).values(), *benchmark_commands().values()]:
        known |= options
    unknown = {path.relative_to(ROOT).as_posix(): sorted(set(FLAG.findall(path.read_text(encoding="utf-8"))) - known)
               for path in DOCUMENTS}
    assert not {path: flags for path, flags in unknown.items() if flags}, "no command has these flags"


def test_the_readmes_table_of_checks_is_the_registrys():
    readme = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    start = readme.index("| id | points | what it proves |")
    end = next(i for i in range(start, len(readme) + 1) if i == len(readme) or not readme[i].startswith("|"))
    assert "\n".join(readme[start:end]) == cli.list_checks(markdown=True), (
        "paste the output of python -m grader --list --markdown over the README's table")


def test_the_detailed_table_of_checks_follows_the_registry():
    text = section(ROOT / "docs" / "grader.md", "What each check proves")
    rows = re.findall(r"^\| `(\w+)` \| (\d+) \|", text, re.M)
    assert [(check_id, float(points)) for check_id, points in rows] == [
        (check.id, float(check.points)) for check in registry.CHECKS], "update docs/grader.md's table of checks"


def slug(heading: str) -> str:
    """GitHub's anchor for a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_relative_link_leads_to_a_file_and_heading_that_exist():
    broken = []
    for path in DOCUMENTS:
        for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text(encoding="utf-8")):
            if re.match(r"\w+://", target):
                continue
            file_part, _, anchor = target.partition("#")
            linked = (path.parent / file_part).resolve() if file_part else path
            if not linked.exists():
                broken.append(f"{path.name}: {target}")
            elif anchor and linked.suffix == ".md":
                headings = re.findall(r"^#+ (.*)$", linked.read_text(encoding="utf-8"), re.M)
                if anchor not in {slug(heading) for heading in headings}:
                    broken.append(f"{path.name}: {target}")
    assert not broken


def test_the_readme_is_short_and_keeps_the_test_command_ci_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= README_LIMIT
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    command = re.search(r"^(python -m pytest.*)$", ci, re.M).group(1)
    assert re.search(rf"^{re.escape(command)} +# the full suite", readme, re.M)  # the README's, word for word


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda path: path.relative_to(ROOT).as_posix())
def test_no_document_points_at_history_its_reader_cannot_see(path):
    text = path.read_text(encoding="utf-8")
    for pattern in (r"\bissues? \d+", r"\buntil 20\d\d", r"\.\./shared/", r"FACTS\.md"):
        assert not re.search(pattern, text, re.I), f"{path.name}: {re.search(pattern, text, re.I).group(0)}"


def test_the_students_readme_is_docs_student_md_with_its_classroom_section_only_on_classroom():
    plain, on_classroom = packaging.student_readme(), packaging.student_readme(on_classroom=True)
    source = packaging.STUDENT_README.read_text(encoding="utf-8")
    for readme in (plain, on_classroom):
        assert not any(marker in readme for marker in packaging.CLASSROOM_ONLY)
        assert "## The contract" in readme and "python -m grader" in readme and "notebook" in readme
        assert "## Old gym (the slides) versus gymnasium (this kit)" in readme  # the grader's gym hint names it
        assert not any(marker in readme for marker in packaging.SOLUTION_MARKERS)
        assert "\n\n\n" not in readme
    assert "## Your grade on Classroom 50" in on_classroom and "## Your grade on Classroom 50" not in plain
    assert on_classroom.index("## Your grade on Classroom 50") < on_classroom.index("## CartPole-v0, as the env itself says")
    shown = [line for line in source.splitlines() if line not in packaging.CLASSROOM_ONLY]
    assert on_classroom.splitlines() == shown


# The map of the grader: docs/grader.md's "How the grader is built".

def map_rows(text: str) -> list[str]:
    """The first cells of the map's table, each a backticked path."""
    section = text.split("## How the grader is built", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `([^`]+)` \|", section, flags=re.M)


def grader_rooms(root: Path = ROOT) -> set[str]:
    """Every module of the grader (``__init__.py`` aside) and every package, as the map names them."""
    modules = {path.relative_to(root).as_posix() for path in (root / "grader").rglob("*.py")
               if path.name != "__init__.py" and "__pycache__" not in path.parts}
    packages = {path.parent.relative_to(root).as_posix() + "/" for path in (root / "grader").rglob("__init__.py")
                if path.parent != root / "grader"}
    return modules | packages


def test_the_map_of_the_grader_lists_every_module_once_and_nothing_that_is_gone():
    rows = map_rows((ROOT / "docs" / "grader.md").read_text(encoding="utf-8"))
    assert len(rows) == len(set(rows)), "a module listed twice"
    missing, gone = sorted(grader_rooms() - set(rows)), sorted(set(rows) - grader_rooms())
    assert not missing, f"docs/grader.md's map does not list {missing}"
    assert not gone, f"docs/grader.md's map lists what is not there: {gone}"


def test_the_maps_check_sees_a_new_module(tmp_path):
    (tmp_path / "grader" / "sandbox").mkdir(parents=True)
    for name in ("grader/__init__.py", "grader/cli.py", "grader/sandbox/__init__.py", "grader/sandbox/new.py"):
        (tmp_path / name).write_text("", encoding="utf-8")
    assert grader_rooms(tmp_path) == {"grader/cli.py", "grader/sandbox/", "grader/sandbox/new.py"}
    table = "## How the grader is built\n\n| module | what |\n|---|---|\n| `grader/cli.py` | the command line |\n"
    assert map_rows(table + "\n## Next\n| `grader/x.py` | elsewhere |\n") == ["grader/cli.py"]


def test_the_local_dry_run_of_the_actions_workflow_runs_its_steps_as_the_runner_would(tmp_path, monkeypatch):
    import subprocess
    import types

    from grader.hosting import actions

    text = (ROOT / "docs" / "platforms.md").read_text(encoding="utf-8")
    script = re.search(r"python - <<'EOF'\n(.*?)\nEOF\n", text, re.S).group(1)
    (tmp_path / ".github" / "workflows").mkdir(parents=True)
    (tmp_path / ".github" / "workflows" / "grade.yml").write_text(actions.workflow(), encoding="utf-8")
    ran = []
    fake = types.SimpleNamespace(run=lambda command: ran.append(command) or types.SimpleNamespace(returncode=0))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(__import__("sys").modules, "subprocess", fake)
    try:
        exec(compile(script, "platforms.md", "exec"), {})
    finally:
        monkeypatch.setitem(__import__("sys").modules, "subprocess", subprocess)
    shells = [command[0] for command in ran]
    assert shells == ["bash", "bash", "python"]  # the install, the grade, the summary
    assert "pip install -r requirements.txt" in ran[0][-1] and "python -m grader --seed" in ran[1][-1]
    assert "GITHUB_STEP_SUMMARY" in ran[2][-1]


def test_the_gradescope_dry_run_uses_the_bundles_own_names():
    text = (ROOT / "docs" / "grading.md").read_text(encoding="utf-8")
    block = text[text.index("### A dry run on your own machine"):]
    assert "GRADESCOPE_ROOT" in packaging.RUN_AUTOGRADER and "GRADESCOPE_ROOT=$PWD/dry-run bash dry-run/source/run_autograder" in block
    assert "dry-run/results/results.json" in block  # where gradescope.run writes: ROOT/results/results.json


def documented_commands(prefix: tuple[str, ...]) -> list[tuple[str, list[str]]]:
    """Every command line of the documents' ```bash blocks and inline code that starts with ``prefix``
    (continuation lines joined, comments dropped), as (where, its arguments after the prefix); lines with shell
    variables or placeholders (``$seed``, ``<id>``) are left out, their values being the reader's."""
    import shlex

    found = []
    for path in DOCUMENTS:
        text = path.read_text(encoding="utf-8")
        spans = re.findall(r"(?<!`)`([^`\n]+)`(?!`)", re.sub(r"```.*?```", "", text, flags=re.S))
        blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
        for block in [*blocks, *(span for span in spans if re.search(r"\s-", span.replace("python -m ", "")))]:  # inline: with an option
            for line in block.replace("\\\n", " ").splitlines():
                if "$" in line or "<" in line:
                    continue
                for command in line.split("&&"):
                    try:
                        words = shlex.split(command, comments=True)
                    except ValueError:  # a quotation the line does not close: prose, not a command
                        continue
                    if any(re.fullmatch(r"[A-Z][A-Z0-9_.]*|\[.*", word) for word in words):
                        continue  # a placeholder (PATH, SLUG, N, [flags]): the reader's own value
                    if tuple(words[:len(prefix)]) == prefix:
                        found.append((f"{path.name}: {command.strip()}", words[len(prefix):]))
    return found


def test_every_grader_command_the_documents_show_is_one_the_grader_accepts(monkeypatch):
    monkeypatch.setattr(cli, "submission_path", lambda text: text)  # the documents' paths are the reader's files
    commands = documented_commands(("python", "-m", "grader"))
    assert len(commands) >= 15
    refused = []
    for where, arguments in commands:
        command = arguments[0] if arguments and arguments[0] in cli.COMMANDS else None
        parser = cli.COMMANDS[command]() if command else cli.build_parser()
        try:
            parser.parse_args(arguments[1:] if command else arguments)
        except SystemExit as stopped:
            if stopped.code != 0:
                refused.append(where)
    assert refused == [], "refused by the grader's command line"


def test_every_lecture_command_the_documents_show_is_one_the_lecture_accepts(tmp_path, monkeypatch):
    commands = [(where, arguments) for where, arguments in documented_commands(("python", "agent_solution.py"))
                if arguments[:1] != ["sweep"]]
    assert len(commands) >= 3
    monkeypatch.chdir(tmp_path)  # the model files the commands load: a run before saved them here
    for where, arguments in commands:
        for word in arguments:
            if word.endswith(".keras"):
                (tmp_path / word).write_bytes(b"")
        try:
            settings.parse_settings(lecture_agent_stand_in(), arguments)
        except SystemExit as stopped:
            assert stopped.code == 0, f"{where}: refused by the lecture's command line"
