"""The evidence about learning: whether the networks train() hands over were learned, the statistics behind the
grader's tolerances, and what course staff review beside the scores (flags, similar pairs).

It reads what the checks recorded and may import neither ``grader.checks`` nor ``grader.hosting``
(tests/unit/test_architecture.py).
"""
