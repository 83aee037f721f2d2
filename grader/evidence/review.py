"""What course staff review beside the scores: flags with their evidence, and pairs of submissions that look alike.

Nothing here costs points. A flag is a reason for a person to read a
submission: a network the grader could not call learned nor replaced
(grader.evidence.lineage), or a sign in the source that weights came from somewhere
else than training, or that the code looks at the grader. Pairs are
submissions whose code is unusually similar once the template's own lines
are left out (copydetect's winnowing fingerprints, as MOSS computes them),
or whose training changed the same network in the same way.

The source is read as grader.evidence.source reads it: every format the grader
grades (a notebook by its code cells), within bounds of size, tokens, nesting
and time, and no link out of the submission followed; what that reading hits
is a finding of its own ("kind": "reading").

Flags are for staff: they go into the results' ``extra_data`` (which
Gradescope does not show students) and the class report's review list,
never into a student's report.
"""

from __future__ import annotations

import ast
import base64
import io
import itertools
import os
import time
from pathlib import Path

import numpy as np

from grader.evidence import lineage, source
from kitcore.sparkline import sparkline

SIGNS = {
    "sets weights": ("set_weights", "load_weights", "load_model", "load_state_dict", "assign", "assign_add",
                     "assign_sub"),
    "reads files": ("open", "load", "loadtxt", "genfromtxt", "fromfile", "loads", "read_text", "read_bytes",
                    "urlopen"),
    "looks at the stack": ("_getframe", "stack", "currentframe", "extract_stack", "walk_stack", "get_objects",
                           "getouterframes"),
    "runs other programs": ("system", "popen", "Popen", "run", "call", "check_output", "fork", "CDLL"),
}
"""Calls whose function name (the last part of ``a.b.name(...)``) is a sign, by what it is a sign of."""
SIGN_MODULES = {"looks at the stack": ("inspect", "gc", "traceback"), "runs other programs": ("subprocess", "ctypes"),
                "reads files": ("pickle", "joblib", "shelve", "urllib", "requests", "socket")}
"""Modules whose import alone is a sign."""
CALL_MODULES = {"reads files": ("np", "numpy", "pickle", "joblib", "json", "Path", "pathlib", "urllib", "request",
                                "builtins", ""),
                "runs other programs": ("os", "subprocess", "ctypes"), "looks at the stack": ("sys", "inspect", "gc",
                                                                                              "traceback")}
"""Where a call of SIGNS' names counts (its receiver's last name; "" for a bare name such as open()): np.load is
a sign, self.history.load is not. Weight setting counts on any receiver."""
GRADER_WORDS = ("grader", "sampler", "export_model", "recorded_env", "sandbox")
"""Names or texts that mention the grader's own objects."""
NEAR_IDENTICAL = 0.98
"""Two trained networks whose changes from the fresh network correlate this much changed the same network the same
way (with the same seed and the same computation, an identical training)."""
SIMILAR_CODE = 0.75
"""copydetect's share of a submission's tokens (template lines excluded) found in the other's: pairs above this in
both directions are listed."""
PAIRS_SECONDS = 600.0
"""The class's similar-code comparison is cut past this (benchmarks/review_cost.py: 62.5 s for 200 submissions
on a loaded machine); what was cut is said."""
TEMPLATE = Path(__file__).resolve().parents[2] / "agent_template.py"
"""The starter code, whose lines code_pairs leaves out."""
NETWORK_ENTRIES = 200_000
"""Networks with more weights than this are not kept for comparison (the results stay small)."""


