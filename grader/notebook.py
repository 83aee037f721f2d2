"""Grading a Jupyter notebook: its agent-defining code, as a .py file.

A notebook is JSON (nbformat 4); plain ``json`` reads it, no Jupyter needed.
The code cells are taken in order; IPython magics and shell lines (``%``,
``!``) are dropped; of the top-level statements, what defines the agent is
kept (imports, functions, classes, constants) and what runs it (training,
playing, rendering calls, loops) is left out and reported in one line.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path


class NotebookError(Exception):
    """The notebook cannot be read or parsed; the message says where."""


def _is_constant(node: ast.AST) -> bool:
    """An expression without calls: a number, a string, a list of them..."""
    return not any(isinstance(child, (ast.Call, ast.Await, ast.Yield, ast.YieldFrom)) for child in ast.walk(node))


def _defines(statement: ast.stmt) -> bool:
    if isinstance(statement, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return True
    if isinstance(statement, ast.Assign | ast.AnnAssign):
        return statement.value is None or _is_constant(statement.value)
    if isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant):
        return True  # a docstring or a bare string
    return False


def cell_source(cell: dict) -> str:
    """A cell's source as one string (nbformat allows a list of lines); the review reads cells with it too."""
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def without_magics(source: str) -> str:
    """Drop IPython's line magics and shell lines; keep line numbers by leaving blank lines."""
    lines = source.splitlines()
    if lines and lines[0].lstrip().startswith("%%"):
        lines[0] = ""  # a cell magic such as %%time: its body is still Python
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in lines)


def convert(path: str | Path) -> tuple[str, str]:
    """The notebook's agent code as Python source, and a one-line note of what was left out."""
    try:
        notebook = json.loads(Path(path).read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise NotebookError(f"{path} is not a readable notebook ({type(error).__name__}: {error})") from error
    cells = notebook.get("cells") if isinstance(notebook, dict) else None
    if not isinstance(cells, list):
        raise NotebookError(f"{path} is not a Jupyter notebook: it has no list of cells")
    kept: list[str] = []
    skipped_cells: list[int] = []
    skipped = 0
    code_cell = 0
    for cell in cells:
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        code_cell += 1
        source = without_magics(cell_source(cell))
        try:
            tree = ast.parse(source)
        except SyntaxError as error:
            raise NotebookError(f"code cell {code_cell} has a syntax error on line {error.lineno}: {error.msg}") from error
        except (RecursionError, MemoryError) as error:  # a 20,000-deep a.b.b... chain: its cell, never a traceback
            raise NotebookError(f"code cell {code_cell} is nested too deeply for Python to read") from error
        lines = source.splitlines()
        for statement in tree.body:
            if _defines(statement):
                first = min([statement.lineno] + [d.lineno for d in getattr(statement, "decorator_list", [])])
                segment = "\n".join(lines[first - 1:statement.end_lineno])
                kept.append(f"# --- code cell {code_cell}, line {statement.lineno} ---\n{segment}\n")
            else:
                skipped += 1
                if code_cell not in skipped_cells:
                    skipped_cells.append(code_cell)
    note = ""
    if skipped:
        where = ", ".join(str(n) for n in skipped_cells)
        note = (f"skipped {skipped} top-level statement{'s' if skipped != 1 else ''} (training/playing) "
                f"from cell{'s' if len(skipped_cells) != 1 else ''} {where}")
    return "\n".join(kept), note
