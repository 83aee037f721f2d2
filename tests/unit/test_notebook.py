"""The notebook converter: the cells that define the agent, as a .py file, and a note of what was left out."""

from __future__ import annotations

import json

import pytest

from grader import notebook


def write_notebook(path, cells, **extra):
    path.write_text(json.dumps({"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": [
        {"cell_type": kind, "metadata": {}, "source": source, **extra} for kind, source in cells]}), encoding="utf-8")
    return path


def test_definitions_are_kept_and_calls_are_left_out(tmp_path):
    path = write_notebook(tmp_path / "agent.ipynb", [
        ("markdown", "# Title"),
        ("code", "import numpy as np\nSIZE = 4\n"),
        ("code", ["class Agent:\n", "    pass\n"]),
        ("code", "agent = Agent()\nagent.train(70, 5, 16)\n"),
        ("code", "for i in range(3):\n    print(i)\n"),
    ])
    source, note = notebook.convert(path)
    assert "import numpy as np" in source and "SIZE = 4" in source and "class Agent:" in source
    assert "train(" not in source and "print" not in source
    assert note == ("left out 3 top-level statements that run code (training, playing, printing) in cells 4, 5 "
                    "(cells counted from the top, Markdown ones too)")
    compile(source, "converted.py", "exec")


def test_magics_and_shell_lines_are_dropped(tmp_path):
    path = write_notebook(tmp_path / "magic.ipynb", [
        ("code", "%matplotlib inline\n!pip install gymnasium\nimport os\n"),
        ("code", "%%time\ndef f():\n    return 1\n"),
    ])
    source, note = notebook.convert(path)
    assert "%" not in source and "!" not in source and "def f():" in source and "import os" in source
    assert note == ""


def test_a_decorated_function_keeps_its_decorator(tmp_path):
    path = write_notebook(tmp_path / "deco.ipynb", [("code", "import functools\n@functools.cache\ndef f():\n    return 1\n")])
    source, _note = notebook.convert(path)
    assert "@functools.cache\ndef f():" in source


@pytest.mark.parametrize("content, message", [
    ("{ not json", "is not a readable notebook"),
    ('{"cells": 3}', "has no list of cells"),
    (json.dumps({"cells": [{"cell_type": "code", "source": "def broken(:\n"}]}), "cell 1 has a syntax error on line 1"),
], ids=["not-json", "no-cells", "syntax-error"])
def test_an_unreadable_notebook_says_why(tmp_path, content, message):
    path = tmp_path / "broken.ipynb"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(notebook.NotebookError, match=message):
        notebook.convert(path)


def test_a_utf8_bom_is_read(tmp_path):
    path = tmp_path / "bom.ipynb"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps({"cells": [{"cell_type": "code", "source": "X = 'ü'"}]}).encode())
    source, _note = notebook.convert(path)
    assert "X = 'ü'" in source


def test_a_cell_nested_too_deeply_for_python_is_the_notebooks_problem_not_a_traceback(tmp_path):
    path = write_notebook(tmp_path / "deep.ipynb", [("code", "x = a" + ".b" * 20_000 + "\n")])
    with pytest.raises(notebook.NotebookError, match="cell 1 is nested too deeply"):
        notebook.convert(str(path))


def test_set_up_calls_are_kept_and_cells_are_counted_as_the_notebook_shows_them(tmp_path):
    path = write_notebook(tmp_path / "setup.ipynb", [
        ("markdown", "# My agent"),
        ("code", 'import os, warnings\nimport numpy as np\nos.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")\n'
                 'os.environ["KERAS_BACKEND"] = "tensorflow"\nwarnings.filterwarnings("ignore")\nnp.random.seed(0)\n'),
        ("markdown", "## Training"),
        ("code", "print(np.zeros(3))\nos.environ.setdefault('X', str(np.zeros(2)))\n"),
    ])
    source, note = notebook.convert(path)
    assert 'os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")' in source and "np.random.seed(0)" in source
    assert 'os.environ["KERAS_BACKEND"]' in source and 'warnings.filterwarnings("ignore")' in source
    assert "print(" not in source and "str(np.zeros(2))" not in source  # a call in its arguments runs code
    assert note.startswith("left out 2 top-level statements that run code (training, playing, printing) in cell 4 ")
