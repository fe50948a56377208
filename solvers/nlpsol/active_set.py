"""Active set (the paper's NMPCAS): the ``sqp`` backend's preset with the active-set QP solver qpOASES.

The paper used MATLAB ``fmincon``'s active-set SQP. Here: CasADi ``sqpmethod`` with qpOASES and the
Gauss-Newton Hessian (see :mod:`solvers.nlpsol.sqp`, which also gives the status mapping). qpOASES prints
a licence banner once per instance from C; it is swallowed while building. For another QP solver
use ``sqp`` and its ``qpsol`` option.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from solvers.nlpsol.sqp import Sqp
from solvers.plugins import Plugin
from solvers.registry import require


class ActiveSet(Sqp):
    """sqpmethod + qpOASES, Gauss-Newton Hessian by default."""

    name: ClassVar[str] = "active_set"
    NOTES: ClassVar[str] = (
        "CasADi nlpsol('sqpmethod') with qpOASES; Gauss-Newton Hessian through a custom hess_lag "
        "(exact Hessian diverged at long horizons); primal warm start; output silenced"
    )
    CHOICES: ClassVar[Mapping[str, tuple[Plugin, ...]]] = {"qpsol": (Plugin("qpoases", "conic"),)}

    @classmethod
    def check_options(cls, o: Mapping[str, Any]) -> None:
        super().check_options(o)
        require(
            o["qpsol"] == "qpoases",
            f"active_set is sqp with qpOASES, got qpsol {o['qpsol']!r}; use sqp.qpsol for another",
        )
