"""Reading a submission's source for the review, safely: what the grader's own process reads of a student's file.

The review (grader.evidence.review) reads every format the grader grades: a .py file, decoded as its PEP 263
coding declaration says (UTF-8 without one), and a notebook's code cells, each named by its number as Jupyter
shows the order (every cell counted, Markdown ones too), IPython's magics and shell lines left out as
grader.notebook leaves them out.

The grader's process reads this, not the sandbox, so everything is bounded: the bytes read (MAX_BYTES; a
notebook's JSON, MAX_NOTEBOOK_BYTES), the tokens parsed (MAX_TOKENS, counted with ``tokenize`` before
``ast.parse`` builds a tree), the nesting (MAX_DEPTH, estimated from the same tokens: ``ast.parse`` raises
RecursionError some 3,000 levels down) and the time (a deadline the caller gives; past it, Cut). A link that
leaves the submission (its folder, or for a single file the file itself) is not followed, nor is anything that
is not a regular file opened for reading (a FIFO would block). Each bound hit is a finding,
``{"kind": "reading", "bound", "why"}``, for the review list: never a traceback, never points.
"""

from __future__ import annotations

import ast
import codecs
import dataclasses
import io
import json
import os
import stat
import time
import tokenize
from pathlib import Path

from grader import notebook

MAX_BYTES = 1_000_000
"""A source's bytes read (a notebook's: its code cells' characters): the rest is not read for signs, and the file
is not compared for similar code."""
MAX_NOTEBOOK_BYTES = 8_000_000
"""A notebook's JSON, read whole (its outputs, pictures too, count): a bigger notebook is not read."""
MAX_TOKENS = 50_000
"""Tokens parsed for signs and compared for similar code, over the whole source (the solution has some 3,000):
``ast.parse`` builds some 500 bytes of tree per token, and copydetect takes about 2 s for 50,000."""
MAX_DEPTH = 1_000
"""Levels of nesting parsed (brackets, and chains such as ``a.b.c`` or ``1+1+1``): ``ast.parse`` fails near 3,000."""
MAX_LINKS, MAX_ENTRIES = 20, 2_000
"""Links out of a submission's folder reported, of at most MAX_ENTRIES entries looked at."""
SECONDS = 5.0
"""A submission's source is read, counted and walked for signs within this."""
CHECK_EVERY = 1024
"""Tokens (or tree nodes) between two looks at the clock."""
RESETS = {",", ";", ":", "=", "->", ":="}
"""Operators that end a chain of nesting (an augmented assignment's ``+=`` too)."""
NESTING_WORDS = {"not", "await", "if", "else", "lambda"}


class Cut(Exception):
    """The deadline passed before the reading was done."""


@dataclasses.dataclass
class Part:
    """Code read as one piece: a .py file, or one notebook cell (``cell``: its number as Jupyter shows it)."""
    text: str
    cell: int | None = None
    depth: int = 0
    tree: ast.Module | None = None

    def where(self) -> str:
        return f"cell {self.cell}: " if self.cell is not None else ""

    def split_lines(self) -> list[str]:
        """The lines as Python numbers them (``str.splitlines`` also splits at form feeds)."""
        return self.text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


@dataclasses.dataclass
class Source:
    """What was read of a submission: its code, what reading it found (bounds, links), and signs read from its
    bytes (those that do not decode), kind "source" as the review's signs."""
    parts: list[Part]
    findings: list[dict] = dataclasses.field(default_factory=list)
    signs: list[dict] = dataclasses.field(default_factory=list)
    comparable: bool = True
    """Whether the similar-code pairs may compare it (not when a bound cut what was read, nor through a link)."""
    identity: tuple[int, int] | None = None
    """The file's device and inode: two submissions that are one file are not paired."""
    tokens: int | None = None
    """Tokens counted over every part (None: not counted yet)."""

    @property
    def code(self) -> str:
        return "\n".join(part.text for part in self.parts)


def finding(bound: str, why: str) -> dict:
    return {"kind": "reading", "bound": bound, "why": why}


def megabytes(size: int) -> str:
    """4.0, 1, 0.0125: a size in MB as a person reads it."""
    if size % 1_000_000 == 0:
        return f"{size // 1_000_000}"
    return f"{size / 1_000_000:.1f}" if size >= 1_000_000 else f"{size / 1_000_000:.3g}"


# -- reading the bytes --------------------------------------------------------------------------------------------

def read(path: str | os.PathLike, root: str | os.PathLike | None = None) -> Source:
    """A submission's source, read within the bounds; ``root``: the submission's folder (None: the submission is
    the file itself). A file that cannot be read gives no code and no finding (the grade says why)."""
    path = Path(os.path.abspath(path))
    why = link_out(path, Path(os.path.abspath(root)) if root is not None else path)
    if why:
        return Source([], [finding("link", why)], comparable=False)
    notebook_file = path.suffix.lower() == ".ipynb"
    try:
        data, size, identity = read_bytes(path, MAX_NOTEBOOK_BYTES if notebook_file else MAX_BYTES)
    except OSError:
        return Source([], comparable=False)
    if data is None:
        return Source([], [finding("file", f"{path.name} is not a regular file: not read")], comparable=False)
    source = notebook_source(data, size) if notebook_file else python_source(data, size)
    source.identity = identity
    return source


