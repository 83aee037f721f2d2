"""What every check is made of, on the grader's side: its result, its context, its messages.

A check (one module in ``grader/checks/``) is a ``Check``: an id, points, a
one-line summary, the method it grades, the function that grades it in the
grader's process, and the operations that function asks the submission's
child process to run (see ``grader.sandbox.child``). The function asks for plain
data with ``call`` and computes every expected value itself.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import time
from typing import Callable

from grader.messages import Messages, Said, code, hint, note
from grader.seed import GraderSeed, as_grader_seed

OUTPUT_LIMIT = 1_000_000
"""Characters one method may print before it costs its check."""
GRADE_MARGIN = 120.0
"""Seconds beyond the training budget by which a complete report exists, whatever the submission does."""


@dataclasses.dataclass
class Result:
    id: str
    max_score: float
    score: float = 0.0
    said: list[Said] = dataclasses.field(default_factory=list)
    """What the report tells the student, by message id and values (grader.messages), in order."""
    details: list[str] = dataclasses.field(default_factory=list)
    output: str = ""
    seconds: float = 0.0
    facts: dict = dataclasses.field(default_factory=dict)
    """What the check measured, for the checks after it (not shown in the report)."""

    @property
    def passed(self) -> bool:
        return self.score >= self.max_score

    @property
    def lines(self) -> tuple[str, ...]:
        """The report's lines of what was said (read-only: say more with ``fail``)."""
        return tuple(said.line for said in self.said)

    def fail(self, *said: Said) -> "Result":
        """Record what was said (a problem, its hint, a note...), in the report's order."""
        for item in said:
            if not isinstance(item, Said):
                raise TypeError(f"Result.fail takes a message said (grader.messages), got {type(item).__name__}")
            self.said.append(item)
        return self

    def has(self, *ids: str) -> bool:
        """Whether any of these messages was said."""
        return any(said.id in ids for said in self.said)

    def first(self, *kinds: str) -> Said | None:
        """The first message said of these kinds."""
        return next((said for said in self.said if said.kind in kinds), None)


class Context:
    """What the checks of one submission share: its child process, the seed and what was found so far."""

    def __init__(self, sandbox, seed: GraderSeed | int, budget: float, verbose: bool, progress: Callable[[str], None],
                 checks: list[Check] | tuple = ()):
        self.sandbox = sandbox
        self.seed = as_grader_seed(seed)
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
        return self.seed.derived(purpose)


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
    precondition: Callable[[Context], Said | None] | None = None
    """Why the check cannot run for what earlier checks found (then it is not attempted), or None."""
    depends_on: tuple[str, ...] = ()
    """The contract's methods it runs through: when it falls short and one of them fails its own check, the
    report says to fix that one first."""
    training_time: float | None = 0.0
    """Seconds of training it may take beyond GRADE_MARGIN; None: the --budget (see ``time_limit``)."""
    messages: Messages | None = None
    """What it can say (its module's table), for ``--list-messages`` and the tests."""
    budget_share: float = 1.0
    """Its share of the --budget, beside the other selected checks that train for the budget (training_time None)."""
    plays_network: bool = False
    """It plays the agent's network in the grader's rebuild process (``grader.sandbox.network``): the engine starts that
    process once a method it depends on passes its check, so its start overlaps the checks between."""
    afterwards: Callable[[Result, dict[str, "Result"]], None] | None = None
    """What it says once it is done, beside the results of the checks before it (train and solved: how they played,
    beside what the get_action check found); the engine calls it before printing its block."""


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

