"""Active set (the paper's NMPCAS): the ``sqp`` backend's preset with the active-set QP solver qpOASES.

The paper used MATLAB ``fmincon``'s active-set SQP. Here: CasADi ``sqpmethod`` with qpOASES and the
Gauss-Newton Hessian (see :mod:`solvers.nlpsol.sqp`, which also gives the status mapping). qpOASES prints
a licence banner once per instance from C; it is swallowed while building. For another QP solver
use ``sqp`` and its ``qpsol`` option.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from solvers.base import Plugin, SolverInfo
from solvers.checks import checked
from solvers.nlpsol.sqp import Sqp, SqpOptions


@dataclass(frozen=True)
class ActiveSetOptions(SqpOptions):
    """sqp's options, with qpOASES the only QP solver."""

    qpsol: str = checked(
        "qpoases",
        choices=("qpoases",),
        note="active_set is sqp with qpOASES; use sqp.qpsol for another",
    )


class ActiveSet(Sqp):
    """sqpmethod + qpOASES, Gauss-Newton Hessian by default."""

    info: ClassVar[SolverInfo] = dataclasses.replace(
        Sqp.info,
        name="active_set",
        description="sqpmethod + qpOASES, Gauss-Newton Hessian by default.",
        options=ActiveSetOptions,
        notes=(
            "CasADi nlpsol('sqpmethod') with qpOASES; Gauss-Newton Hessian through a custom "
            "hess_lag (exact Hessian diverged at long horizons); primal warm start; output silenced"
        ),
        choices={"qpsol": (Plugin("qpoases", "conic"),)},
    )
