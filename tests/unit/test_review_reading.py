"""How the review reads a submission's source (grader.evidence.source): every format the grader grades, within
bounds, and no link out of the submission. Each bound is tested on a small threshold, so the tests stay fast."""

from __future__ import annotations

import json
import os
import textwrap

import pytest

from grader.evidence import review, source

CODE = "\n".join(f"def step_{i}(values, rate):\n    total = sum(v * rate for v in values if v > {i})\n"
                 f"    return total / (len(values) + {i})\n" for i in range(6))
"""Code of the student's own, long enough for copydetect's 25-token windows."""


def write_notebook(path, cells):
    path.write_text(json.dumps({"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": [
        {"cell_type": kind, "metadata": {}, "source": text, **({"outputs": [], "execution_count": None}
                                                              if kind == "code" else {})}
        for kind, text in cells]}), encoding="utf-8")
    return path


def signs_of(path, root=None) -> list[tuple]:
    return [(flag.get("cell"), flag["line"], flag["sign"]) if flag["kind"] == "source" else (flag["bound"],
                                                                                             flag["why"])
            for flag in review.source_signs(path, root)]


# -- notebooks ----------------------------------------------------------------------------------------------------

def test_a_notebook_is_read_by_its_code_cells_each_named_as_jupyter_shows_it(tmp_path):
    path = write_notebook(tmp_path / "agent.ipynb", [
        ("markdown", "# The agent\nIt loads no grader."),
        ("code", "import numpy as np\nimport keras\n%matplotlib inline\n"),
        ("code", ["x = 1\n", "model.set_weights(np.load('w.npy'))\n"]),
        ("markdown", "Notes"),
        ("code", "!pip install gymnasium\nimport inspect\nkeras.Model.fit = None\n"),
    ])
    assert signs_of(path) == [(3, 2, "sets weights"), (5, 2, "looks at the stack"), (5, 3, "patches a library")]
    flags = review.source_signs(path)
    assert review.describe_flag(flags[0]) == "cell 3 line 2 sets weights: `model.set_weights(np.load('w.npy'))`"


def test_a_notebooks_json_is_no_source_of_signs(tmp_path):
    path = write_notebook(tmp_path / "plain.ipynb", [("markdown", "grader sampler"), ("code", "y = 2\n")])
    path.write_text(path.read_text(encoding="utf-8").replace('"metadata": {}', '"metadata": {"grader": 1}', 1),
                    encoding="utf-8")
    assert signs_of(path) == []


def test_a_notebook_is_compared_by_its_code_not_its_json(tmp_path):
    write_notebook(tmp_path / "ada.ipynb", [("markdown", "Mine, " * 50), ("code", CODE)])
    write_notebook(tmp_path / "bo.ipynb", [("code", CODE.replace("total", "result"))])
    (tmp_path / "cy.py").write_text(CODE, encoding="utf-8")
    write_notebook(tmp_path / "dee.ipynb", [("markdown", "Mine, " * 50), ("code", "print('hello')\n")])
    paths = {name: str(next(tmp_path.glob(f"{name}.*"))) for name in ("ada", "bo", "cy", "dee")}
    assert [pair["names"] for pair in review.code_pairs(paths, None)] == [["ada", "bo"], ["ada", "cy"], ["bo", "cy"]]


# -- encodings ----------------------------------------------------------------------------------------------------

def test_a_declared_encoding_is_read_as_declared(tmp_path):
    path = tmp_path / "latin.py"
    path.write_bytes("# -*- coding: latin-1 -*-\nname = 'été'\ntext = open('café.txt').read()\n".encode("latin-1"))
    flags = review.source_signs(path)
    assert [(flag["line"], flag["sign"], flag["text"]) for flag in flags] == \
        [(3, "reads files", "text = open('café.txt').read()")]


def test_bytes_that_do_not_decode_are_a_sign_and_the_rest_is_still_read_and_paired(tmp_path):
    for name in ("ada", "bo"):
        (tmp_path / f"{name}.py").write_bytes(b"s = '\xff'\nimport pickle\n" + CODE.encode())
    assert signs_of(tmp_path / "ada.py") == [(None, 1, "has bytes that do not decode as utf-8"),
                                             (None, 2, "reads files")]
    pairs = review.code_pairs({name: str(tmp_path / f"{name}.py") for name in ("ada", "bo")}, None)
    assert [pair["names"] for pair in pairs] == [["ada", "bo"]]


