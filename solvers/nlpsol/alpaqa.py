"""alpaqa: PANOC (a proximal quasi-Newton method, L-BFGS directions) inside an augmented Lagrangian,
through CasADi's ``nlpsol`` plugin ``'alpaqa'`` (shipped with the casadi wheel).

The plugin (casadi/interfaces/alpaqa/alpaqa_interface.cpp, casadi 3.6.4 and later, so the 3.8.2
wheel used here) builds an ``ALMSolver<PANOCSolver<LBFGSDirection>>`` on every solve with alpaqa's
own defaults (in alpaqa 1.0.0a18's source: ALM ``tolerance`` and ``dual_tolerance`` 1e-5,
``max_iter`` 100; PANOC ``max_iter`` 100; L-BFGS ``memory`` 10; the wheel builds a fork's develop
branch, jgillis/alpaqa) and overrides them only from the option dict ``alpaqa = {"alm": {..},
"panoc": {..}, "lbfgs": {..}}`` (keys of alpaqa's ``ALMParams``, ``PANOCParams``, ``LBFGSParams``).
This backend sets, through that dict: ``tol`` -> ``alm.tolerance`` and ``alm.dual_tolerance``,
``max_iter`` -> ``panoc.max_iter`` (inner iterations per outer one), ``memory`` -> ``lbfgs.memory``.
Before casadi 3.6.4 the plugin hard-coded ALM tolerance and dual tolerance 1e-10, ALM ``max_iter``
3000, PANOC ``max_iter`` 500, L-BFGS memory 2, ``print_interval`` 1, took no ``max_iter`` of its own,
and printed a results block on stdout after every solve; since then that block is printed only with
CasADi's ``verbose`` option (off here), so nothing needs swallowing.

Hard limits work (the inputs' bounds are PANOC's box, the velocity limits ALM constraints), as do
penalties (eq. 16), though PANOC often ends on its iteration cap while a penalty's kink is active.
The plugin reports no iteration count: ``iterations`` is the number of evaluations of the augmented
Lagrangian's gradient (``n_call_nlp_grad_psi``), which counts PANOC's iterations and its
line-search's extra evaluations. Primal warm start (the shifted previous inputs).

Status mapping (the plugin's ``unified_return_status``; it sets no ``return_status``):
SOLVER_RET_SUCCESS (alpaqa Converged) -> CONVERGED; SOLVER_RET_LIMITED (MaxIter, MaxTime) ->
BUDGET_EXHAUSTED; SOLVER_RET_NAN (NotFinite) and anything else (NoProgress, an exception) -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from solvers.base import Plugin, SolverInfo, Status
from solvers.checks import checked
from solvers.nlpsol.backend import TIMED_REGION, NlpsolBackend, jit_options


@dataclass(frozen=True)
class AlpaqaOptions:
    """alpaqa's options as this backend offers them."""

    # alm.tolerance and alm.dual_tolerance (alpaqa's default: 1e-5)
    tol: float = checked(1e-8, gt=0)
    # panoc.max_iter, per outer iteration (alpaqa's default: 100)
    max_iter: int = checked(1000, ge=1)
    memory: int = checked(10, ge=1)  # lbfgs.memory (alpaqa's default)
    shooting: str = checked("single", choices=("single", "multiple"))
    jit: bool = checked(False)  # CasADi's default: functions evaluated by its virtual machine
    # further {"alm": {..}, "panoc": {..}, "lbfgs": {..}} entries, merged
    native: dict[str, Any] = checked(factory=dict, choices=("alm", "panoc", "lbfgs"))


class Alpaqa(NlpsolBackend):
    """alpaqa's PANOC in an augmented Lagrangian (L-BFGS directions), single shooting by default."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="alpaqa",
        description=(
            "alpaqa's PANOC in an augmented Lagrangian (L-BFGS directions), single shooting by "
            "default."
        ),
        options=AlpaqaOptions,
        notes=(
            "CasADi nlpsol('alpaqa'): ALM + PANOC with L-BFGS; tol -> alm.tolerance and "
            "dual_tolerance, max_iter -> panoc.max_iter, memory -> lbfgs.memory, the rest "
            "alpaqa's defaults (the plugin before casadi 3.6.4 hard-coded tolerance 1e-10, L-BFGS "
            "memory 2, ignored max_iter and printed after every solve; this one prints only with "
            "verbose); iterations = gradient evaluations; primal warm start"
        ),
        timed_region=TIMED_REGION,
        ladder={"tol": (1e-2, 1e-4, 1e-6, 1e-8, 1e-10)},
        plugins=(Plugin("alpaqa", "nlpsol"),),
    )
    PLUGIN: ClassVar[str] = "alpaqa"
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "SOLVER_RET_SUCCESS": Status.CONVERGED,
        "SOLVER_RET_LIMITED": Status.BUDGET_EXHAUSTED,
    }

    def status(self, stats: Mapping[str, Any]) -> tuple[Status, Any]:
        native = stats.get("unified_return_status", "")
        return self.STATUS_MAP.get(native, Status.FAILED), native

    def iterations_of(self, stats: Mapping[str, Any]) -> int:
        return int(stats.get("n_call_nlp_grad_psi", 0))

    def native(self, nlp: dict) -> dict[str, Any]:
        o = self.options
        tables: dict[str, dict[str, Any]] = {
            "alm": {"tolerance": o["tol"], "dual_tolerance": o["tol"]},
            "panoc": {"max_iter": o["max_iter"]},
            "lbfgs": {"memory": o["memory"]},
        }
        for table, entries in o["native"].items():
            tables[table] = {**tables[table], **entries}
        opts: dict[str, Any] = {"alpaqa": tables, "print_time": False, "record_time": True}
        opts.update(jit_options(o["jit"]))
        return opts