ERRORS = Messages(
    "error",
    not_implemented="{call}: not implemented yet (it raises NotImplementedError): fill in its TODO(student).",
    grader="{call}: the grader could not run this check ({message}); please tell your lecturer.",
    not_imported="{call}: not graded, the file could not be imported: {message}",
    timeout="{call} {message}: an endless loop, or far too slow? A while loop must end when step() returns "
            "terminated or truncated.",
    died="{call}: {message}",
    interrupted="{call}: not finished, grading was interrupted",
    deadline="{call}: not finished: {message}.",
    exit="{call} called {message}: a method returns its result; it must never end the program.",
    input="{call} called input(): there is no keyboard when grading; remove the input() call.",
    env="{call}: the env refused a call: {message}",
    raised="{call} raised {type}: {message}",
    traceback=code("Your code, where it happened:\n{traceback}"),
    fix_first="It went wrong inside {method}, which fails its own check ({check}, above): fix {method} first.",
    depends_on_failing="{method} fails its own check ({check}, above), and {this} runs through it: fix {method} "
                       "first.",
    todo_marker=note("(Agent.{method} still has its TODO(student) marker.)"),
    built_bare=note("Note: Agent(env) raised {type}: {message}, so this check ran on an agent built without your "
                    "__init__ (the init check says more)."),
    printed_too_much="{call} printed {chars:,} characters (the limit is {limit:,}): print a summary line, not every "
                     "step.",
    crashed="the grader could not finish this check ({type}: {message}); please tell your lecturer.",
    grader_traceback=code("{traceback}"),
    no_method="Agent has no method {method}; the contract names it {method}.{suggestion}",
    old_gym_step=hint("old gym API: gymnasium's env.step() returns 5 values: observation, reward, terminated, "
                      "truncated, info"),
    step_five_values=hint("env.step() returns 5 values (observation, reward, terminated, truncated, info); "
                          "env.reset() returns 2"),
    old_gym_reset=hint("old gym API: gymnasium's env.reset() returns (observation, info); write observation, info = "
                       "env.reset()"),
    float32_probabilities=hint("np.random.choice rejects float32 probabilities: cast to float64 first, then divide "
                               "by their sum"),
    int64_units=hint("Dense(units=...) got a numpy.int64 (env.action_space.n is one): pass int(...)"),
    plain_ints=hint("Keras wants plain Python ints for sizes: wrap env.action_space.n and shape[0] in int()"),
    call_arguments=hint("your line {line!r} calls {method} with the wrong arguments: the contract's is "
                        "{signature}"),
    fixed_signatures=hint("the contract's signatures are fixed: Agent(env) and the methods' arguments as in the "
                          "template"),
    contract_signature=hint("the grader calls {method} by the contract's argument names, and yours has no "
                            "{argument!r}: define it as {definition}"),
    loss_and_labels=hint("the loss and the labels do not match: sparse_categorical_crossentropy takes integer "
                         "labels (M,), categorical_crossentropy one-hot labels (M, actions); filter_episodes' "
                         "y_train must suit the model's loss"),
    reset_first=hint("reset the env at the start of every episode: observation, info = self.env.reset()"),
    adam_lr=hint("Keras 3 calls it learning_rate: keras.optimizers.Adam(learning_rate=0.01); lr= is the name of "
                 "older tutorials"),
    global_env=hint("use self.env, the env your agent was given: the grader gives every agent its own env through "
                    "Agent(env), and a global env exists only when your file runs as a script"),
    not_a_contract_name=hint("self.{name} is not one of the contract's names (self.env, self.observations, "
                             "self.actions, self.model). Each method is checked on the agent your own __init__ "
                             "built, with the grader's env, sizes and model put in place: set self.{name} in "
                             "__init__ (or use the contract's name), not in another method."),
)
"""What a call into the submission did instead of returning, and the hints for the known mistakes."""

STOPPED = ("error.timeout", "error.deadline")
"""The messages that say a call did not return in time."""
DID_NOT_RUN = ("error.raised", "error.not-implemented", "error.timeout", "error.deadline", "error.died",
               "error.exit", "error.input", "error.env", "error.not-imported", "error.crashed", "error.grader",
               "error.interrupted")
"""The messages that say a call into the submission did not return a value."""

