"""The optimal-control problem (built once with CasADi) and the solver backends behind one contract."""

from solvers.base import SOLVERS, SolveResult, Status, available_solvers, make_solver
from solvers.problem import OCP, Limits, ProblemSpec

__all__ = ["OCP", "SOLVERS", "Limits", "ProblemSpec", "SolveResult", "Status", "available_solvers",
           "make_solver"]
