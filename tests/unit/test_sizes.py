"""Small pieces: in grader/, teaching/ and kitcore/, no function over 50 lines of code, no class over 150 and no
module over 500 lines.

A line of code is a line that is not blank, not a comment and not part of a docstring: a function that explains
itself at length is not long for it. A module counts every line, as ``wc -l`` does.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = ("grader", "teaching", "kitcore")
FUNCTION_LINES, CLASS_LINES, MODULE_LINES = 50, 150, 500


def docstring_lines(tree: ast.AST) -> set[int]:
    """The line numbers of every docstring in the tree (module, class and function docstrings)."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(
                    first.value.value, str):
                lines.update(range(first.lineno, first.end_lineno + 1))
    return lines


def code_lines(source_lines: list[str], node: ast.AST, docstrings: set[int]) -> int:
    start = min([node.lineno, *(decorator.lineno for decorator in getattr(node, "decorator_list", []))])
    return sum(1 for number in range(start, node.end_lineno + 1)
               if number not in docstrings and source_lines[number - 1].strip()
               and not source_lines[number - 1].strip().startswith("#"))


def too_large(path: Path, root: Path) -> list[str]:
    """One line per piece over its limit: ``file:line name: N lines of code (at most M)``."""
    text = path.read_text(encoding="utf-8")
    source_lines = text.splitlines()
    shown = path.relative_to(root).as_posix()
    found = []
    if len(source_lines) > MODULE_LINES:
        found.append(f"{shown}: {len(source_lines)} lines (a module has at most {MODULE_LINES})")
    tree = ast.parse(text)
    docstrings = docstring_lines(tree)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            limit, kind = FUNCTION_LINES, "function"
        elif isinstance(node, ast.ClassDef):
            limit, kind = CLASS_LINES, "class"
        else:
            continue
        count = code_lines(source_lines, node, docstrings)
        if count > limit:
            found.append(f"{shown}:{node.lineno} {kind} {node.name}: {count} lines of code (at most {limit})")
    return found


def kit_files(root: Path = ROOT) -> list[Path]:
    return sorted(path for folder in FOLDERS for path in (root / folder).rglob("*.py")
                  if "__pycache__" not in path.parts)


def test_no_function_class_or_module_of_the_kit_is_over_its_size():
    found = [line for path in kit_files() for line in too_large(path, ROOT)]
    if found:
        pytest.fail("too large, split by what it does:\n" + "\n".join(found), pytrace=False)


def test_the_count_leaves_out_docstrings_comments_and_blank_lines_and_counts_the_rest(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(FUNCTION_LINES - 1))
    explained = f'def f():\n    """A docstring\n\n    of four lines."""\n    # a comment\n\n{body}\n'
    (tmp_path / "fits.py").write_text(explained, encoding="utf-8")
    assert too_large(tmp_path / "fits.py", tmp_path) == []  # the def line and 49 statements: 50
    (tmp_path / "over.py").write_text(explained + "    return x0\n", encoding="utf-8")
    assert too_large(tmp_path / "over.py", tmp_path) == [
        f"over.py:1 function f: {FUNCTION_LINES + 1} lines of code (at most {FUNCTION_LINES})"]
    methods = "\n".join(f"    def m{i}(self):\n        return {i}\n" for i in range(76))
    (tmp_path / "wide.py").write_text("class C:\n" + methods, encoding="utf-8")
    assert too_large(tmp_path / "wide.py", tmp_path) == ["wide.py:1 class C: 153 lines of code (at most 150)"]
    (tmp_path / "long.py").write_text("\n" * (MODULE_LINES + 1), encoding="utf-8")
    assert too_large(tmp_path / "long.py", tmp_path) == ["long.py: 501 lines (a module has at most 500)"]


def test_the_folders_it_measures_hold_the_kit():
    names = {path.relative_to(ROOT).parts[0] for path in kit_files()}
    assert names == set(FOLDERS) and len(kit_files()) > 40
