"""What course staff review beside the scores: flags with their evidence, and pairs of submissions that look alike.

Nothing here costs points. A flag is a reason for a person to read a
submission: a network the grader could not call learned nor replaced
(grader.evidence.lineage), or a sign in the source that weights came from somewhere
else than training, or that the code looks at the grader. Pairs are
submissions whose code is unusually similar once the template's own lines
are left out (copydetect's winnowing fingerprints, as MOSS computes them),
or whose training changed the same network in the same way.

Flags are for staff: they go into the results' ``extra_data`` (which
Gradescope does not show students) and the class report's review list,
never into a student's report.
"""

from __future__ import annotations

import ast
import base64
import itertools
import os
from pathlib import Path

import numpy as np

from grader.evidence import lineage

SIGNS = {
    "sets weights": ("set_weights", "load_weights", "load_model", "load_state_dict"),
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
TEMPLATE = Path(__file__).resolve().parents[2] / "agent_template.py"
"""The starter code, whose lines code_pairs leaves out."""
NETWORK_ENTRIES = 200_000
"""Networks with more weights than this are not kept for comparison (the results stay small)."""


def source_signs(path: str | os.PathLike) -> list[dict]:
    """Signs in a submission's source that weights came from elsewhere than training, or that it looks at the
    grader: {"kind": "source", "sign", "line", "text"}, at most one per line (the template and the solution have
    none: tests/unit/test_review.py)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
        tree = ast.parse(text)
    except (OSError, UnicodeDecodeError, SyntaxError, ValueError):
        return []
    lines = text.splitlines()
    modules = imported_modules(tree)
    docstrings = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Expr)
                  and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)}
    found: dict[int, dict] = {}

    def sign(node: ast.AST, what: str) -> None:
        number = getattr(node, "lineno", 0)
        source = lines[number - 1].strip() if 0 < number <= len(lines) else ""
        if number not in found:
            found[number] = {"kind": "source", "sign": what, "line": number, "text": source[:160]}

    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [alias.name for alias in node.names] + ([node.module] if isinstance(node, ast.ImportFrom)
                                                            and node.module else [])
            for what, listed in SIGN_MODULES.items():
                if any(name.split(".")[0] in listed for name in names):
                    sign(node, what)
        elif isinstance(node, ast.Call):
            name, receiver = call_name(node.func)
            for what, listed in SIGNS.items():
                if name in listed and (what == "sets weights" or receiver in CALL_MODULES.get(what, ())):
                    sign(node, what)
            if name == "setattr" and node.args and root_name(node.args[0]) in modules:
                sign(node, "patches a library")
        elif isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            targets = [item for target in targets for item in (target.elts if isinstance(target, (ast.Tuple, ast.List))
                                                                 else [target])]
            for target in targets:
                if isinstance(target, ast.Attribute) and (root_name(target) in modules or target.attr == "__code__"):
                    sign(node, "patches a library")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings \
                and mentions_grader(node.value):
            sign(node, "names the grader")
        elif isinstance(node, ast.Name) and mentions_grader(node.id):
            sign(node, "names the grader")
        elif isinstance(node, ast.Attribute) and (mentions_grader(node.attr) or node.attr in ("f_back", "f_locals",
                                                                                             "f_globals")):
            sign(node, "names the grader" if mentions_grader(node.attr) else "looks at the stack")
    return [found[number] for number in sorted(found)]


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
        receiver = value.id if isinstance(value, ast.Name) else value.attr if isinstance(value, ast.Attribute) else \
            call_name(value.func)[0] if isinstance(value, ast.Call) else "?"
        return function.attr, receiver
    return "", "?"


def root_name(node: ast.AST) -> str:
    while isinstance(node, (ast.Attribute, ast.Subscript, ast.Call)):
        node = node.value if not isinstance(node, ast.Call) else node.func
    return node.id if isinstance(node, ast.Name) else ""


# -- one submission's review data, in its results -----------------------------------------------------------------

def review_data(results, path: str | None) -> dict:
    """What a grade leaves for the review list: the flags (the checks' and the source's) and the trained network
    (compact), for results.json's extra_data."""
    flags = [flag for result in results for flag in result.facts.get("flags", [])]
    replaced = [{"kind": "replaced", "check": result.id, **result.facts["replaced"]} for result in results
                if result.facts.get("replaced")]
    signs = source_signs(path) if path else []
    data: dict = {"flags": [*replaced, *flags, *signs],
                  "seconds": round(sum(result.facts.get("review_seconds", 0.0) for result in results), 3)}
    trained = next((result.facts["network"] for result in reversed(results) if result.facts.get("network")), None)
    if trained is not None:
        data["network"] = encode_network(trained)
        data["elite_changes"] = [[round(float(change), 5), round(float(mean), 1)]
                                 for change, mean in trained.get("elite_changes", [])]
    return data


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


def code_pairs(paths: dict[str, str], template: str | os.PathLike | None) -> list[dict]:
    """Pairs of submissions whose code is unusually similar, the template's own code left out (copydetect):
    {"names", "similarity": (share of the first's tokens in the second, and the reverse)}."""
    import copydetect

    boilerplate = None
    if template is not None and os.path.exists(template):
        boilerplate = np.array(sorted(copydetect.CodeFingerprint(str(template), 25, 1).hashes))
    prints = {}
    for name, path in sorted(paths.items()):
        try:
            prints[name] = copydetect.CodeFingerprint(str(path), 25, 1, boilerplate=boilerplate)
        except (OSError, UnicodeDecodeError, ValueError):
            continue
    pairs = []
    for (first, a), (second, b) in itertools.combinations(prints.items(), 2):
        _overlap, (share_a, share_b), _slices = copydetect.compare_files(a, b)
        if min(share_a, share_b) >= SIMILAR_CODE:
            pairs.append({"names": [first, second], "similarity": [float(share_a), float(share_b)]})
    return sorted(pairs, key=lambda pair: -min(pair["similarity"]))


def describe_flag(flag: dict) -> str:
    """A flag in words, for the review list."""
    if flag.get("kind") == "source":
        return f"line {flag['line']} {flag['sign']}: `{flag['text']}`"
    share = flag.get("share")
    if flag.get("kind") == "suspicious" and share is None and flag.get("z") is None:
        return f"{flag.get('check', '?')}: {flag.get('where')}: {flag.get('why')}"
    kept = "a changed architecture" if share is None else f"keeps {max(share, 0.0):.0%} of the network before it"
    if flag.get("kind") == "replaced":
        return f"{flag['check']}: weights put in place of the network (points withheld): round {flag['round']}, " \
               f"{flag['where']}, {kept}"
    return f"{flag.get('check', '?')}: round {flag.get('round')}, {flag.get('where')}: {flag.get('why')} ({kept})"
