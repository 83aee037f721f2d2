"""Running a submission: the child process and its time limits, the child's side, the wire between them, the
containment, and the network rebuilt where no student code runs.

It runs what it is handed and may import neither ``grader.checks`` nor ``grader.hosting`` (nor the report, the
engine or the registry): it knows no list of checks and no platform (tests/unit/test_architecture.py).
"""
