"""One module per check: the grader's side (``check_*``) and the child's operations, side by side.

Each module ends with its ``CHECK``; ``grader.registry`` lists them in report
order. ``training`` is not a check: what ``train`` and ``solved`` share.
"""
