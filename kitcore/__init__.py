"""What the grader and the lecture's tooling share: the env, the policy's forward pass and sampler, the pictures.

A neutral core: it imports neither ``grader`` nor ``teaching``; both import it,
never each other (``tests/unit/test_architecture.py`` walks the imports).
"""