def read_bytes(path: Path, limit: int) -> tuple[bytes | None, int, tuple[int, int]]:
    """At most ``limit + 1`` bytes of the file, its size and identity; None for what is not a regular file. The
    file is opened where its links lead (link_out has judged them), that last name without following a link."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    with os.fdopen(os.open(os.path.realpath(path), flags), "rb") as handle:
        status = os.fstat(handle.fileno())
        identity = (status.st_dev, status.st_ino)
        if not stat.S_ISREG(status.st_mode):
            return None, status.st_size, identity
        return handle.read(limit + 1), status.st_size, identity


def python_source(data: bytes, size: int) -> Source:
    """A .py file's text: decoded as its coding declaration says; bytes that do not decode are a sign and are
    replaced, so that the rest is still read and compared."""
    source = Source([])
    whole = len(data) <= MAX_BYTES
    if not whole:
        cut = data.rfind(b"\n", 0, MAX_BYTES)
        data = data[:cut + 1 if cut >= 0 else MAX_BYTES]
        source.comparable = False
        source.findings.append(finding("size", f"the file is {megabytes(size)} MB: only its first "
                                               f"{megabytes(MAX_BYTES)} MB was read for signs, and it is not "
                                               f"compared for similar code"))
    encoding = encoding_of(data, source.findings)
    text, bad = decoded(data, encoding, final=whole)
    part = Part(text)
    source.parts.append(part)
    if bad is not None:
        number = data.count(b"\n", 0, bad) + 1
        lines = part.split_lines()
        source.signs.append({"kind": "source", "sign": f"has bytes that do not decode as {encoding}", "line": number,
                             "text": lines[number - 1].strip()[:160] if number <= len(lines) else ""})
    return source


def encoding_of(data: bytes, findings: list[dict]) -> str:
    """The encoding its PEP 263 declaration (or a UTF-8 BOM) names, as Python reads a file; UTF-8 otherwise."""
    try:
        encoding, _lines = tokenize.detect_encoding(io.BytesIO(data).readline)
        return codecs.lookup(encoding).name if encoding != "utf-8-sig" else encoding
    except (SyntaxError, LookupError) as error:
        if "invalid or missing encoding declaration" not in str(error):  # that one: bytes the decoding finds
            findings.append(finding("encoding", f"its coding declaration cannot be used ({error}): read as utf-8"))
        return "utf-8"


def decoded(data: bytes, encoding: str, final: bool = True) -> tuple[str, int | None]:
    """The text (what does not decode replaced), and the offset of the first byte that does not decode (None: all
    do). Not ``final``: a character the cut split at the end is left out, not replaced."""
    try:
        return codecs.getincrementaldecoder(encoding)("strict").decode(data, final), None
    except UnicodeDecodeError as error:
        skipped = len(codecs.BOM_UTF8) if encoding == "utf-8-sig" and data.startswith(codecs.BOM_UTF8) else 0
        return codecs.getincrementaldecoder(encoding)("replace").decode(data, final), error.start + skipped


def notebook_source(data: bytes, size: int) -> Source:
    """A notebook's code cells, one part each, numbered as Jupyter shows them; magics and shell lines blanked."""
    if len(data) > MAX_NOTEBOOK_BYTES:
        return Source([], [finding("size", f"the notebook is {megabytes(size)} MB, more than the "
                                           f"{megabytes(MAX_NOTEBOOK_BYTES)} MB read: not read for signs nor "
                                           f"compared for similar code")], comparable=False)
    text, bad = decoded(data, "utf-8-sig")
    source = Source([])
    if bad is not None:
        number = data.count(b"\n", 0, bad) + 1
        source.findings.append(finding("encoding", f"the notebook has bytes that do not decode as utf-8 (line "
                                                   f"{number} of its JSON)"))
    try:
        cells = json.loads(text).get("cells")
    except (ValueError, AttributeError, RecursionError, MemoryError):
        cells = None
    total = 0
    for number, cell in enumerate(cells if isinstance(cells, list) else [], 1):
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        try:
            code = notebook.without_magics(notebook.cell_source(cell))
        except TypeError:  # a source that is neither text nor a list of lines: the grade says so
            continue
        total += len(code)
        if total > MAX_BYTES:
            source.comparable = False
            source.findings.append(finding("size", f"cell {number}: the notebook's code is more than "
                                                   f"{megabytes(MAX_BYTES)} MB: not read from this cell on, and "
                                                   f"not compared for similar code"))
            break
        source.parts.append(Part(code, number))
    return source


