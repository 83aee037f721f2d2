"""The kit's grader: ``python -m grader [PATH ...]`` grades agents method by method.

It knows the contract (docs/student.md, "The contract") and checks behaviour; it holds
no solution. The rooms (docs/grader.md, "How the grader is built", lists every module):
the top floor decides and shows a verdict (``cli``, ``engine``, ``registry``, ``check``,
``messages``, ``seed``, ``report``, ``plots``, ``notebook``); ``checks/`` holds one module per
check; ``sandbox/`` runs a submission (student code runs only in its child process);
``evidence/`` weighs what the training shows; ``hosting/`` drives the grader for the
platforms and the class.
"""