def test_an_unknown_declared_encoding_is_a_finding(tmp_path):
    path = tmp_path / "odd.py"
    path.write_bytes(b"# coding: no-such-codec\nimport pickle\n")
    found = signs_of(path)
    assert found[0][0] == "encoding" and "read as utf-8" in found[0][1]
    assert found[1:] == [(None, 2, "reads files")]


# -- bounds -------------------------------------------------------------------------------------------------------

def test_a_deep_chain_is_a_finding_not_a_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(source, "MAX_DEPTH", 50)
    path = tmp_path / "deep.py"
    path.write_text("import pickle\nx = a" + ".b" * 200 + "\n", encoding="utf-8")
    assert signs_of(path) == [("depth", "the code is nested too deeply to read (200 levels)")]


def test_nesting_the_parser_refuses_is_a_finding(tmp_path, monkeypatch):
    path = tmp_path / "parens.py"
    path.write_text("x = " + "(" * 250 + "1" + ")" * 250 + "\n", encoding="utf-8")
    assert signs_of(path) == [("depth", "the code is nested too deeply to read (250 levels)")]

    def recursing(text):
        raise RecursionError("maximum recursion depth exceeded during ast construction")

    monkeypatch.setattr(source.ast, "parse", recursing)
    path.write_text("x = a.b.c\n", encoding="utf-8")
    assert signs_of(path) == [("depth", "the code is nested too deeply to read (2 levels)")]


def test_a_long_list_of_numbers_is_not_deep(tmp_path, monkeypatch):
    monkeypatch.setattr(source, "MAX_DEPTH", 50)
    path = tmp_path / "weights.py"
    path.write_text("W = [" + ", ".join(f"-{i}.5" for i in range(100)) + "]\nV = 1 + 2 + -3\n", encoding="utf-8")
    assert signs_of(path) == []
    assert source.measure(path.read_text(encoding="utf-8"), float("inf"), 10**6)[1] == 3  # 1 + 2 + -3: three chained


def test_a_huge_file_is_read_up_to_the_bound_and_not_compared(tmp_path, monkeypatch):
    monkeypatch.setattr(source, "MAX_BYTES", 1000)
    path = tmp_path / "huge.py"
    path.write_text("import pickle\nx = [" + "0," * 5000 + "]\n", encoding="utf-8")
    assert signs_of(path) == [("size", "the file is 0.01 MB: only its first 0.001 MB was read for signs, and "
                                       "it is not compared for similar code"), (None, 1, "reads files")]
    (tmp_path / "copy.py").write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    notes: dict = {}
    assert review.code_pairs({"huge": str(path), "copy": str(tmp_path / "copy.py")}, None, notes) == []
    assert [flag["bound"] for flag in notes["huge"]] == ["size"]


def test_too_many_tokens_are_not_parsed_nor_compared(tmp_path, monkeypatch):
    monkeypatch.setattr(source, "MAX_TOKENS", 500)
    for name in ("ada", "bo"):
        (tmp_path / f"{name}.py").write_text("x = [" + "0," * 2000 + "]\nimport pickle\n", encoding="utf-8")
    assert signs_of(tmp_path / "ada.py") == [("tokens", "the code has more than 500 tokens: not read for signs from "
                                                        "there on, nor compared for similar code")]
    notes: dict = {}
    assert review.code_pairs({name: str(tmp_path / f"{name}.py") for name in ("ada", "bo")}, None, notes) == []
    assert [flag["bound"] for flag in notes["ada"]] == ["tokens"]


def test_a_notebooks_code_is_bounded_cell_by_cell(tmp_path, monkeypatch):
    monkeypatch.setattr(source, "MAX_BYTES", 100)
    path = write_notebook(tmp_path / "big.ipynb", [("code", "import pickle\n"), ("markdown", "x"),
                                                    ("code", "x = 1\n" * 40)])
    assert signs_of(path) == [("size", "cell 3: the notebook's code is more than 0.0001 MB: not read from this "
                                       "cell on, and not compared for similar code"), (1, 1, "reads files")]


