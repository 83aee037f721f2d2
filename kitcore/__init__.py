"""What the grader and the lecture's tooling share: the env, the policy's forward pass and sampler, the pictures.

- ``envs``: the kit's env id and ``make_env``;
- ``policy``: a network's action probabilities, computed fast, and actions drawn from them;
- ``sparkline``: a row of values as a line of blocks;
- ``plots``: the one learning-curve plotter, and figures of their own drawn one at a time (thread-safe);
- ``display``: whether a window can open, and frames drawn off-screen;
- ``frames``: frames written as a GIF.

A neutral core: it imports neither ``grader`` nor ``teaching``; both import it,
never each other (``tests/unit/test_architecture.py`` walks the imports).
"""
