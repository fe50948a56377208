"""fatrop: a structure-exploiting interior-point method for optimal control, through CasADi ``nlpsol``.

fatrop (CasADi nlpsol plugin ``'fatrop'``, shipped with the casadi wheel) factorises the KKT system
stage by stage (a Riccati recursion) when it knows the problem's stage structure. ``shooting``
chooses what it is given:

- ``"stagewise"`` (default): :meth:`~solvers.problem.ocp.OCP.nlp_stagewise`, the shared problem written
  stage by stage (``q_0`` a pinned variable, the held input carried as a state after ``Nc``), with
  ``structure_detection = "auto"`` and the ``equality`` flags, so that fatrop finds the stages itself.
  Move blocking as :meth:`~solvers.problem.ocp.OCP.nlp_multiple` writes it breaks that detection
  ("constraint found depending on a state of the previous interval").
- ``"single"``: the paper's single-shooting problem as one dense stage (no structure to exploit).

Same cost and limits as every backend: penalties (eq. 16) and hard limits (input bounds and
velocity path constraints) both work. Primal warm start (the shifted previous inputs, lifted to the
states they predict); fatrop's output silenced by ``print_level = 0``.

Status mapping (fatrop's ``IpSolverReturnFlag``, ``stats()["fatrop"]["return_flag"]``): 0 Success ->
CONVERGED; 1 MaxIterExceeded -> BUDGET_EXHAUSTED; 2 StopAtAcceptablePoint -> ACCEPTABLE;
3 LocalInfeasibility -> INFEASIBLE; 4 LineSearchFailed, 5 ErrorInStepComputation, 6 Unknown, and
an exception inside fatrop (``return_status`` -1) -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from solvers.base import Plugin, SolverInfo, Status
from solvers.checks import checked
from solvers.nlpsol.backend import TIMED_REGION, NlpsolBackend, jit_options

#: fatrop's ``IpSolverReturnFlag`` (fatrop/ip_algorithm/ip_algorithm.hpp), by value.
RETURN_FLAGS = (
    "Success",
    "MaxIterExceeded",
    "StopAtAcceptablePoint",
    "LocalInfeasibility",
    "LineSearchFailed",
    "ErrorInStepComputation",
    "Unknown",
)


@dataclass(frozen=True)
class FatropOptions:
    """fatrop's options as this backend offers them."""

    tol: float = checked(1e-8, gt=0)  # fatrop's default
    max_iter: int = checked(1000, ge=1)  # fatrop's default
    shooting: str = checked("stagewise", choices=("stagewise", "single"))
    jit: bool = checked(False)  # CasADi's default: functions evaluated by its virtual machine
    native: dict[str, Any] = checked(factory=dict)  # further fatrop options, passed verbatim


class Fatrop(NlpsolBackend):
    """fatrop, a structure-exploiting interior point, on the stage-wise transcription by default."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="fatrop",
        description=(
            "fatrop, a structure-exploiting interior point, on the stage-wise transcription by "
            "default."
        ),
        options=FatropOptions,
        notes=(
            "CasADi nlpsol('fatrop'); stage-wise transcription with structure_detection = auto "
            "(x0 pinned, the held input carried as a state after Nc) or single shooting; exact "
            "Hessian; primal warm start; output silenced"
        ),
        timed_region=TIMED_REGION,
        ladder={"tol": (1e-2, 1e-4, 1e-6, 1e-8, 1e-10)},
        plugins=(Plugin("fatrop", "nlpsol"),),
    )
    PLUGIN: ClassVar[str] = "fatrop"
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "Success": Status.CONVERGED,
        "MaxIterExceeded": Status.BUDGET_EXHAUSTED,
        "StopAtAcceptablePoint": Status.ACCEPTABLE,
        "LocalInfeasibility": Status.INFEASIBLE,
    }

    def transcription(self) -> dict:
        if self.options["shooting"] == "stagewise":
            self._layout = self.ocp.stage_layout()
            return self.ocp.nlp_stagewise()
        self._layout = None
        return self.ocp.nlp_single()

    def start(self, w0: np.ndarray, p: np.ndarray) -> np.ndarray:
        if self._layout is None:
            return w0
        return self.ocp.lift_stagewise(w0, p, self._layout)

    def status(self, stats: Mapping[str, Any]) -> tuple[Status, Any]:
        flag = int(stats.get("fatrop", {}).get("return_flag", -1))
        if stats.get("return_status") == -1 or not 0 <= flag < len(RETURN_FLAGS):
            return Status.FAILED, f"exception (return_status {stats.get('return_status')})"
        native = RETURN_FLAGS[flag]
        return self.STATUS_MAP.get(native, Status.FAILED), native

    def native(self, nlp: dict) -> dict[str, Any]:
        o = self.options
        fatrop: dict[str, Any] = {"print_level": 0}
        if o["tol"] != 1e-8:
            fatrop["tol"] = o["tol"]
        if o["max_iter"] != 1000:
            fatrop["max_iter"] = o["max_iter"]
        fatrop.update(o["native"])
        opts: dict[str, Any] = {"fatrop": fatrop, "print_time": False, "record_time": True}
        if o["shooting"] == "stagewise":
            opts["structure_detection"] = "auto"
            opts["equality"] = list(nlp["equality"])
        opts.update(jit_options(o["jit"]))
        return opts