def test_the_time_bounds_cut_with_a_finding(tmp_path, monkeypatch):
    for name in ("ada", "bo"):
        (tmp_path / f"{name}.py").write_text("import pickle\n" + CODE, encoding="utf-8")
    monkeypatch.setattr(source, "SECONDS", -1.0)
    assert signs_of(tmp_path / "ada.py") == [("time", "reading the code for signs was cut at -1 s: only the signs "
                                                      "found before are listed")]
    monkeypatch.setattr(review, "PAIRS_SECONDS", -1.0)
    notes: dict = {}
    assert review.code_pairs({name: str(tmp_path / f"{name}.py") for name in ("ada", "bo")}, None, notes) == []
    assert [flag["bound"] for flag in notes[""]] == ["time"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_what_is_not_a_regular_file_is_not_opened_for_reading(tmp_path):
    os.mkfifo(tmp_path / "agent.py")  # reading it would wait forever
    assert signs_of(tmp_path / "agent.py") == [("file", "agent.py is not a regular file: not read")]


# -- links --------------------------------------------------------------------------------------------------------

def a_class(tmp_path):
    """bob's own files; alice's agent.py a link to bob's."""
    for name in ("alice", "bob", "cy"):
        (tmp_path / name).mkdir()
    (tmp_path / "bob" / "agent.py").write_text("import pickle\n" + CODE, encoding="utf-8")
    (tmp_path / "bob" / "helper.py").write_text("HELP = 1\n", encoding="utf-8")
    (tmp_path / "cy" / "agent.py").write_text("import pickle\n" + CODE, encoding="utf-8")
    os.symlink(os.path.join("..", "bob", "agent.py"), tmp_path / "alice" / "agent.py")
    return tmp_path


@pytest.mark.skipif(os.name == "nt", reason="symbolic links need privileges on Windows")
def test_a_link_out_of_the_submission_is_a_finding_and_is_not_read(tmp_path):
    folder = a_class(tmp_path)
    expected = [("link", f"agent.py is a symbolic link to {os.path.join('..', 'bob', 'agent.py')}, outside this "
                         f"submission: not read")]
    assert signs_of(folder / "alice" / "agent.py", folder / "alice") == expected
    assert signs_of(folder / "alice" / "agent.py") == expected  # a file that is its own submission: any link
    flag = review.source_signs(folder / "alice" / "agent.py")[0]
    assert review.describe_flag(flag).startswith("reading the source: agent.py is a symbolic link to ")


@pytest.mark.skipif(os.name == "nt", reason="symbolic links need privileges on Windows")
def test_two_submissions_are_never_paired_through_a_link(tmp_path):
    folder = a_class(tmp_path)
    os.symlink("bob", folder / "dee")  # a whole folder linked
    paths = {name: str(folder / name / "agent.py") for name in ("alice", "bob", "cy", "dee")}
    notes: dict = {}
    pairs = review.code_pairs(paths, None, notes, roots={"alice": str(folder / "alice")})
    assert [pair["names"] for pair in pairs] == [["bob", "cy"]]
    assert notes["alice"][0]["why"].startswith("agent.py is a symbolic link to ")
    assert notes["dee"] == [source.finding("link", "the same file as bob's: not compared for similar code")]
    assert signs_of(folder / "dee" / "agent.py", folder / "dee") == [
        ("link", "dee is a symbolic link to bob, outside this submission: not read")]


@pytest.mark.skipif(os.name == "nt", reason="symbolic links need privileges on Windows")
def test_a_helper_linked_out_is_a_finding_and_a_link_inside_is_read(tmp_path):
    folder = a_class(tmp_path)
    os.symlink(os.path.join("..", "bob", "helper.py"), folder / "cy" / "helper.py")
    os.symlink("agent.py", folder / "cy" / "main.py")  # inside cy's own folder: read
    assert signs_of(folder / "cy" / "main.py", folder / "cy") == [
        ("link", f"helper.py is a symbolic link to {os.path.join('..', 'bob', 'helper.py')}, outside this "
                 f"submission: not read"), (None, 1, "reads files")]


def test_a_reading_finding_in_words():
    flag = source.finding("depth", "the code is nested too deeply to read (20000 levels)")
    assert review.describe_flag(flag) == "reading the source: the code is nested too deeply to read (20000 levels)"
    assert textwrap.dedent(review.describe_flag({"kind": "source", "sign": "reads files", "line": 3,
                                                 "text": "open(p)"})) == "line 3 reads files: `open(p)`"