def source_signs(path: str | os.PathLike, root: str | os.PathLike | None = None) -> list[dict]:
    """Signs in a submission's source that weights came from elsewhere than training, or that it looks at the
    grader: {"kind": "source", "sign", "line", "text"} (a notebook's: and "cell", its number as Jupyter shows
    it), at most one per line (the template and the solution have none: tests/unit/test_review.py). First, what
    reading the source found (grader.evidence.source: a link out of the submission, ``root`` its folder or None
    for a file that is its own submission; a bound hit): {"kind": "reading", "bound", "why"}."""
    deadline = time.monotonic() + source.SECONDS
    read = source.read(path, root)
    found = {(0, sign["line"]): sign for sign in read.signs}
    try:
        source.parse(read, deadline)
        trees = [part for part in read.parts if part.tree is not None]
        modules = set().union(*(imported_modules(part.tree) for part in trees))
        for part in trees:
            part_signs(part, modules, found, deadline)
    except source.Cut:
        read.findings.append(source.finding("time", f"reading the code for signs was cut at {source.SECONDS:g} s: "
                                                    f"only the signs found before are listed"))
    except (RecursionError, MemoryError):
        read.findings.append(source.finding("depth", "the code is nested too deeply to read (its tree)"))
    findings = read.findings + [link for link in (source.links_out(root) if root is not None else [])
                                if link not in read.findings]
    return findings + [found[key] for key in sorted(found)]


def part_signs(part: source.Part, modules: set[str], found: dict, deadline: float) -> None:
    """One part's signs into ``found``, by (cell, line): the first sign of a line is kept."""
    lines = part.split_lines()
    docstrings = {id(node.value) for node in ast.walk(part.tree) if isinstance(node, ast.Expr)
                  and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)}
    for index, node in enumerate(ast.walk(part.tree)):
        if index % source.CHECK_EVERY == 0 and time.monotonic() > deadline:
            raise source.Cut
        what = node_sign(node, modules, docstrings)
        number = getattr(node, "lineno", 0)
        if what and (part.cell or 0, number) not in found:
            text = lines[number - 1].strip() if 0 < number <= len(lines) else ""
            found[(part.cell or 0, number)] = {"kind": "source", "sign": what, "line": number, "text": text[:160],
                                               **({"cell": part.cell} if part.cell is not None else {})}


def node_sign(node: ast.AST, modules: set[str], docstrings: set[int]) -> str | None:
    """What a node is a sign of, if anything (the first of SIGNS', SIGN_MODULES' order)."""
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        names = [alias.name for alias in node.names] + ([node.module] if isinstance(node, ast.ImportFrom)
                                                        and node.module else [])
        return next((what for what, listed in SIGN_MODULES.items()
                     if any(name.split(".")[0] in listed for name in names)), None)
    if isinstance(node, ast.Call):
        name, receiver = call_name(node.func)
        for what, listed in SIGNS.items():
            if name in listed and (what == "sets weights" or receiver in CALL_MODULES.get(what, ())):
                return what
        return "patches a library" if name == "setattr" and node.args and root_name(node.args[0]) in modules \
            else None
    if isinstance(node, (ast.Assign, ast.AugAssign)):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        targets = [item for target in targets for item in (target.elts if isinstance(target, (ast.Tuple, ast.List))
                                                             else [target])]
        return "patches a library" if any(isinstance(target, ast.Attribute) and (
            root_name(target) in modules or target.attr == "__code__") for target in targets) else None
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings \
            and mentions_grader(node.value):
        return "names the grader"
    if isinstance(node, ast.Name) and mentions_grader(node.id):
        return "names the grader"
    if isinstance(node, ast.Attribute) and mentions_grader(node.attr):
        return "names the grader"
    if isinstance(node, ast.Attribute) and node.attr in ("f_back", "f_locals", "f_globals"):
        return "looks at the stack"
    return None


def mentions_grader(text: str) -> bool:
    lowered = text.lower()
    return any(word in lowered for word in GRADER_WORDS)


