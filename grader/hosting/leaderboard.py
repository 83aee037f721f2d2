"""A leaderboard students opt into, anonymously: the iterations a design needed under the grader's settings and the
evaluation's mean, when the instructor asks for it (``--leaderboard``).

Three places show it. Gradescope's results.json takes a top-level
``leaderboard``, a list of ``{"name", "value", "order"}`` (its autograder
docs, "Leaderboards": ``order`` is "desc" by default, "asc" where less is
better), and shows it under the pseudonym each student chooses
(``entries``). A batch's class report says where each submission stands, and
writes the class's values, no names, to PATH-leaderboard.json (``class_values``),
which Classroom 50's autograder can be given (``python -m grader classroom50
--leaderboard``) to tell each student where their run stands among the class's
(``standing``), in the submission's Release.
"""

from __future__ import annotations

from grader.markup import markdown_cell

ITERATIONS = "Iterations to solve"
"""The first quantity: the grader's iterations to the first check-up that passed (fewer ranks higher)."""
EVALUATION = "Evaluation mean"
"""The second: the evaluation's mean over its episodes (higher ranks higher)."""
NOT_SOLVED = "not solved"
"""Gradescope's value of the iterations where no check-up passed (a value may be text: its docs show "*****")."""
SCHEMA = "cartpole-kit/leaderboard/v1"


def entries(design: dict) -> list[dict]:
    """results.json's ``leaderboard`` for one grade (``grader.evidence.design``'s record of it)."""
    iterations = (design or {}).get("iterations_to_solve")
    evaluation = (design or {}).get("evaluation") or {}
    mean = evaluation.get("mean")
    return [{"name": ITERATIONS, "value": iterations if iterations is not None else NOT_SOLVED, "order": "asc"},
            {"name": EVALUATION, "value": round(float(mean), 1) if mean is not None else 0.0, "order": "desc"}]


def class_values(designs: list[dict]) -> dict:
    """The class's values, no names and in no one's order (sorted): what a student's run is placed among."""
    iterations = sorted(d["iterations_to_solve"] for d in designs if d and d.get("iterations_to_solve") is not None)
    means = sorted(round(float(d["evaluation"]["mean"]), 1) for d in designs
                   if d and (d.get("evaluation") or {}).get("mean") is not None)
    return {"schema": SCHEMA, "submissions": len(designs), "iterations_to_solve": iterations,
            "evaluation_means": means}


def ordinal(number: int) -> str:
    """1st, 2nd, 3rd, 4th, 11th, 12th, 13th, 21st."""
    suffix = "th" if 10 <= number % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(number % 10, "th")
    return f"{number}{suffix}"


def _place(value: float, others: list[float], fewer_is_better: bool) -> tuple[int, int]:
    """(rank, how many share the value): 1 + those strictly better; ties share a rank."""
    better = sum(1 for other in others if (other < value if fewer_is_better else other > value))
    return better + 1, sum(1 for other in others if other == value)


def standing(design: dict, values: dict, own_included: bool = True) -> list[str]:
    """Where one grade stands among the class's values, in words: "your 12 iterations: 5th fastest of 23
    submissions". ``own_included``: whether the values hold this grade already (a batch's do; Classroom 50's run
    is placed among the class's graded before)."""
    total = int(values.get("submissions", 0)) + (0 if own_included else 1)
    lines = []
    iterations = (design or {}).get("iterations_to_solve")
    known = list(values.get("iterations_to_solve", []))
    if iterations is not None:
        rank, ties = _place(iterations, known if own_included else [*known, iterations], True)
        lines.append(f"your {iterations} iterations to solve: {ordinal(rank)} fastest of {total} submissions"
                     + (f" (tied with {ties - 1} more)" if ties > 1 else ""))
    else:
        lines.append(f"no check-up passed, so no iterations to solve: {len(known)} of {total} submissions passed one")
    mean = ((design or {}).get("evaluation") or {}).get("mean")
    if mean is not None:
        mean = round(float(mean), 1)
        means = list(values.get("evaluation_means", []))
        rank, ties = _place(mean, means if own_included else [*means, mean], False)
        lines.append(f"your evaluation mean {mean:g}: {ordinal(rank)} highest of {total} submissions"
                     + (f" (tied with {ties - 1} more)" if ties > 1 else ""))
    return lines


def markdown(entries_in_order: list[dict], values: dict) -> list[str]:
    """The class report's leaderboard: each submission's standing, by its label (anonymous unless --names)."""
    lines = ["", "## Leaderboard", "",
             "Where each submission stands among the class's (ties share a place); each student can be told theirs "
             "without anyone's name.", "", "| submission | standing |", "|---|---|"]
    for entry in entries_in_order:
        lines.append(f"| {markdown_cell(entry['label'])} | "
                     f"{markdown_cell('; '.join(standing(entry['design'], values)))} |")
    return lines
