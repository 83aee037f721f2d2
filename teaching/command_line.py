"""``python agent_solution.py [sweep] [flags]``: the lecturer's command line for an agent class."""

from __future__ import annotations

import sys

from teaching.run import ModelFileError, run
from teaching.settings import check_env, parse_settings
from teaching.sweep import sweep_main


def main(agent_class: type, argv: list[str] | None = None) -> int:
    """``python agent_solution.py [sweep] [flags]`` for ``agent_class``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sweep"]:
        return sweep_main(agent_class, argv[1:])
    settings = parse_settings(agent_class, argv)
    problem = check_env(settings.env)
    if problem:
        print(f"agent_solution.py: error: --env: {problem}", file=sys.stderr)
        return 2
    try:
        run(agent_class, settings)
    except ModelFileError as error:
        print(f"agent_solution.py: error: --load: {error}", file=sys.stderr)
        return 2
    return 0