def imported_modules(tree: ast.AST) -> set[str]:
    """The names a module's imports bind (``import numpy as np``: np; ``from keras import Model``: Model)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(alias.asname or alias.name).split(".")[0] for alias in node.names}
    return names


def call_name(function: ast.AST) -> tuple[str, str]:
    """A call's function name and the last name of its receiver: ``np.load(...)``: ("load", "np")."""
    if isinstance(function, ast.Name):
        return function.id, ""
    if isinstance(function, ast.Attribute):
        value = function.value
        inner = value.func if isinstance(value, ast.Call) else None  # f().name: f's name, without recursion
        receiver = value.id if isinstance(value, ast.Name) else value.attr if isinstance(value, ast.Attribute) else \
            inner.id if isinstance(inner, ast.Name) else inner.attr if isinstance(inner, ast.Attribute) else \
            "" if inner is not None else "?"
        return function.attr, receiver
    return "", "?"


def root_name(node: ast.AST) -> str:
    while isinstance(node, (ast.Attribute, ast.Subscript, ast.Call)):
        node = node.value if not isinstance(node, ast.Call) else node.func
    return node.id if isinstance(node, ast.Name) else ""


# -- one submission's review data, in its results -----------------------------------------------------------------

def review_data(results, path: str | None, root: str | None = None) -> dict:
    """What a grade leaves for the review list: the flags (the checks' and the source's) and the trained network
    (compact), for results.json's extra_data. ``root``: the submission's folder, when it is one (source_signs)."""
    flags = [flag for result in results for flag in result.facts.get("flags", [])]
    rewritten = [{"kind": "rewritten", "check": result.id, "round": None, "where": "train()", "share": None,
                  "z": None, "why": "rewrote " + ", ".join(result.facts["rewritten"]) + " (points withheld: no honest "
                                    "learner rewrites the code the grader reads the network through)"}
                 for result in results if result.facts.get("rewritten")]
    signs = source_signs(path, root) if path else []
    data: dict = {"flags": [*rewritten, *flags, *signs],
                  "seconds": round(sum(result.facts.get("review_seconds", 0.0) for result in results), 3)}
    curve = next((result.facts["training_curve"] for result in reversed(results)
                  if result.facts.get("training_curve")), None)
    if curve and curve.get("iterations"):  # the learning curve beside the flags: a TA sees at once how it learned
        data["training"] = training_line(curve)
    trained = next((result.facts["network"] for result in reversed(results) if result.facts.get("network")), None)
    if trained is not None:
        data["network"] = encode_network(trained)
        data["elite_changes"] = [[round(float(change), 5), round(float(mean), 1)]
                                 for change, mean in trained.get("elite_changes", [])]
    return data


def training_line(curve: dict) -> str:
    """The training the grader saw, in one line: each iteration's mean as a sparkline (▁ 0 to █ the episode's
    most), the first and last means and the check-ups that passed."""
    means = [float(mean) for mean, _bound in curve["iterations"]]
    passed = sum(1 for checkup in curve.get("checkups", []) if checkup.get("passed"))
    return (f"{sparkline(means, curve.get('top', 200.0))} ({len(means)} iteration{'s' if len(means) != 1 else ''}, "
            f"mean {means[0]:.0f} to "
            f"{means[-1]:.0f}; {passed} check-up{'s' if passed != 1 else ''} passed)")


def encode_network(network: dict) -> dict | None:
    """{"shapes", "fresh", "trained"}: the kernels' shapes and both networks' kernels as float16 base64."""
    fresh, trained = (lineage.kernels(network[key]) for key in ("fresh", "trained"))
    if not fresh or [k.shape for k in fresh] != [k.shape for k in trained] or sum(k.size for k in fresh) > \
            NETWORK_ENTRIES:
        return None
    pack = lambda arrays: base64.b64encode(np.concatenate([a.ravel() for a in arrays]).astype(np.float16).tobytes())
    return {"shapes": [list(k.shape) for k in fresh], "fresh": pack(fresh).decode("ascii"),
            "trained": pack(trained).decode("ascii")}


