"""Interior point (the paper's NMPCIP): IPOPT through CasADi ``nlpsol``.

Warm started from the shifted previous solution (primal only, as every backend), silent.

Status mapping (IPOPT ``return_status``): Solve_Succeeded -> CONVERGED; Solved_To_Acceptable_Level
-> ACCEPTABLE; Maximum_Iterations_Exceeded, Maximum_CpuTime_Exceeded, Maximum_WallTime_Exceeded ->
BUDGET_EXHAUSTED; Search_Direction_Becomes_Too_Small, Feasible_Point_Found -> STALLED;
Infeasible_Problem_Detected -> INFEASIBLE; anything else -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from solvers.base import Status
from solvers.nlpsol.backend import NlpsolBackend, jit_options
from solvers.registry import require


class Ipopt(NlpsolBackend):
    """IPOPT, exact Hessian by default, single shooting by default."""

    name: ClassVar[str] = "ipopt"
    PLUGIN: ClassVar[str] = "ipopt"
    DEFAULTS: ClassVar[Mapping[str, Any]] = {
        "tol": 1e-8,  # IPOPT's default
        "max_iter": 3000,  # IPOPT's default
        "hessian": "exact",  # exact | gauss_newton | limited-memory
        "shooting": "single",
        "linear_solver": "mumps",  # IPOPT's default in the CasADi wheels
        "jit": False,  # CasADi's default: functions evaluated by its virtual machine
        "native": {},  # further ipopt.* options, passed verbatim
    }
    NOTES: ClassVar[str] = "CasADi nlpsol('ipopt'); primal warm start; output silenced"
    #: The accuracy knob a work-precision study sweeps (``run --precision``).
    LADDER: ClassVar[Mapping[str, tuple[Any, ...]]] = {"tol": (1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10)}
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "Solve_Succeeded": Status.CONVERGED,
        "Solved_To_Acceptable_Level": Status.ACCEPTABLE,
        "Maximum_Iterations_Exceeded": Status.BUDGET_EXHAUSTED,
        "Maximum_CpuTime_Exceeded": Status.BUDGET_EXHAUSTED,
        "Maximum_WallTime_Exceeded": Status.BUDGET_EXHAUSTED,
        "Search_Direction_Becomes_Too_Small": Status.STALLED,
        "Feasible_Point_Found": Status.STALLED,
        "Infeasible_Problem_Detected": Status.INFEASIBLE,
    }

    @classmethod
    def check_options(cls, o: Mapping[str, Any]) -> None:
        super().check_options(o)
        require(o["tol"] > 0, f"ipopt.tol must be > 0, got {o['tol']}")
        require(
            o["hessian"] in ("exact", "gauss_newton", "limited-memory"),
            f"ipopt.hessian must be exact, gauss_newton or limited-memory, got {o['hessian']!r}",
        )

    def native(self, nlp: dict) -> dict[str, Any]:
        o = self.options
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "record_time": True,
        }
        if o["tol"] != 1e-8:
            opts["ipopt.tol"] = o["tol"]
        if o["max_iter"] != 3000:
            opts["ipopt.max_iter"] = o["max_iter"]
        if o["linear_solver"] != "mumps":
            opts["ipopt.linear_solver"] = o["linear_solver"]
        if o["hessian"] == "gauss_newton":
            from solvers.problem.ocp import OCP

            opts["hess_lag"] = OCP.gauss_newton_hessian(nlp, upper=True)
        elif o["hessian"] == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        opts.update(jit_options(o["jit"]))
        opts.update({f"ipopt.{k}": v for k, v in o["native"].items()})
        return opts
