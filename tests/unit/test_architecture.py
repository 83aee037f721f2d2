"""What may import what: the kit's rooms and the directions between them, checked by walking every import.

The rules are the table ``NEVER`` (who never imports what, and why) and
``ONLY`` (a handed-out file that imports nothing but these). Every ``import``
of every ``.py`` file under ``grader/``, ``teaching/``, ``kitcore/`` and
``benchmarks/``, and of ``agent_*.py`` and ``gym_basics.py``, is read with
``ast``, those inside functions too (a lazy import is still a dependency).
A rule on the kit's own modules holds through the chain as well: the process
layer may not import ``grader.check`` if ``grader.check`` imports the
registry. What the walk cannot see: a module named by a string at run time
(``importlib.import_module(key)``), as the worker resolves the operations the
parent hands it: that is the parent's choice, passed as data.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import sys
from collections import deque
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

ANYONE = ("*",)
VERDICT = ("grader.check", "grader.checks", "grader.engine", "grader.registry", "grader.report", "grader.cli",
           "grader.plots")
"""What decides and shows a student's verdict."""

NEVER = [
    # who                  never imports                                  because
    (("kitcore",),         ("grader", "teaching", "agent_solution", "agent_template", "benchmarks", "tests"),
                                                                          "kitcore is the neutral core: the grader "
                                                                          "and the lecture's tooling both import it, "
                                                                          "and it imports nothing of the kit"),
    (("teaching",),        ("grader",),                                   "the lecture's tooling shares only kitcore "
                                                                          "with the grader"),
    (("grader",),          ("teaching",),                                 "the grader shares only kitcore with the "
                                                                          "lecture's tooling"),
    (ANYONE,               ("gym_basics",),                               "gym_basics.py is a handout that stands "
                                                                          "alone: the kit keeps its own copies"),
    (("grader.sandbox",),  (*VERDICT, "grader.hosting", "grader.evidence"),
                                                                          "the sandbox runs what it is handed: it "
                                                                          "knows no list of checks, no report and no "
                                                                          "platform"),
    (("grader.evidence",), ("grader.checks", "grader.hosting", "grader.engine", "grader.cli", "grader.report"),
                                                                          "the evidence reads what the checks "
                                                                          "recorded; what is done with it is theirs "
                                                                          "and the report's"),
    (("grader.checks",),   ("grader.report", "grader.hosting", "grader.cli", "grader.engine", "grader.plots"),
                                                                          "a check says what it found, by id; how "
                                                                          "that is run and shown is not its business"),
    (("grader.check", "grader.checks", "grader.engine", "grader.registry", "grader.messages", "grader.report",
      "grader.plots", "grader.seed", "grader.notebook"),
                           ("grader.hosting",),                           "the platforms drive the grader from "
                                                                          "outside: only the command line knows them"),
    (ANYONE,               ("matplotlib.pyplot",),                        "pyplot's global state is not thread-safe: "
                                                                          "kitcore.plots draws a Figure of its own"),
]
"""Who never imports what: a name stands for the module and everything under it; ``*`` for every module walked."""

ONLY = [
    # who                  imports nothing but (and the standard library)  because
    ("agent_template",     ("gymnasium", "keras", "numpy"),                 "the student's file is handed out and "
                                                                            "runs alone, in Colab too"),
]
"""A module that imports only these top-level packages and the standard library (anywhere in the file)."""


@dataclasses.dataclass(frozen=True)
class Import:
    line: int
    names: tuple[str, ...]
    """What the statement imports, fully qualified: ``from a.b import c`` is ``a.b`` and ``a.b.c``."""


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def walked_files(root: Path) -> list[Path]:
    """Every file the rules are about."""
    paths = [path for folder in ("grader", "teaching", "kitcore", "benchmarks") for path in (root / folder).rglob("*.py")]
    paths += [*root.glob("agent_*.py"), root / "gym_basics.py"]
    return sorted(path for path in paths if path.is_file() and "__pycache__" not in path.parts)


def imports_of(path: Path, name: str) -> list[Import]:
    """Every import statement in the file, at any depth, with relative imports resolved."""
    found = []
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.append(Import(node.lineno, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)] if package else []
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            found.append(Import(node.lineno, (base, *(f"{base}.{alias.name}" for alias in node.names))))
    return sorted(found, key=lambda statement: statement.line)


def covers(pattern: str, name: str) -> bool:
    return pattern == "*" or name == pattern or name.startswith(pattern + ".")


def with_parents(name: str) -> list[str]:
    """Importing ``a.b.c`` runs ``a`` and ``a.b`` first."""
    parts = name.split(".")
    return [".".join(parts[:end]) for end in range(1, len(parts) + 1)]


@dataclasses.dataclass
class Kit:
    root: Path
    files: dict[str, Path]
    imports: dict[str, list[Import]]

    @classmethod
    def walk(cls, root: Path = ROOT) -> "Kit":
        files = {module_name(path, root): path for path in walked_files(root)}
        return cls(root, files, {name: imports_of(path, name) for name, path in files.items()})

    def where(self, module: str, statement: Import) -> str:
        return f"{self.files[module].relative_to(self.root)}:{statement.line}"

    def kit_targets(self, statement: Import) -> set[str]:
        """The kit's modules that an import statement runs (the packages above them included)."""
        return {parent for name in statement.names for parent in with_parents(name) if parent in self.files}

    def chain(self, start: str, forbidden: tuple[str, ...]) -> list[str] | None:
        """The shortest chain of kit imports from ``start`` to a module that imports a forbidden name, ending
        with that name; None when there is none."""
        trail = {start: [start]}
        queue = deque([start])
        while queue:
            module = queue.popleft()
            for statement in self.imports[module]:
                hit = next((name for name in statement.names if any(covers(f, name) for f in forbidden)), None)
                if hit is not None:
                    return trail[module] + [hit]
                for target in sorted(self.kit_targets(statement) - set(trail)):
                    trail[target] = trail[module] + [target]
                    queue.append(target)
        return None


