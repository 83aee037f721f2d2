"""The kit's layout: what may import what, and the students' files standing alone."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

from tests.unit.test_architecture import the_kit

ROOT = Path(__file__).resolve().parents[2]
STANDALONE_ALLOWED = {"gymnasium", "keras", "numpy"}
"""Besides the standard library: what a student's file (and the lecture's Agent) may import."""


def test_no_import_cycles_in_the_kit_including_imports_inside_functions():
    """On the import walk test_architecture makes once (relative imports resolved, those inside functions too).
    The modules an import names count, not the packages above them: a package's module importing its sibling
    through the package is no cycle."""
    kit = the_kit()
    graph = {name: {target for statement in kit.imports[name] for target in statement.names if target in kit.files}
             - {name} for name in kit.files}
    state: dict[str, str] = {}

    def visit(name: str, trail: list[str]) -> None:
        state[name] = "open"
        for target in sorted(graph[name]):
            if state.get(target) == "open":
                pytest.fail("import cycle: " + " -> ".join(trail[trail.index(target):] + [target]))
            if target not in state:
                visit(target, trail + [target])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def top_level_imports(tree: ast.Module) -> set[str]:
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("name", ["agent_template.py", "agent_solution.py", "gym_basics.py"])
def test_what_students_run_imports_only_the_standard_library_gymnasium_keras_and_numpy(name):
    """So that the file runs in Colab or any notebook without the kit's folder (the solution's main() aside)."""
    tree = ast.parse((ROOT / name).read_text(encoding="utf-8"))
    foreign = top_level_imports(tree) - STANDALONE_ALLOWED - set(sys.stdlib_module_names) - {"__future__"}
    assert not foreign, f"{name} imports {sorted(foreign)}"
    agent = next((node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "Agent"), None)
    inner = [node for node in ast.walk(agent or tree) if isinstance(node, (ast.Import, ast.ImportFrom))
             and (agent is not None or node not in tree.body)]
    names = {(node.module or "") if isinstance(node, ast.ImportFrom) else node.names[0].name for node in inner}
    if name != "agent_solution.py":
        assert not any(n.split(".")[0] in ("grader", "teaching") for n in names), names


def test_nothing_a_student_runs_imports_the_grader_anywhere():
    for name in ["agent_template.py", "gym_basics.py"]:
        text = (ROOT / name).read_text(encoding="utf-8")
        assert not re.search(r"^\s*(from|import)\s+(grader|teaching)\b", text, re.M), name


def test_the_lecture_hands_only_its_main_to_the_tooling():
    tree = ast.parse((ROOT / "agent_solution.py").read_text(encoding="utf-8"))
    main = next(node for node in tree.body if isinstance(node, ast.FunctionDef) and node.name == "main")
    tooling = [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
               and node.module.split(".")[0] in ("grader", "teaching")]
    assert tooling and all(node in ast.walk(main) for node in tooling)


def env_id_of(path: Path) -> str:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return next(node.value.value for node in tree.body if isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "ENV_ID" for t in node.targets))


def test_the_env_id_is_the_same_in_every_file_that_names_it():
    ids = {name: env_id_of(ROOT / name) for name in
           ["agent_template.py", "agent_solution.py", "gym_basics.py", "kitcore/envs.py"]}
    assert set(ids.values()) == {"CartPole-v0"}, ids


def test_the_readme_map_names_every_top_level_folder_and_file():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    map_section = readme.split("\n## Where things live\n", 1)[1].split("\n## ", 1)[0]
    tracked = ["agent_template.py", "agent_solution.py", "gym_basics.py", "grader/", "teaching/", "kitcore/",
               "tests/", "benchmarks/", "docs/", "requirements.txt", "environment.yml", ".ci/run"]
    for name in tracked:
        assert f"`{name}" in map_section, name
    for path in ROOT.iterdir():
        if path.is_dir() and not path.name.startswith((".", "_")) and path.name not in ("venv",):
            assert f"`{path.name}/" in map_section, f"README's map lacks {path.name}/"
    for path in sorted((ROOT / "docs").glob("*.md")):
        assert f"(docs/{path.name})" in map_section, f"README's map does not link docs/{path.name}"
