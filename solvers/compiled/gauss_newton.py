"""Gauss-Newton SQP on the shared residual vector, compiled; ``rti``: its one-step preset.

A compiled peer of RCPROP in RCPROP's own call path: the same CasADi-generated C of the shared
problem (here its residual vector ``r(w, p)`` and dense Jacobian, :func:`solvers.compiled.codegen.
load_residual_jacobian`), the same numba loop machinery (:mod:`solvers.compiled.gn_kernel`, calling the C
through a function pointer), the same timer. The cost is ``J = 1/2 ||r||^2``, its gradient
``g = J_r' r``. Each iteration first tries the Gauss-Newton step ``d``,
``(J_r' J_r + reg I) d = -g`` by Cholesky (with no constraints, or penalties only, the solution of
sqpmethod's QP with the Gauss-Newton Hessian), and takes it as it is (``line_search = "none"``) or
if it meets Armijo's ``J(w + d) <= J(w) + 1e-4 g'd`` (``"armijo"``; compared within ``10 eps |J|``
as IPOPT compares, so that rounding noise in ``J`` does not reject the steps that still shrink
``max|g|`` near the optimum). A rejected trial is followed by another, at most ``max_ls`` times:

- ``lm = 0``: half the last step, along the Gauss-Newton direction (backtracking);
- ``lm > 0``: the full Levenberg-Marquardt step of ``J_r' J_r + (reg + lam) I`` with
  ``lam = lm, 2 lm, 4 lm, ..``: shorter and turned towards ``-g``. This is for the penalty phase:
  the Jacobian of a penalty residual ``max(0, h)`` is zero until its limit is crossed, so the
  Gauss-Newton model misses the penalties the step is about to activate and overshoots; halving
  that direction stalls in many tiny steps (and the one-step ``rti`` lost the figure eight on
  ``eight_constrained``), while the damped steps go round the kink.

Every solve starts from the undamped step, so near the optimum (warm starts in closed loop) the
method is plain Gauss-Newton. One set of defaults for every scenario.

Iterations: one Gauss-Newton matrix each, each trial point costing one evaluation of ``r`` and its
Jacobian, after one evaluation at the warm start. ``max_iter = 1`` is the real-time iteration of
fast NMPC (one Gauss-Newton step from the shifted previous solution per sampling instant): the
``rti`` preset.

Status mapping: exit 0 ``max|g| <= tol`` (at the warm start or after a step) -> CONVERGED; exit 1
``max_iter`` steps taken -> BUDGET_EXHAUSTED; exit 2 Armijo not met after ``max_ls`` further trials,
or not a descent direction -> STALLED (the last accepted point is returned); exit 3 a non-finite
cost or gradient at the warm start or at a step taken without line search -> NONFINITE (the last
finite point is returned); exit 4 ``J_r' J_r + reg I`` not positive definite with ``lm = 0``
(only possible with ``reg = 0`` too) -> FAILED. With Armijo a non-finite trial point is rejected
like any other.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from solvers.base import SolverInfo, Status
from solvers.checks import checked
from solvers.compiled.loop import CompiledLoop, KernelSetup, exit_statuses

#: Armijo's sufficient-decrease constant.
C1 = 1e-4


def exit_status() -> dict[int, Status]:
    """The kernel's exit codes as the project's statuses (a singular normal matrix: FAILED)."""
    from solvers.compiled import gn_kernel as k

    return {**exit_statuses(k), k.EXIT_SINGULAR: Status.FAILED}


@dataclass(frozen=True)
class GaussNewtonOptions:
    """The Gauss-Newton loop's options (one set of defaults for every scenario)."""

    max_iter: int = checked(20, ge=1)  # the iteration cap (RCPROP's I_max)
    tol: float = checked(1e-6, ge=0)  # stop on max |g| <= tol (RCPROP's delta)
    # armijo | none (the full Gauss-Newton step)
    line_search: str = checked("armijo", choices=("armijo", "none"))
    max_ls: int = checked(40, ge=0)  # rejected trials per iteration before STALLED
    reg: float = checked(1e-10, ge=0)  # fixed regularisation added to the diagonal of J_r' J_r
    # Levenberg-Marquardt damping of the first retry after a rejected Gauss-Newton step,
    # doubled at each further retry; 0: halve the step instead
    lm: float = checked(0.1, ge=0)


