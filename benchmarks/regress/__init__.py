"""The timing-regression check: ``measure`` (a short, repeated measurement), ``baseline`` (bands
from many measurements of one tree) and ``check`` (a measurement against a baseline).

Only :mod:`benchmarks.regress.measure` runs solvers; the baseline and the check read results
folders through the store and never import CasADi or numba.
"""

#: The scenarios of the check: the paper's two simulation tables (unconstrained and penalised).
CHECK_SCENARIOS = ("eight", "eight_constrained")
#: The solvers of the check: the paper's three, then the compiled peers in RCPROP's call path.
CHECK_SOLVERS = ("rcprop", "ipopt", "active_set", "gauss_newton", "rti")
#: Seconds of each scenario per repeat: 120 steps at T = 0.05 s, the start-up transient included.
CHECK_DURATION_S = 6.0
#: Timed solves of every step (``measure --repeats``); a step's time is the fastest of them.
CHECK_REPEATS = 9
