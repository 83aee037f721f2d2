"""The kit's grader: ``python -m grader [PATH ...]`` grades agents method by method.

It knows the contract (README, "The contract") and checks behaviour; it holds
no solution. Student code runs only in a child process (``grader.worker``).
"""
