"""The lecturer's tooling around ``agent_solution.py``: what makes the live run fast and shows it.

- ``lockstep``: an iteration's episodes played side by side on a vector env (the speed);
- ``settings``: every setting of a run, one ``--kebab-case`` flag each, the
  agent's read from its class;
- ``run``: train, evaluate, plot, save/load, GIF, play in a window;
- ``plots``: the sweep's comparison (the learning curve is ``kitcore.plots``');
- ``sweep``: every combination of settings over several seeds;
- ``command_line``: ``python agent_solution.py [sweep]``, the run or the sweep.

The lecture itself, the ``Agent``, stays in ``agent_solution.py``; these
modules take its class as an argument and never change it. They share only
``kitcore`` with the grader, and never import it (``tests/unit/test_architecture.py``).
"""