HINTS = [
    ("too many values to unpack (expected 4)", ERRORS.old_gym_step),
    ("not enough values to unpack (expected 5", ERRORS.step_five_values),
    ("'tuple' object has no attribute", ERRORS.old_gym_reset),
    ("probabilities do not sum to 1", ERRORS.float32_probabilities),
    ("invalid value for `units`", ERRORS.int64_units),
    ("Received an invalid value for", ERRORS.plain_ints),
    ("missing 1 required positional argument", ERRORS.fixed_signatures),
    ("must have the same rank", ERRORS.loss_and_labels),
    ("before calling env.reset()", ERRORS.reset_first),
    ("Argument(s) not recognized: {'lr'", ERRORS.adam_lr),
    ("name 'env' is not defined", ERRORS.global_env),
]
"""(a piece of the exception's own message, the hint for it): the library's words are read, never the grader's."""

_BY_KIND = {"not_implemented": ERRORS.not_implemented, "timeout": ERRORS.timeout, "died": ERRORS.died,
            "memory": ERRORS.died, "interrupted": ERRORS.interrupted,
            "deadline": ERRORS.deadline, "exit": ERRORS.exit, "input": ERRORS.input, "env": ERRORS.env}
"""The message for each kind of error the child or the sandbox reports (grader.sandbox.child.describe_error,
grader.sandbox.runner); any other kind is 'raised'."""
_ALONE = ("not_implemented", "deadline")
"""Kinds whose message says all: no hint, no traceback."""


def has_todo(ctx: Context, method: str) -> bool:
    return bool(ctx.description.get("methods", {}).get(method, {}).get("todo"))


def explain_error(outcome, call_text: str, ctx: Context, method: str | None) -> list[Said]:
    """What the call did instead of returning, with a hint for the known mistakes."""
    error = outcome.error or {}
    kind = error.get("kind")
    message = error.get("message", "")
    if kind == "grader":
        return [ERRORS.grader(call=call_text, message=message)]
    if kind == "import":
        load_error = (ctx.sandbox.load or {}).get("error", {})
        return [ERRORS.not_imported(call=call_text, message=load_error.get("message", ""))]
    if kind in _BY_KIND:
        said = [_BY_KIND[kind](call=call_text, message=message)]
        if kind in _ALONE:
            return said
    else:
        said = [ERRORS.raised(call=call_text, type=error.get("type", "an error"), message=message)]
    own_call = call_hint(error) or signature_hint(message)
    found = next((found for needle, found in HINTS if needle in message), None)
    if own_call is not None:
        said.append(own_call)
    elif found is not None:
        said.append(found())
    else:
        said += attribute_hint(error)
    if error.get("traceback"):
        said.append(ERRORS.traceback(traceback=error["traceback"].rstrip()))
    first = fix_first(ctx, error, method)
    if first:
        said.append(first)
    if method and has_todo(ctx, method):
        said.append(ERRORS.todo_marker(method=method))
    return said


CONTRACT_CALLS = ("self.generate_model(num_input_dim, num_output_dim)",
                  "self.get_action(observation), with the observation the env returned",
                  "self.get_samples(num_episodes)", "self.filter_episodes(rewards, episodes, percentile)",
                  "self.train(percentile, num_iterations, num_episodes)", "self.play(num_episodes, render=False)")
SIGNATURES = {call_text[len("self."):call_text.index("(")]: call_text for call_text in CONTRACT_CALLS}
"""How the student's own code calls each method of the contract."""
_WRONG_CALL = re.compile(r"(\w+)\(\) (?:missing \d+ required|takes \d+ positional|got an unexpected keyword)")


def call_hint(error: dict) -> Said | None:
    """For a TypeError raised where the student's own line calls a method of the contract with the wrong arguments
    (not where the grader calls it): that line and the contract's call."""
    found = _WRONG_CALL.search(error.get("message", ""))
    line = error.get("line", "")
    if found is None or found.group(1) not in SIGNATURES or f"{found.group(1)}(" not in line:
        return None
    return ERRORS.call_arguments(line=line, method=found.group(1), signature=SIGNATURES[found.group(1)])


_UNEXPECTED_NAME = re.compile(r"(\w+)\(\) got an unexpected keyword argument '(\w+)'")


