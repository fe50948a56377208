"""The optimal-control problem (built once with CasADi) and the solver backends behind one contract.

Import what you need from the submodules (``solvers.problem.ocp``, ``solvers.base``, ...): this package
itself loads nothing, so that a reader of results (the report) can use ``solvers.errors`` without
importing CasADi or numba.
"""
