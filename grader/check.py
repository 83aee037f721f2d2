"""What every check is made of, on the grader's side: its result, its context, its messages.

A check (one module in ``grader/checks/``) is a ``Check``: an id, points, a
one-line summary, the method it grades, the function that grades it in the
grader's process, and the operations that function asks the submission's
child process to run (see ``grader.child``). The function asks for plain
data with ``call`` and computes every expected value itself.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import time
from typing import Callable

OUTPUT_LIMIT = 1_000_000
"""Characters one method may print before it costs its check."""
GRADE_MARGIN = 120.0
"""Seconds beyond the training budget by which a complete report exists, whatever the submission does."""
BUILT_BARE = "Note"
"""The start of the line that says a check's agent had to be built without the student's __init__."""


@dataclasses.dataclass
class Result:
    id: str
    max_score: float
    score: float = 0.0
    lines: list[str] = dataclasses.field(default_factory=list)
    details: list[str] = dataclasses.field(default_factory=list)
    output: str = ""
    seconds: float = 0.0
    facts: dict = dataclasses.field(default_factory=dict)
    """What the check measured, for the checks after it (not shown in the report)."""

    @property
    def passed(self) -> bool:
        return self.score >= self.max_score

    def fail(self, line: str) -> "Result":
        self.lines.append(line)
        return self


class Context:
    """What the checks of one submission share: its child process, the seed and what was found so far."""

    def __init__(self, sandbox, seed: int, budget: float, verbose: bool, progress: Callable[[str], None],
                 checks: list[Check] | tuple = ()):
        self.sandbox = sandbox
        self.seed = seed
        self.budget = budget
        self.verbose = verbose
        self.progress = progress
        self.description: dict = {}
        self.results: dict[str, Result] = {}
        self.checks = list(checks)
        """Every registered check, so that a check can name another one."""
        self.networks: dict = {}
        """What train and solved keep of the networks they played (grader/checks/training.py)."""

    def remaining(self) -> float:
        """Seconds left before the grade's deadline, the sandbox's (infinite without one)."""
        deadline = getattr(self.sandbox, "deadline", None)
        return float("inf") if deadline is None else deadline - time.monotonic()

    def derived_seed(self, purpose: str) -> int:
        """A seed for one purpose, fixed by the grader's seed: same seed, same report."""
        return derive_seed(self.seed, purpose)


SHORT_SECRET_BITS = 100
"""A secret seed of fewer bits is short: ``secrets.randbits(128)`` gives fewer with a chance of 2**-28."""


@functools.lru_cache(maxsize=64)
def seed_key(seed: int) -> bytes:
    """The grader's seed stretched by scrypt (16 MB, about 0.05 s, once per seed and process).

    Every seed the grader derives is a hash of this key: a submission that
    sees one (its own seed, an env's first observation) and tries to find the
    grader's seed from it pays an scrypt per guess, not a SHA-256 (2**31
    guesses: years of a core, against 45 minutes before). A 128-bit secret
    is out of reach either way; a short one only slower to find.
    """
    return hashlib.scrypt(str(int(seed)).encode(), salt=b"grader seed key", n=2**14, r=8, p=1, dklen=32)


def derive_seed(seed: int, purpose: str) -> int:
    """A 32-bit seed for one purpose from the grader's seed; it tells nothing of the grader's seed (SHA-256 of
    the seed's scrypt key, ``seed_key``)."""
    digest = hashlib.sha256(seed_key(seed) + b":" + purpose.encode()).digest()
    return int.from_bytes(digest[:4], "little")


def seed_for_child(seed: int) -> int:
    """The submission's process's own seed: 128 bits, derived like ``derive_seed``."""
    digest = hashlib.sha256(seed_key(seed) + b":child process").digest()
    return int.from_bytes(digest[:16], "little")


def short_secret(seed: int) -> str | None:
    """A warning when a secret seed is short enough to guess, or None."""
    bits = abs(int(seed)).bit_length()
    if bits >= SHORT_SECRET_BITS:
        return None
    return (f"the secret seed has only {bits} bits: a submission that learns one seed derived from it can search "
            "for it offline; use 128 random bits (python -c \"import secrets; print(secrets.randbits(128))\").")


