"""The CasADi SQP family by configuration: ``sqpmethod`` with a QP solver chosen by ``qpsol``.

One backend, not one class per plugin: ``qpsol`` is a checked choice among the QP plugins that work
on this problem here (:data:`QPSOLS`); each plugin's own output is silenced by :data:`QUIET`. The
Hessian defaults to Gauss-Newton (``lam_f J_r' J_r`` through a custom ``hess_lag``: sqpmethod has no
switch for it; with the exact Hessian sqpmethod diverged from ``Np = 20`` in prototypes,
docs/paper.md#prototype-measurements-behind-the-choices). That Hessian is written out entry by entry
where it is small and as a matrix product of the Jacobian beyond (``gauss_newton_form``): the dense
product of single shooting at long horizons or on large models would otherwise be most of the build.
``active_set`` (:mod:`solvers.nlpsol.active_set`) is this backend's preset with qpOASES, the paper's
NMPCAS.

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
from dataclasses import dataclass
from typing import Any, ClassVar

from solvers.base import Plugin, SolverInfo, Status
from solvers.checks import checked
from solvers.errors import ConfigError
from solvers.nlpsol.backend import TIMED_REGION, NlpsolBackend, jit_options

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
#: The most multiply-adds of ``J_r' J_r`` (:meth:`~solvers.problem.ocp.OCP.gauss_newton_terms`)
#: that ``gauss_newton_form = "auto"`` writes out as one expression per entry. Under single
#: shooting they grow with the cube of the horizon, and so does the time CasADi takes to build the
#: expression (the largest chain's is most of the solver's build); the matrix form builds the
#: Jacobian alone, and its product evaluates faster too beyond the smallest problems. The robot at
#: the paper's horizon is under a hundredth of the bound.
EXPANDED_MAX_TERMS = 100_000


def gauss_newton_form(form: str, nlp: dict) -> str:
    """``expanded`` or ``matrix``: the ``gauss_newton_form`` option, ``auto`` resolved by the
    size of the product (:data:`EXPANDED_MAX_TERMS`)."""
    if form != "auto":
        return form
    from solvers.problem.ocp import OCP

    return "expanded" if OCP.gauss_newton_terms(nlp) <= EXPANDED_MAX_TERMS else "matrix"


@dataclass(frozen=True)
class SqpOptions:
    """sqpmethod's options as this backend offers them."""

    # gauss_newton | exact (sqpmethod's own default is exact)
    hessian: str = checked("gauss_newton", choices=("exact", "gauss_newton"))
    max_iter: int = checked(50, ge=1)  # sqpmethod's default
    tol_pr: float = checked(1e-6, gt=0)  # sqpmethod's default
    tol_du: float = checked(1e-6, gt=0)  # sqpmethod's default
    shooting: str = checked("single", choices=("single", "multiple"))
    # how the Gauss-Newton Hessian is written: expanded (one expression per entry of J_r' J_r),
    # matrix (the Jacobian's function and a matrix product at run time), auto (expanded up to
    # EXPANDED_MAX_TERMS multiply-adds)
    gauss_newton_form: str = checked("auto", choices=("auto", "expanded", "matrix"))
    qpsol: str = checked("qpoases", choices=QPSOLS)  # sqpmethod's default
    jit: bool = checked(False)  # CasADi's default: functions evaluated by its virtual machine
    native: dict[str, Any] = checked(factory=dict)  # further sqpmethod options, passed verbatim


class Sqp(NlpsolBackend):
    """CasADi sqpmethod with a chosen QP solver (qpsol), Gauss-Newton Hessian by default."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="sqp",
        description=(
            "CasADi sqpmethod with a chosen QP solver (qpsol), Gauss-Newton Hessian by default."
        ),
        options=SqpOptions,
        notes=(
            "CasADi nlpsol('sqpmethod') with the QP solver qpsol; Gauss-Newton Hessian through a "
            "custom hess_lag; primal warm start; output silenced"
        ),
        timed_region=TIMED_REGION,
        ladder={"max_iter": (1, 2, 3, 5, 10), "tol_du": (1e-2, 1e-4, 1e-6, 1e-8)},
        plugins=(Plugin("sqpmethod", "nlpsol"),),
        choices={"qpsol": QP_PLUGINS},
    )
    PLUGIN: ClassVar[str] = "sqpmethod"
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {
        "Solve_Succeeded": Status.CONVERGED,
        "Maximum_Iterations_Exceeded": Status.BUDGET_EXHAUSTED,
        "Search_Direction_Becomes_Too_Small": Status.STALLED,
    }

    @classmethod
    def check_problem(cls, spec: Any, options: Mapping[str, Any]) -> None:
        """``gauss_newton_form`` writes the Gauss-Newton Hessian: the exact one has none."""
        form = options.get("gauss_newton_form", "auto")
        if options.get("hessian") == "exact" and form != "auto":
            raise ConfigError(
                f"{cls.info.name}.gauss_newton_form={form}: the form of the Gauss-Newton "
                "Hessian; hessian = exact has none"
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

            matrix = gauss_newton_form(o["gauss_newton_form"], nlp) == "matrix"
            opts["hess_lag"] = OCP.gauss_newton_hessian(nlp, matrix=matrix)
        for key, default in (("max_iter", 50), ("tol_pr", 1e-6), ("tol_du", 1e-6)):
            if o[key] != default:
                opts[key] = o[key]
        opts.update(jit_options(o["jit"]))
        opts.update(o["native"])
        return opts