@dataclass(frozen=True)
class RtiOptions(GaussNewtonOptions):
    """The ``rti`` preset: one Gauss-Newton step."""

    max_iter: int = checked(1, ge=1)


class GaussNewton(CompiledLoop):
    """Gauss-Newton SQP on the shared residuals: Cholesky of J_r'J_r + reg I, Armijo, LM damping."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="gauss_newton",
        description=(
            "Gauss-Newton SQP on the shared residuals: Cholesky of J_r'J_r + reg I, Armijo, "
            "LM damping."
        ),
        options=GaussNewtonOptions,
        notes=(
            "numba-compiled Gauss-Newton loop calling CasADi-generated C of the shared residual "
            "vector and its Jacobian through a function pointer (RCPROP's call path); Cholesky "
            "of J_r'J_r + reg I; Armijo (c1 = 1e-4) on the Gauss-Newton step, then on "
            "Levenberg-Marquardt steps of growing damping (lm > 0) or halved steps (lm = 0); or "
            "full steps"
        ),
        timed_region=(
            "one call of numba-compiled code that writes the state and reference window into the "
            "parameter vector and runs the loop, which calls the generated C of the residuals "
            "and their Jacobian through a function pointer and returns the input, cost, max|g|, "
            "iteration count and exit code; the trace array is read after the timer"
        ),
        hard_constraints=False,  # penalties only: asking for hard limits is an error
        # max_iter = 1 is RTI
        ladder={"max_iter": (1, 2, 3, 5, 10), "tol": (1e-2, 1e-4, 1e-6, 1e-8, 1e-10)},
    )
    #: Per iteration: ``cost``, ``measure`` (max|g|), ``backtrack`` (trials rejected before the
    #: step taken), ``step`` (its length ``t``), ``damping`` (its Levenberg-Marquardt ``lam``).
    TRACE_FIELDS: ClassVar[tuple[str, ...]] = ("cost", "measure", "backtrack", "step", "damping")

    def kernel_setup(self) -> KernelSetup:
        from solvers.compiled.loop import require_penalties

        ocp, o = self.ocp, self.options
        require_penalties(self.info.name, ocp)
        from solvers.compiled.ccall import function_address
        from solvers.compiled.codegen import load_residual_jacobian, residual_jacobian_function
        from solvers.compiled.gn_kernel import O_MAX_ITER, TRACE_COLS, gn_entry, gn_solve

        f = residual_jacobian_function(ocp)
        lib, fn = load_residual_jacobian(f)  # the library stays loaded with the backend
        n_r, n_u = f.nnz_out(0), ocp.spec.n_u
        opt = np.array(
            [
                o["max_iter"],
                o["tol"],
                1.0 if o["line_search"] == "armijo" else 0.0,
                o["max_ls"],
                o["reg"],
                o["lm"],
                C1,
            ]
        )
        return KernelSetup(
            gn_solve,
            gn_entry,
            exit_status(),
            fn=function_address(fn),
            p=np.zeros(ocp.spec.n_p),
            opt=opt,
            cap=O_MAX_ITER,
            trace=np.full((o["max_iter"] + 1, TRACE_COLS), np.nan),
            # the residuals and their Jacobian (column-major n_r x n_u)
            buffers=(np.empty(n_r), np.empty(n_r * n_u)),
            library=lib,
        )


class Rti(GaussNewton):
    """The real-time iteration (RTI) preset of fast NMPC: gauss_newton with max_iter = 1.

    One Gauss-Newton step per sampling instant from the shifted previous solution, with the same
    Armijo line search, regularisation and tolerance as ``gauss_newton``'s defaults.
    """

    info: ClassVar[SolverInfo] = dataclasses.replace(
        GaussNewton.info,
        name="rti",
        description=(
            "The real-time iteration (RTI) preset of fast NMPC: gauss_newton with max_iter = 1."
        ),
        options=RtiOptions,
        notes=(
            "real-time iteration preset: gauss_newton with max_iter = 1 (one Gauss-Newton step "
            "from the shifted previous solution each step), same compiled loop and C"
        ),
        ladder={},  # one point: gauss_newton's max_iter = 1
    )
