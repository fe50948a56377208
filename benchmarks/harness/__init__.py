"""The harness: plan a sweep, run each closed loop with the same timer, measure each step's quality.

:mod:`~benchmarks.harness.plan` turns scenarios and ``--set`` into checked runs,
:mod:`~benchmarks.harness.executor` runs them into a results folder,
:mod:`~benchmarks.harness.closed_loop` is the timed loop of one run and
:mod:`~benchmarks.harness.optimum` the tight reference each step is measured against.
"""
