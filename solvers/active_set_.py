"""Active set (the paper's NMPCAS): CasADi ``sqpmethod`` with the active-set QP solver qpOASES.

The paper used MATLAB ``fmincon``'s active-set SQP. Here the Hessian defaults to Gauss-Newton
(``lam_f J_r' J_r``, a custom ``hess_lag`` Function: sqpmethod has no switch for it), because with the
exact Hessian sqpmethod diverged from ``Np = 20`` and qpOASES threw at ``Np = 50`` and ``100`` in
prototypes (docs/paper.md#prototype-measurements-behind-the-choices); ``hessian = "exact"`` is an option. qpOASES prints a licence banner once
per instance from C; it is swallowed while building.

Status mapping (sqpmethod ``return_status``): Solve_Succeeded -> CONVERGED;
Maximum_Iterations_Exceeded -> BUDGET_EXHAUSTED; Search_Direction_Becomes_Too_Small -> STALLED;
anything else (QP failures, non-finite values) -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from solvers.base import Status
from solvers.nlpsol_ import NlpsolBackend, jit_options
from solvers.registry import require


class ActiveSet(NlpsolBackend):
    """sqpmethod + qpOASES, Gauss-Newton Hessian by default."""

    name: ClassVar[str] = "active_set"
    PLUGIN: ClassVar[str] = "sqpmethod"
    DEFAULTS: ClassVar[Mapping[str, Any]] = {
        "hessian": "gauss_newton",  # gauss_newton | exact (sqpmethod's own default is exact)
        "max_iter": 50,  # sqpmethod's default
        "tol_pr": 1e-6,  # sqpmethod's default
        "tol_du": 1e-6,  # sqpmethod's default
        "shooting": "single",
        "qpsol": "qpoases",
        "jit": False,  # CasADi's default: functions evaluated by its virtual machine
        "native": {},  # further sqpmethod options, passed verbatim
    }
    NOTES: ClassVar[str] = (
        "CasADi nlpsol('sqpmethod') with qpOASES; Gauss-Newton Hessian through a custom hess_lag "
        "(exact Hessian diverged at long horizons); primal warm start; output silenced"
    )
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "Solve_Succeeded": Status.CONVERGED,
        "Maximum_Iterations_Exceeded": Status.BUDGET_EXHAUSTED,
        "Search_Direction_Becomes_Too_Small": Status.STALLED,
    }

    @classmethod
    def check_options(cls, o: Mapping[str, Any]) -> None:
        super().check_options(o)
        require(
            o["hessian"] in ("exact", "gauss_newton"),
            f"active_set.hessian must be exact or gauss_newton, got {o['hessian']!r}",
        )
        require(o["tol_pr"] > 0 and o["tol_du"] > 0, "active_set.tol_pr and tol_du must be > 0")

    def native(self, nlp: dict) -> dict[str, Any]:
        o = self.options
        opts: dict[str, Any] = {
            "qpsol": o["qpsol"],
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "record_time": True,
        }
        if o["qpsol"] == "qpoases":
            opts["qpsol_options"] = {"printLevel": "none"}
        if o["hessian"] == "gauss_newton":
            from solvers.problem import OCP

            opts["hess_lag"] = OCP.gauss_newton_hessian(nlp)
        for key, default in (("max_iter", 50), ("tol_pr", 1e-6), ("tol_du", 1e-6)):
            if o[key] != default:
                opts[key] = o[key]
        opts.update(jit_options(o["jit"]))
        opts.update(o["native"])
        return opts
