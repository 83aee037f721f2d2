"""The kit's grader: ``python -m grader [PATH ...]`` grades agents method by method.

It knows the contract (docs/student.md, "The contract") and checks behaviour; it holds
no solution. The rooms: ``cli`` (arguments, printing), ``engine`` (one
submission: the loop over the checks), ``registry`` (the one list of checks),
``checks/`` (one module per check, both its sides), ``check`` and ``child``
(what a check's two sides are made of), ``sandbox`` and ``worker`` (the
child process, from either end), ``batch``, ``gradescope`` and ``packaging``
(grading a class). Student code runs only in the child process.
"""