# -- links --------------------------------------------------------------------------------------------------------

def link_out(path: Path, root: Path) -> str | None:
    """Why the file is not read, if a link on its way from the submission's root leaves the submission (a file
    that is its own submission: any link)."""
    if root.is_symlink():
        return left(root.name, root)
    try:
        names = path.relative_to(root).parts
    except ValueError:
        return f"{path.name} is not inside its submission's folder {root.name}: not read"
    real_root, current = os.path.realpath(root), root
    for name in names:
        current = current / name
        if current.is_symlink() and not within(os.path.realpath(current), real_root):
            return left(current.relative_to(root).as_posix(), current)
    return None


def links_out(root: str | os.PathLike) -> list[dict]:
    """The links in a submission's folder that leave it (a helper module linked to another student's), as
    findings: at most MAX_LINKS, of MAX_ENTRIES entries looked at. Links are listed, never followed."""
    root = os.path.abspath(root)
    if os.path.islink(root) or not os.path.isdir(root):
        return []
    real_root, found, seen = os.path.realpath(root), [], 0
    for folder, folders, files in os.walk(root):
        for name in folders + files:
            seen += 1
            entry = os.path.join(folder, name)
            if os.path.islink(entry) and not within(os.path.realpath(entry), real_root):
                found.append(finding("link", left(Path(os.path.relpath(entry, root)).as_posix(), entry)))
            if len(found) >= MAX_LINKS or seen >= MAX_ENTRIES:
                return found
    return found


def left(name: str, link: str | os.PathLike) -> str:
    try:
        target = os.readlink(link)
    except OSError:
        target = "?"
    return f"{name} is a symbolic link to {target}, outside this submission: not read"


def within(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


# -- tokens, nesting, trees ---------------------------------------------------------------------------------------

def count(source: Source, deadline: float) -> None:
    """Count every part's tokens and estimate its nesting, within MAX_TOKENS over the whole source (past it, a
    finding, and the source is not compared) and the deadline (past it, Cut)."""
    if source.tokens is not None:
        return
    source.tokens = 0
    for index, part in enumerate(source.parts):
        tokens, part.depth = measure(part.text, deadline, MAX_TOKENS - source.tokens)
        source.tokens += tokens
        if source.tokens > MAX_TOKENS:
            source.comparable = False
            source.findings.append(finding("tokens", f"{part.where()}the code has more than {MAX_TOKENS} tokens: "
                                                     f"not read for signs from there on, nor compared for "
                                                     f"similar code"))
            del source.parts[index:]
            return


def measure(text: str, deadline: float, budget: int) -> tuple[int, int]:
    """The tokens (counting stops past ``budget``) and an estimate of the deepest nesting: brackets open, plus the
    operators chained at each (``a.b.c``, ``1+1+1``, ``- - x``; a comma, colon or ``=`` ends a chain)."""
    tokens = deepest = chain = stacked = 0
    stack: list[int] = []
    try:
        for token in tokenize.generate_tokens(io.StringIO(text).readline):
            tokens += 1
            if tokens > budget:
                break
            if tokens % CHECK_EVERY == 0 and time.monotonic() > deadline:
                raise Cut
            kind, string = token.type, token.string
            if kind == tokenize.OP and string in "([{":
                stack.append(chain)
                stacked, chain = stacked + chain, 0
            elif kind == tokenize.OP and string in ")]}":
                chain = stack.pop() if stack else 0
                stacked -= chain
            elif kind == tokenize.OP:
                chain = 0 if string in RESETS or string[-1] == "=" and string not in ("==", "<=", ">=", "!=") \
                    else chain + 1
            elif kind == tokenize.NAME and string in NESTING_WORDS:
                chain += 1
            elif kind == tokenize.NEWLINE:
                chain = stacked = 0
                stack.clear()
            deepest = max(deepest, len(stack) + stacked + chain)
    except (tokenize.TokenError, SyntaxError):
        pass  # the parse says what is wrong (nothing, for the review: no signs)
    return tokens, deepest


def parse(source: Source, deadline: float) -> None:
    """Each part's tree, within the bounds: a part nested too deeply gets none, and a finding."""
    count(source, deadline)
    for part in source.parts:
        if time.monotonic() > deadline:
            raise Cut
        deep = finding("depth", f"{part.where()}the code is nested too deeply to read ({part.depth} levels)")
        if part.depth > MAX_DEPTH:
            source.findings.append(deep)
            continue
        try:
            part.tree = ast.parse(part.text)
        except SyntaxError as error:  # a file that does not parse has no signs, unless its nesting is the cause
            if "too many nested" in str(error.msg):
                source.findings.append(deep)
        except (RecursionError, MemoryError):
            source.findings.append(deep)
        except ValueError:  # null bytes
            pass
