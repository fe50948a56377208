"""The CasADi SQP family by configuration: ``sqpmethod`` with a QP solver chosen by ``qpsol``.

One backend, not one class per plugin: ``qpsol`` is a checked choice among the QP plugins that work
on this problem here (:data:`QPSOLS`); each plugin's own output is silenced by :data:`QUIET`. The
Hessian defaults to Gauss-Newton (``lam_f J_r' J_r`` through a custom ``hess_lag``: sqpmethod has no
switch for it; with the exact Hessian sqpmethod diverged from ``Np = 20`` in prototypes,
docs/paper.md#prototype-measurements-behind-the-choices). ``active_set`` (:mod:`solvers.nlpsol.active_set`)
is this backend's preset with qpOASES, the paper's NMPCAS.

QP plugins of the casadi wheel left out, each declared in :data:`QP_PLUGINS` with its reason and
probed by tests/test_probe.py in a subprocess: ``hpipm`` segfaults on the dense single-shooting QP
(and rejects the multiple-shooting layout); ``highs`` ends Search_Direction_Becomes_Too_Small on
the first step of ``eight`` and ``eight_constrained``; ``proxqp`` stalls with multiple shooting;
``ipqp`` fails with multiple shooting (Non_Regular_Sensitivities). ``proxqp`` and ``ipqp``
converged at every step of both scenarios with single shooting in a probe here (480 steps each),
but one ``qpsol`` list serves both transcriptions.

Status mapping (sqpmethod ``return_status``): Solve_Succeeded -> CONVERGED;
Maximum_Iterations_Exceeded -> BUDGET_EXHAUSTED; Search_Direction_Becomes_Too_Small -> STALLED;
anything else (QP failures, non-finite values) -> FAILED.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from solvers.base import Status
from solvers.nlpsol.backend import NlpsolBackend, jit_options
from solvers.plugins import Plugin
from solvers.registry import require

_MULTIPLE = {"shooting": "multiple"}
#: Every QP plugin of the casadi wheel considered for ``qpsol``; those with a reason do not work here.
QP_PLUGINS: tuple[Plugin, ...] = (
    Plugin("qpoases", "conic"),
    Plugin("daqp", "conic"),
    Plugin("qrqp", "conic"),
    Plugin("piqp", "conic"),
    Plugin("osqp", "conic"),
    Plugin("hpipm", "conic", "segfaults on the dense single-shooting QP"),
    Plugin(
        "highs",
        "conic",
        "stalls (Search_Direction_Becomes_Too_Small from the first step of eight_constrained)",
    ),
    Plugin(
        "proxqp",
        "conic",
        "stalls with shooting = multiple (Search_Direction_Becomes_Too_Small from the first step "
        "of eight_constrained)",
        _MULTIPLE,
    ),
    Plugin(
        "ipqp",
        "conic",
        "fails with shooting = multiple (Non_Regular_Sensitivities from the first step)",
        _MULTIPLE,
    ),
)
#: The QP plugins sqpmethod may use here (each solved every step of eight and eight_constrained).
QPSOLS = tuple(p.name for p in QP_PLUGINS if p.works)
#: Each plugin's options that silence it (and nothing else).
QUIET: Mapping[str, dict[str, Any]] = {
    "qpoases": {"printLevel": "none"},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "osqp": {"osqp": {"verbose": False, "polish": False}},
}


class Sqp(NlpsolBackend):
    """CasADi sqpmethod with a chosen QP solver (qpsol), Gauss-Newton Hessian by default."""

    name: ClassVar[str] = "sqp"
    PLUGIN: ClassVar[str] = "sqpmethod"
    DEFAULTS: ClassVar[Mapping[str, Any]] = {
        "hessian": "gauss_newton",  # gauss_newton | exact (sqpmethod's own default is exact)
        "max_iter": 50,  # sqpmethod's default
        "tol_pr": 1e-6,  # sqpmethod's default
        "tol_du": 1e-6,  # sqpmethod's default
        "shooting": "single",
        "qpsol": "qpoases",  # sqpmethod's default; one of QPSOLS
        "jit": False,  # CasADi's default: functions evaluated by its virtual machine
        "native": {},  # further sqpmethod options, passed verbatim
    }
    #: The accuracy knobs a work-precision study sweeps (``run --precision``).
    LADDER: ClassVar[Mapping[str, tuple[Any, ...]]] = {
        "max_iter": (1, 2, 3, 5, 10),
        "tol_du": (1e-2, 1e-4, 1e-6, 1e-8),
    }
    NOTES: ClassVar[str] = (
        "CasADi nlpsol('sqpmethod') with the QP solver qpsol; Gauss-Newton Hessian through a "
        "custom hess_lag; primal warm start; output silenced"
    )
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "Solve_Succeeded": Status.CONVERGED,
        "Maximum_Iterations_Exceeded": Status.BUDGET_EXHAUSTED,
        "Search_Direction_Becomes_Too_Small": Status.STALLED,
    }
    PLUGINS: ClassVar[tuple[Plugin, ...]] = (Plugin("sqpmethod", "nlpsol"),)
    CHOICES: ClassVar[Mapping[str, tuple[Plugin, ...]]] = {"qpsol": QP_PLUGINS}

    @classmethod
    def check_options(cls, o: Mapping[str, Any]) -> None:
        super().check_options(o)  # the declared plugins first: an unavailable qpsol says why
        require(
            o["hessian"] in ("exact", "gauss_newton"),
            f"{cls.name}.hessian must be exact or gauss_newton, got {o['hessian']!r}",
        )
        require(o["tol_pr"] > 0 and o["tol_du"] > 0, f"{cls.name}.tol_pr and tol_du must be > 0")
        require(
            o["qpsol"] in QPSOLS,
            f"{cls.name}.qpsol must be {' | '.join(QPSOLS)}, got {o['qpsol']!r}",
        )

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
        if o["qpsol"] in QUIET:
            opts["qpsol_options"] = dict(QUIET[o["qpsol"]])
        if o["hessian"] == "gauss_newton":
            from solvers.problem.ocp import OCP

            opts["hess_lag"] = OCP.gauss_newton_hessian(nlp)
        for key, default in (("max_iter", 50), ("tol_pr", 1e-6), ("tol_du", 1e-6)):
            if o[key] != default:
                opts[key] = o[key]
        opts.update(jit_options(o["jit"]))
        opts.update(o["native"])
        return opts
