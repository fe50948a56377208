"""Robustness studies: one scenario's closed loops over many seeds, as distributions.

:mod:`~benchmarks.report.robust.stats` computes, with pandas and scipy (no matplotlib, no solver),
per solver the RMS distribution, its mean with a bootstrap interval and the failure rate, and per
pair of solvers a paired test over the seeds with Holm's correction.
"""