@dataclasses.dataclass(frozen=True)
class Check:
    """One entry of the report; registered once, in ``grader.registry.CHECKS``."""

    id: str
    points: float
    summary: str
    method: str | None
    """The contract's method it grades (None: it grades the file as a whole)."""
    function: Callable[[Context, Result], None]
    operations: tuple[Callable, ...] = ()
    """What ``function`` may ask the child to run: the registry's table of operations is made of these."""
    slow: bool = False
    """Left out by --quick; run in a second child, alongside the others, when the cores allow."""
    precondition: Callable[[Context], str | None] | None = None
    """Why the check cannot run for what earlier checks found (then it is not attempted), or None."""
    depends_on: tuple[str, ...] = ()
    """The contract's methods it runs through: when it falls short and one of them fails its own check, the
    report says to fix that one first."""
    training_time: float | None = 0.0
    """Seconds of training it may take beyond GRADE_MARGIN; None: the --budget (see ``time_limit``)."""


def time_limit(checks, budget: float) -> float:
    """Seconds by which the report of these checks exists, whatever the submission does.

    GRADE_MARGIN plus the --budget when a selected check trains for the
    budget (solved), else plus the longest fixed training of the selected
    checks (train's rounds): one check alone, as a Classroom step runs it,
    is bounded by its own needs, not by the budget of a check it does not run.
    """
    trains = [check.training_time for check in checks]
    if any(seconds is None for seconds in trains):
        return GRADE_MARGIN + budget
    return GRADE_MARGIN + max(trains, default=0.0)


# -- messages -------------------------------------------------------------

HINTS = [
    ("too many values to unpack (expected 4)",
     "old gym API: gymnasium's env.step() returns 5 values: observation, reward, terminated, truncated, info"),
    ("not enough values to unpack (expected 5",
     "env.step() returns 5 values (observation, reward, terminated, truncated, info); env.reset() returns 2"),
    ("'tuple' object has no attribute",
     "old gym API: gymnasium's env.reset() returns (observation, info); write observation, info = env.reset()"),
    ("probabilities do not sum to 1",
     "np.random.choice rejects float32 probabilities: cast to float64 first, then divide by their sum"),
    ("invalid value for `units`",
     "Dense(units=...) got a numpy.int64 (env.action_space.n is one): pass int(...)"),
    ("Received an invalid value for",
     "Keras wants plain Python ints for sizes: wrap env.action_space.n and shape[0] in int()"),
    ("missing 1 required positional argument",
     "the contract's signatures are fixed: Agent(env) and the methods' arguments as in the template"),
    ("must have the same rank",
     "the loss and the labels do not match: sparse_categorical_crossentropy takes integer labels (M,), "
     "categorical_crossentropy one-hot labels (M, actions); filter_episodes' y_train must suit the model's loss"),
    ("before calling env.reset()",
     "reset the env at the start of every episode: observation, info = self.env.reset()"),
    ("Cannot call env.step() before calling env.reset()",
     "reset the env at the start of every episode: observation, info = self.env.reset()"),
    ("Argument(s) not recognized: {'lr'",
     "Keras 3 calls it learning_rate: keras.optimizers.Adam(learning_rate=0.01); lr= is the name of older "
     "tutorials"),
    ("name 'env' is not defined",
     "use self.env, the env your agent was given: the grader gives every agent its own env through Agent(env), "
     "and a global env exists only when your file runs as a script"),
]


def has_todo(ctx: Context, method: str) -> bool:
    return bool(ctx.description.get("methods", {}).get(method, {}).get("todo"))


def explain_error(outcome, call_text: str, ctx: Context, method: str | None) -> list[str]:
    """Lines that say what the call did instead of returning, with a hint for the known mistakes."""
    error = outcome.error or {}
    kind = error.get("kind")
    message = error.get("message", "")
    if kind == "not_implemented":
        return [f"{call_text}: not implemented yet (it raises NotImplementedError): fill in its TODO(student)."]
    if kind == "grader":
        return [f"{call_text}: the grader could not run this check ({message}); please tell your lecturer."]
    if kind == "import":
        load_error = (ctx.sandbox.load or {}).get("error", {})
        return [f"{call_text}: not graded, the file could not be imported: {load_error.get('message', '')}"]
    if kind == "timeout":
        lines = [f"{call_text} {message}: an endless loop, or far too slow? A while loop must end when "
                 "step() returns terminated or truncated."]
    elif kind in ("died", "memory"):
        lines = [f"{call_text}: {message}"]
    elif kind == "interrupted":
        lines = [f"{call_text}: not finished, grading was interrupted"]
    elif kind == "deadline":
        return [f"{call_text}: not finished: {message}."]
    elif kind == "exit":
        lines = [f"{call_text} called {message}: a method returns its result; it must never end the program."]
    elif kind == "input":
        lines = [f"{call_text} called input(): there is no keyboard when grading; remove the input() call."]
    elif kind == "env":
        lines = [f"{call_text}: the env refused a call: {message}"]
    else:
        lines = [f"{call_text} raised {error.get('type', 'an error')}: {message}"]
    hint = next((hint for needle, hint in HINTS if needle in message), None) or attribute_hint(error)
    if hint:
        lines.append("Hint: " + hint)
    if error.get("traceback"):
        lines.append("Your code, where it happened:\n" + error["traceback"].rstrip())
    first = fix_first(ctx, error, method)
    if first:
        lines.append(first)
    if method and has_todo(ctx, method):
        lines.append(f"(Agent.{method} still has its TODO(student) marker.)")
    return lines