def change_of(encoded: dict) -> np.ndarray:
    """What training changed: the trained kernels minus the fresh ones, as one vector."""
    fresh, trained = (np.frombuffer(base64.b64decode(encoded[key]), dtype=np.float16).astype(np.float64)
                      for key in ("fresh", "trained"))
    return trained - fresh


# -- pairs, over a class -----------------------------------------------------------------------------------------

def network_pairs(networks: dict[str, dict]) -> list[dict]:
    """Pairs of submissions whose training changed the same network the same way: {"names", "correlation"}."""
    changes = {name: (tuple(map(tuple, data["shapes"])), change_of(data)) for name, data in networks.items() if data}
    pairs = []
    for (first, (shapes_a, a)), (second, (shapes_b, b)) in itertools.combinations(sorted(changes.items()), 2):
        if shapes_a != shapes_b or not a.any() or not b.any():
            continue
        correlation = float(np.corrcoef(a, b)[0, 1])
        if correlation >= NEAR_IDENTICAL:
            pairs.append({"names": [first, second], "correlation": correlation})
    return sorted(pairs, key=lambda pair: -pair["correlation"])


def code_pairs(paths: dict[str, str], template: str | os.PathLike | None, findings: dict | None = None,
               roots: dict[str, str] | None = None) -> list[dict]:
    """Pairs of submissions whose code is unusually similar, the template's own code left out (copydetect):
    {"names", "similarity": (share of the first's tokens in the second, and the reverse)}. Each is read as
    source_signs reads it (a notebook by its code cells, within the bounds, no link out of its submission:
    ``roots``, each one's folder where it is one); ``findings``, if given, receives by name why one was not
    compared, and under "" what cut the class's comparison at PAIRS_SECONDS."""
    import copydetect

    notes = findings if findings is not None else {}
    deadline = time.monotonic() + PAIRS_SECONDS
    boilerplate = None
    if template is not None and os.path.exists(template):
        boilerplate = np.array(sorted(copydetect.CodeFingerprint(str(template), 25, 1).hashes))
    prints = fingerprints(paths, roots or {}, boilerplate, deadline, notes)
    pairs, compared, total = [], 0, len(prints) * (len(prints) - 1) // 2
    for (first, a), (second, b) in itertools.combinations(prints.items(), 2):
        if time.monotonic() > deadline:
            notes.setdefault("", []).append(source.finding("time", f"similar code: the comparison was cut at "
                                                                   f"{PAIRS_SECONDS:g} s, after {compared} of "
                                                                   f"{total} pairs"))
            break
        compared += 1
        _overlap, (share_a, share_b), _slices = copydetect.compare_files(a, b)
        if min(share_a, share_b) >= SIMILAR_CODE:
            pairs.append({"names": [first, second], "similarity": [float(share_a), float(share_b)]})
    return sorted(pairs, key=lambda pair: -min(pair["similarity"]))


def fingerprints(paths: dict[str, str], roots: dict[str, str], boilerplate, deadline: float, notes: dict) -> dict:
    """Each comparable submission's copydetect fingerprint, by name; why the others are not compared in ``notes``
    (the source's findings; one file reached by two submissions: a link)."""
    import copydetect

    prints, owners = {}, {}
    for name, path in sorted(paths.items()):
        if time.monotonic() > deadline:
            notes.setdefault("", []).append(source.finding("time", f"similar code: the comparison was cut at "
                                                                   f"{PAIRS_SECONDS:g} s, before {name}'s code "
                                                                   f"was read"))
            break
        read = source.read(path, roots.get(name))
        try:
            if read.comparable:
                source.count(read, min(deadline, time.monotonic() + source.SECONDS))
        except source.Cut:
            read.comparable = False
            read.findings.append(source.finding("time", f"counting the code's tokens was cut at "
                                                        f"{source.SECONDS:g} s: not compared for similar code"))
        if not read.comparable:
            notes.setdefault(name, []).extend(read.findings)
            continue
        if read.identity in owners:  # a link (of a folder, or a hard link), or one path given twice
            owner = owners[read.identity]
            notes.setdefault(name, []).append(source.finding("link", f"the same file as {owner}'s: not compared "
                                                                     f"for similar code"))
            notes.setdefault(owner, []).append(source.finding("link", f"the same file as {name}'s: the two are not "
                                                                      f"paired"))
            continue
        owners[read.identity] = name
        try:
            prints[name] = copydetect.CodeFingerprint("submission.py", 25, 1, boilerplate=boilerplate,
                                                      fp=io.StringIO(read.code))
        except (ValueError, UnicodeError):
            continue
    return prints


