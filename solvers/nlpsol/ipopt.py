"""Interior point (the paper's NMPCIP): IPOPT through CasADi ``nlpsol``.

Warm started from the shifted previous solution (primal only, as every backend), silent. Single
shooting, the paper's transcription, unless the problem is so large that the dense exact Hessian
of single shooting is slow to build (``shooting = "auto"``,
:data:`~solvers.nlpsol.backend.SINGLE_MAX_WORK`): multiple shooting there.

Status mapping (IPOPT ``return_status``): Solve_Succeeded -> CONVERGED; Solved_To_Acceptable_Level
-> ACCEPTABLE; Maximum_Iterations_Exceeded, Maximum_CpuTime_Exceeded, Maximum_WallTime_Exceeded ->
BUDGET_EXHAUSTED; Search_Direction_Becomes_Too_Small, Feasible_Point_Found -> STALLED;
Infeasible_Problem_Detected -> INFEASIBLE; anything else -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from solvers.base import Plugin, SolverInfo, Status
from solvers.checks import checked
from solvers.nlpsol.backend import TIMED_REGION, NlpsolBackend, jit_options


@dataclass(frozen=True)
class IpoptOptions:
    """IPOPT's options as this backend offers them."""

    tol: float = checked(1e-8, gt=0)  # IPOPT's default
    max_iter: int = checked(3000, ge=1)  # IPOPT's default
    hessian: str = checked("exact", choices=("exact", "gauss_newton", "limited-memory"))
    # single | multiple | auto (single up to SINGLE_MAX_WORK, multiple beyond, where the dense
    # exact Hessian of single shooting is slow to build)
    shooting: str = checked("auto", choices=("auto", "single", "multiple"))
    linear_solver: str = checked("mumps")  # IPOPT's default in the CasADi wheels
    jit: bool = checked(False)  # CasADi's default: functions evaluated by its virtual machine
    native: dict[str, Any] = checked(factory=dict)  # further ipopt.* options, passed verbatim


class Ipopt(NlpsolBackend):
    """IPOPT, exact Hessian by default, single shooting but on the largest problems."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="ipopt",
        description="IPOPT, exact Hessian by default, single shooting but on the largest problems.",
        options=IpoptOptions,
        notes="CasADi nlpsol('ipopt'); primal warm start; output silenced",
        timed_region=TIMED_REGION,
        ladder={"tol": (1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10)},
        plugins=(Plugin("ipopt", "nlpsol"),),
    )
    PLUGIN: ClassVar[str] = "ipopt"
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

    def native(self, nlp: dict) -> dict[str, Any]:
        o = self.options
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            # a NaN met in a trial point is IPOPT's to handle (it cuts the step); CasADi's line
            # about it on stderr would break the harness's one-line output
            "show_eval_warnings": False,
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