def signature_hint(message: str) -> Said | None:
    """For a method of the contract defined with other argument names than the contract's (the grader calls
    generate_model(num_input_dim=..., num_output_dim=...)): the contract's definition."""
    found = _UNEXPECTED_NAME.search(message)
    if found is None or found.group(1) not in SIGNATURES:
        return None
    call_text = SIGNATURES[found.group(1)]
    arguments = call_text[call_text.index("(") + 1:call_text.index(")")]
    definition = f"def {found.group(1)}(self, {arguments})"
    return ERRORS.contract_signature(method=found.group(1), argument=found.group(2), definition=definition)


CONTRACT_ATTRIBUTES = ("env", "observations", "actions", "model")
"""What the contract says an agent has (besides its methods): the grader sets these on the agent it checks."""


def attribute_hint(error: dict) -> list[Said]:
    """For an AttributeError on the agent for a name the contract does not define: why, and what to do."""
    attribute = error.get("attribute") or {}
    name = attribute.get("name", "")
    if "Agent" not in attribute.get("of", []) or not name or name in CONTRACT_ATTRIBUTES:
        return []
    return [ERRORS.not_a_contract_name(name=name)]


def own_results(ctx: Context, methods, besides: Check | None = None):
    """(method, its check, the result) for each of ``methods`` whose own check is graded already, in that order."""
    for function in methods:
        for other in ctx.checks:
            result = ctx.results.get(other.id)
            if other is not besides and other.method == function and result is not None:
                yield function, other, result


def failing_before(ctx: Context, check: Check, error: dict | None = None) -> Said | None:
    """'... fix X first' for a method ``check`` depends on whose own check fails.

    Without a traceback of the student's, the first such method in the
    template's order. With one (``error``, as the child described it), only
    a method in whose frame the failure happened or that the failing line
    calls (``x_train, y_train, bound = self.filter_episodes(...)`` unpacking
    its None): a failure of train's own line is train's, whatever else fails.
    """
    methods = check.depends_on
    if error and error.get("functions"):
        line = error.get("line", "")
        methods = [name for name in reversed(error["functions"]) if name in check.depends_on]
        methods += [name for name in check.depends_on if f"{name}(" in line and name not in methods]
    for function, other, result in own_results(ctx, methods, besides=check):
        if not result.passed:
            return ERRORS.depends_on_failing(method=function, check=other.id, this=check.id)
    return None


def hangs(ctx: Context, check: Check) -> str | None:
    """The first method ``check`` runs through whose own check found an endless loop (it timed out)."""
    for function, _other, result in own_results(ctx, check.depends_on, besides=check):
        if result.has("error.timeout"):
            return function
    return None


def fix_first(ctx: Context, error: dict, method: str | None) -> Said | None:
    """When the error happened inside another method of the contract whose own check fails: fix that one first."""
    inner_first = [function for function in reversed(error.get("functions", [])) if function != method]
    for function, other, result in own_results(ctx, inner_first):
        if not result.passed:
            return ERRORS.fix_first(method=function, check=other.id)
    return None


def call(ctx: Context, result: Result, operation: Callable, arguments: dict, timeout: float, what: str,
         method: str | None, envs: dict | None = None):
    """Run ``operation`` in the child; on failure write why into result and return None, else the Outcome."""
    outcome = ctx.sandbox.call(operation, arguments, timeout=timeout, envs=envs)
    if outcome.output:
        result.output += outcome.output
    if outcome.init_failure and not result.has(ERRORS.built_bare.id):
        failure = outcome.init_failure
        result.fail(ERRORS.built_bare(type=failure.get("type"), message=failure.get("message")))
    if outcome.output_chars > OUTPUT_LIMIT:
        result.fail(ERRORS.printed_too_much(call=what, chars=outcome.output_chars, limit=OUTPUT_LIMIT))
        return None
    if not outcome.ok:
        result.fail(*explain_error(outcome, what, ctx, method))
        result.facts.setdefault("error", outcome.error or {})  # where it happened, for 'fix X first'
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
