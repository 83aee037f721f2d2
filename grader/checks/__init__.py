"""One module per check: the grader's side (``check_*``) and the child's operations, side by side.

Each module ends with its ``CHECK``; ``grader.registry`` finds them (every module here
that defines one) and puts them in report order. Three modules are not checks but what ``train`` and ``solved``
share: ``training`` (settings, messages, the outcome, the grader's episodes), ``rounds`` (training in rounds) and
``trainee`` (the child's side of it). Checks never import ``grader.hosting``, the report or the engine.
"""

CONTRACT_METHODS = ("__init__", "generate_model", "get_action", "get_samples", "filter_episodes", "train", "play")
"""The contract's methods in the template's order: the report's order of the checks that grade them."""