CONTRACT_ATTRIBUTES = ("env", "observations", "actions", "model")
"""What the contract says an agent has (besides its methods): the grader sets these on the agent it checks."""


def attribute_hint(error: dict) -> str | None:
    """For an AttributeError on the agent for a name the contract does not define: why, and what to do."""
    attribute = error.get("attribute") or {}
    name = attribute.get("name", "")
    if "Agent" not in attribute.get("of", []) or not name or name in CONTRACT_ATTRIBUTES:
        return None
    return (f"self.{name} is not one of the contract's names (self.env, self.observations, self.actions, "
            "self.model). Each method is checked on the agent your own __init__ built, with the grader's env, "
            f"sizes and model put in place: set self.{name} in __init__ (or use the contract's name), not in "
            "another method.")


def own_results(ctx: Context, methods, besides: Check | None = None):
    """(method, its check, the result) for each of ``methods`` whose own check is graded already, in that order."""
    for function in methods:
        for other in ctx.checks:
            result = ctx.results.get(other.id)
            if other is not besides and other.method == function and result is not None:
                yield function, other, result


def failing_before(ctx: Context, check: Check) -> str | None:
    """'... fix X first' for the first method ``check`` depends on (the template's order) whose own check fails."""
    for function, other, result in own_results(ctx, check.depends_on, besides=check):
        if not result.passed:
            return (f"{function} fails its own check ({other.id}, above), and {check.id} runs through it: "
                    f"fix {function} first.")
    return None


def hangs(ctx: Context, check: Check) -> str | None:
    """The first method ``check`` runs through whose own check found an endless loop (it timed out)."""
    for function, _other, result in own_results(ctx, check.depends_on, besides=check):
        if any("did not finish within" in line for line in result.lines):
            return function
    return None


def fix_first(ctx: Context, error: dict, method: str | None) -> str | None:
    """When the error happened inside another method of the contract whose own check fails: fix that one first."""
    inner_first = [function for function in reversed(error.get("functions", [])) if function != method]
    for function, other, result in own_results(ctx, inner_first):
        if not result.passed:
            return (f"It went wrong inside {function}, which fails its own check ({other.id}, above): "
                    f"fix {function} first.")
    return None


def call(ctx: Context, result: Result, operation: Callable, arguments: dict, timeout: float, what: str,
         method: str | None, envs: dict | None = None):
    """Run ``operation`` in the child; on failure write why into result and return None, else the Outcome."""
    outcome = ctx.sandbox.call(operation, arguments, timeout=timeout, envs=envs)
    if outcome.output:
        result.output += outcome.output
    if outcome.init_failure and not any(line.startswith(BUILT_BARE) for line in result.lines):
        failure = outcome.init_failure
        result.lines.append(f"{BUILT_BARE}: Agent(env) raised {failure.get('type')}: {failure.get('message')}, so "
                            "this check ran on an agent built without your __init__ (the init check says more).")
    if outcome.output_chars > OUTPUT_LIMIT:
        result.fail(f"{what} printed {outcome.output_chars:,} characters (the limit is {OUTPUT_LIMIT:,}): "
                    "print a summary line, not every step.")
        return None
    if not outcome.ok:
        for line in explain_error(outcome, what, ctx, method):
            result.fail(line)
        return None
    return outcome


def suggest(ctx: Context, name: str) -> str:
    """" Did you name it X?" for a method the contract names but the Agent lacks, and the methods it has."""
    defined = ctx.description.get("defined", [])
    # build_model for generate_model: the same last word says more than difflib's letters (get_samples)
    close = [m for m in defined if name.rsplit("_", 1)[-1] in m][:1] or difflib.get_close_matches(
        name, defined, n=1, cutoff=0.4)
    found = ", ".join(defined) if defined else "none"
    return (f" Did you name it {close[0]}? " if close else " ") + f"(Agent's methods: {found}.)"
