"""Grading a Jupyter notebook: its agent-defining code, as a .py file.

A notebook is JSON (nbformat 4); plain ``json`` reads it, no Jupyter needed.
The code cells are taken in order; IPython magics and shell lines (``%``,
``!``) are dropped; of the top-level statements, what defines the agent is
kept (imports, functions, classes, constants, and the calls that set the
process up: environment variables, warnings, seeds), and what runs it
(training, playing, rendering calls, loops) is left out and reported in one
line. Cells are numbered from the top, Markdown ones too, as the review
numbers them.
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


SET_UP_CALLS = frozenset({
    "os.environ.setdefault", "os.environ.update", "os.putenv", "warnings.filterwarnings", "warnings.simplefilter",
    "np.random.seed", "numpy.random.seed", "random.seed", "tf.random.set_seed", "tensorflow.random.set_seed",
    "keras.utils.set_random_seed", "tf.keras.utils.set_random_seed", "logging.basicConfig",
    "tf.get_logger.setLevel", "tf.config.threading.set_inter_op_parallelism_threads",
    "tf.config.threading.set_intra_op_parallelism_threads"})
"""Top-level calls that set the process up (environment variables, warnings, seeds, logging) and run no agent: a
notebook's file keeps them, as the .py file of the same code would run them."""


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` for a name or an attribute chain (calls in it read as their function: tf.get_logger().x is
    tf.get_logger.x); None for anything else."""
    parts = []
    while True:
        if isinstance(node, ast.Call):
            node = node.func
        elif isinstance(node, ast.Attribute):
            parts.append(node.attr)
            node = node.value
        elif isinstance(node, ast.Name):
            return ".".join([node.id, *reversed(parts)])
        else:
            return None


def _sets_up(statement: ast.stmt) -> bool:
    """A call of SET_UP_CALLS with constant arguments, or ``os.environ[NAME] = constant``."""
    if isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Call):
        call = statement.value
        return _dotted(call.func) in SET_UP_CALLS and all(
            _is_constant(argument) for argument in [*call.args, *(keyword.value for keyword in call.keywords)])
    if isinstance(statement, ast.Assign) and len(statement.targets) == 1:
        target = statement.targets[0]
        return (isinstance(target, ast.Subscript) and _dotted(target.value) == "os.environ"
                and _is_constant(target.slice) and _is_constant(statement.value))
    return False


def _defines(statement: ast.stmt) -> bool:
    if isinstance(statement, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return True
    if _sets_up(statement):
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
    for number, cell in enumerate(cells, 1):  # every cell counted, Markdown ones too, as the notebook shows them
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        source = without_magics(cell_source(cell))
        try:
            tree = ast.parse(source)
        except SyntaxError as error:
            raise NotebookError(f"cell {number} has a syntax error on line {error.lineno}: {error.msg}") from error
        except (RecursionError, MemoryError) as error:  # a 20,000-deep a.b.b... chain: its cell, never a traceback
            raise NotebookError(f"cell {number} is nested too deeply for Python to read") from error
        lines = source.splitlines()
        for statement in tree.body:
            if _defines(statement):
                first = min([statement.lineno] + [d.lineno for d in getattr(statement, "decorator_list", [])])
                segment = "\n".join(lines[first - 1:statement.end_lineno])
                kept.append(f"# --- cell {number}, line {statement.lineno} ---\n{segment}\n")
            else:
                skipped += 1
                if number not in skipped_cells:
                    skipped_cells.append(number)
    note = ""
    if skipped:
        where = ", ".join(str(n) for n in skipped_cells)
        note = (f"left out {skipped} top-level statement{'s' if skipped != 1 else ''} that run{'s' if skipped == 1 else ''} "
                f"code (training, playing, printing) in cell{'s' if len(skipped_cells) != 1 else ''} {where} "
                "(cells counted from the top, Markdown ones too)")
    return "\n".join(kept), note
