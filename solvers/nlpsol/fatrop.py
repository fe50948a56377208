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

A start whose prediction runs away is not handed to fatrop. Its inertia correction
(``IpSearchDirImpl::compute_search_dir``, fatrop/ip_algorithm/ip_search_dir.hxx) raises the primal
regularisation until the factorisation has the right inertia, with no upper bound: on a KKT system
whose entries overflow it never returns (seen on ``cstr`` from a warm start under which one RK4
step of the prediction reaches 6e5 K; 4e4 K converged). The check: every predicted state within
:data:`RUNAWAY` times the largest magnitude of the measured state and the reference window, and
finite. Stage-wise, a start that fails it is replaced by the flat one (every stage's state the
measured state, the same inputs), if one model step from the measured state under each stage's
input passes it too; otherwise, and in single shooting, the solve fails at once (FAILED, 0
iterations) without calling fatrop. A bad iterate reached during a solve is fatrop's own: that
loop cannot be stopped from outside.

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

#: How far beyond the largest magnitude of the measured state and the reference window a predicted
#: state may reach in a start fatrop is given (the module's docstring says why).
RUNAWAY = 100.0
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

    def start(self, w0: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The lifted warm start, or the flat one, or None: see the module's docstring."""
        ocp, layout = self.ocp, self._layout
        bound = RUNAWAY * max(1.0, float(np.abs(p).max()))
        if layout is None:
            return w0 if _within(ocp.predict(w0, p[: ocp.nx]), bound) else None
        x = ocp.lift_stagewise(w0, p, layout)
        if _within(x[layout.q_index], bound):
            return x
        state, s = p[: ocp.nx], ocp.spec
        with np.errstate(over="ignore", invalid="ignore"):  # the check below sees it
            steps = [ocp.model.plant_step(state, u, s.T, s.integrator) for u in ocp.expand(w0)]
        if not _within(np.array(steps), bound):
            return None
        x[layout.q_index] = state
        return x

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


def _within(states: np.ndarray, bound: float) -> bool:
    """Whether every entry of ``states`` is finite and at most ``bound`` in magnitude."""
    return bool(np.abs(states).max() <= bound)  # False for NaN