def describe_flag(flag: dict) -> str:
    """A flag in words, for the review list: what was seen, where, why it is only a suspicion, and how far the
    network moved (``moved``: lineage.moved_record, beside the round's other steps)."""
    if flag.get("kind") == "source":
        where = f"cell {flag['cell']} line {flag['line']}" if flag.get("cell") is not None else f"line {flag['line']}"
        return f"{where} {flag['sign']}: `{flag['text']}`"
    if flag.get("kind") == "reading":
        return f"reading the source: {flag['why']}"
    moved = movement_words(flag["moved"]) if isinstance(flag.get("moved"), dict) else ""
    return flag_words(flag) + (f". {moved}" if moved else "")


def flag_words(flag: dict) -> str:
    """A network flag in words (describe_flag), its movement left out."""
    share = flag.get("share")
    when = f"round {flag['round']}, " if flag.get("round") is not None else ""
    if share is None and flag.get("z") is None and flag.get("kind") != "replaced":
        return f"{flag.get('check', '?')}: {when}{flag.get('where')}: {flag.get('why')}"
    kept = "a changed architecture" if share is None else f"keeps {max(share, 0.0):.0%} of the network before it"
    if flag.get("kind") == "replaced" and flag.get("grown") is not None:
        return f"{flag['check']}: {when}{flag['where']}: a layer grew {flag['grown']:g} times in one step that no " \
               "episodes vouch for (a suspicion for a person: a controller added with set_weights or assign, or a " \
               "very large honest step; points kept)"
    if flag.get("kind") == "replaced":
        return f"{flag['check']}: {when}{flag['where']}: {kept}, and is pulled toward other weights (a suspicion " \
               "for a person: set_weights, load_weights or assign, or a very large honest step; points kept)"
    return f"{flag.get('check', '?')}: {when}{flag.get('where')}: {flag.get('why')} ({kept})"


def movement_words(moved: dict) -> str:
    """How far and where a flagged step moved the network, beside its round's other steps, in words:
    "Moved (|W'-W|/|W|): hidden kernel 2.3× (the round's 4 other steps: 0.02-0.08×), ..."; for a flag about a whole
    round, the range its steps moved each part."""
    others, count = moved.get("others") or {}, moved.get("other_steps", 0)

    def span(part: str) -> str:
        least, most = others[part]
        return f"{_figure(least)}×" if least == most else f"{_figure(least)}–{_figure(most)}×"

    step = moved.get("step")
    if step is None:
        if not others:
            return ""
        return (f"The round's {count} step{'s' if count != 1 else ''} moved (|W'−W|/|W|): "
                + ", ".join(f"{part} {span(part)}" for part in others))
    parts = []
    for number, move in enumerate(step):
        size = f"{_figure(move['moved'])} from 0" if move.get("from_zero") else f"{_figure(move['moved'])}×"
        if move["part"] in others:
            label = f"the round's {count} other step{'s' if count != 1 else ''}: " if number == 0 else ""
            size += f" ({label}{span(move['part'])})"
        parts.append(f"{move['part']} {size}")
    alone = "" if count else " (the round's only step)"
    return "Moved (|W'−W|/|W|): " + ", ".join(parts) + alone


def _figure(value: float) -> str:
    """A movement to two figures, without an exponent for the sizes a step has."""
    return f"{value:.0f}" if value >= 10 else f"{value:.2g}"