def violations(kit: Kit) -> list[str]:
    """One line per forbidden import: ``file:line: imports X: rule``."""
    found = []
    for importers, forbidden, because in NEVER:
        rule = f"{' / '.join(importers)} never imports {', '.join(forbidden)} ({because})"
        for module in sorted(kit.files):
            if not any(covers(pattern, module) for pattern in importers):
                continue
            for statement in kit.imports[module]:
                direct = [name for name in statement.names if any(covers(f, name) for f in forbidden)]
                if direct:
                    shown = max((name for name in direct if name in kit.files), key=len, default=direct[0])
                    found.append(f"{kit.where(module, statement)}: imports {shown}: {rule}")
                    continue
                for target in sorted(kit.kit_targets(statement)):
                    chain = kit.chain(target, forbidden)
                    # A chain whose last module is under the same rule is reported there, at its own line.
                    if chain and not any(covers(pattern, chain[-2]) for pattern in importers):
                        found.append(f"{kit.where(module, statement)}: imports {' -> '.join(chain)}: {rule}")
                        break
    standard = set(sys.stdlib_module_names) | {"__future__"}
    for module, allowed, because in ONLY:
        rule = f"{module} imports only {', '.join(allowed)} and the standard library ({because})"
        for statement in kit.imports.get(module, []):
            foreign = sorted({name.split(".")[0] for name in statement.names if name} - standard - set(allowed))
            if foreign:
                found.append(f"{kit.where(module, statement)}: imports {', '.join(foreign)}: {rule}")
    return found


@functools.cache
def the_kit() -> Kit:
    """The kit as it is, read once for the tests below."""
    return Kit.walk()


def test_every_import_goes_in_an_allowed_direction():
    found = violations(the_kit())
    if found:
        pytest.fail("forbidden imports:\n" + "\n".join(found), pytrace=False)


def test_every_module_a_rule_names_exists():
    """A rule about a module that was renamed or removed would pass for ever without checking anything."""
    kit = the_kit()
    named = {name for importers, forbidden, _because in NEVER for name in importers + forbidden}
    named |= {module for module, _allowed, _because in ONLY}
    kit_tops = {module.split(".")[0] for module in kit.files}
    missing = [name for name in sorted(named) if name.split(".")[0] in kit_tops
               and not any(covers(name, module) for module in kit.files)]
    assert not missing, f"the rules name modules that are not there: {missing}"
    assert {"grader", "teaching", "kitcore", "gym_basics", "agent_template"} <= kit_tops


def write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_the_walk_catches_a_forbidden_import_inside_a_function_and_through_a_chain(tmp_path):
    write(tmp_path, {
        "kitcore/__init__.py": "", "grader/__init__.py": "", "teaching/__init__.py": "",
        "grader/checks/__init__.py": "", "grader/sandbox/__init__.py": "", "grader/hosting/__init__.py": "",
        "grader/evidence/__init__.py": "",
        "kitcore/plots.py": "def draw():\n    from grader import report\n    from grader.report import lines\n",
        "grader/report.py": "", "grader/registry.py": "", "grader/hosting/batch.py": "",
        "grader/check.py": "import grader.registry\n",
        "grader/sandbox/runner.py": "from grader.seed import thing\n",
        "grader/seed.py": "from grader.check import thing\n",
        "grader/evidence/lineage.py": "def later():\n    from grader.hosting import batch\n",
        "grader/checks/solved.py": "from .. import report\n",
        "teaching/run.py": "import gym_basics\nfrom matplotlib import pyplot\n",
        "gym_basics.py": "", "agent_template.py": "import os\nimport numpy\n\ndef f():\n    import grader.check\n",
    })
    found = "\n".join(violations(Kit.walk(tmp_path)))
    assert "kitcore/plots.py:2: imports grader.report: kitcore never imports grader" in found
    assert "kitcore/plots.py:3: imports grader.report: kitcore never imports grader" in found  # the module, not .lines
    assert "grader/sandbox/runner.py:1: imports grader.seed -> grader.check: grader.sandbox" in found
    assert "grader/evidence/lineage.py:2: imports grader.hosting.batch: grader.evidence never imports" in found
    assert "grader/checks/solved.py:1: imports grader.report: grader.checks never imports" in found
    assert "teaching/run.py:1: imports gym_basics: * never imports gym_basics" in found
    assert "teaching/run.py:2: imports matplotlib.pyplot" in found
    assert "agent_template.py:5: imports grader: agent_template imports only gymnasium" in found
    assert "agent_template.py:2" not in found  # numpy is allowed


def function_source(path: Path, name: str) -> str:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return ast.dump(next(node for node in tree.body if isinstance(node, ast.FunctionDef) and node.name == name))


def test_the_handouts_copies_of_the_kits_helpers_are_the_same_text():
    """gym_basics.py stands alone, so it keeps copies of the GIF writer and the display probe: they must not drift."""
    for name, original in [("save_gif", "kitcore/frames.py"), ("display_available", "kitcore/display.py")]:
        assert function_source(ROOT / "gym_basics.py", name) == function_source(ROOT / original, name), name
