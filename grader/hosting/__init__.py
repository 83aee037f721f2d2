"""The hosting platforms and the class: Gradescope, Classroom 50, plain GitHub Actions, the students' hand-out,
a class graded as a batch and its report.

It drives the grader from outside (the engine, the report, the registry); nothing of the grader imports it but the
command line (tests/unit/test_architecture.py).
"""
