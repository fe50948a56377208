"""Gradient descent with Armijo backtracking (``gd``) and Nesterov's accelerated gradient (``nesterov``).

A first-order baseline in RCPROP's own call path: the shared CasADi problem's cost and gradient as
generated C (:func:`solvers.compiled.cost_stages.load_fg`, the same library RCPROP calls, in the
form its ``expression`` option chooses), a numba loop calling it through a function pointer
(:mod:`solvers.compiled.first_order_kernel`), the same timer. It asks what RCPROP's sign-based steps
buy over the plainest gradient method with a line search: each iteration steps ``-t g`` from the
iterate (``accel = "none"``) or from Nesterov's extrapolated point (``accel = "nesterov"``, with
function-value restart), ``t`` found by Armijo backtracking (``c1 = 1e-4``, halving; after an
iteration whose first trial passed, the next one first tries twice that step). Penalties only
(``hard_constraints = False``), as RCPROP. One set of defaults for every scenario. With a tight
``tol`` a solve can end STALLED at the optimum: below ``max|g|`` of about 1e-8 on ``eight`` the cost
no longer resolves a gradient step (see :mod:`solvers.compiled.first_order_kernel`).

Iterations: one accepted step each, each trial costing one cost-and-gradient evaluation, after one
evaluation at the warm start (Nesterov: one more per iteration, at the extrapolated point). The
budget ``max_iter = 20`` is RCPROP's ``I_max``: the same number of iterations, not of evaluations.

Status mapping: exit 0 ``max|g| <= tol`` (at the warm start or an iterate) -> CONVERGED; exit 1
``max_iter`` steps taken -> BUDGET_EXHAUSTED (the lowest-cost iterate is returned); exit 2 Armijo
not met after ``max_ls`` halvings -> STALLED (the lowest-cost iterate is returned); exit 3 a
non-finite cost or gradient at the warm start or at an accepted iterate -> NONFINITE.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from solvers.base import SolverInfo, Status
from solvers.checks import checked
from solvers.compiled.loop import (
    EXPRESSIONS,
    TIMED_REGION,
    CompiledLoop,
    KernelSetup,
    exit_statuses,
)

#: Armijo's sufficient-decrease constant (as solvers.compiled.gauss_newton).
C1 = 1e-4
#: The values of the ``accel`` option.
ACCELS = ("none", "nesterov")


def exit_status() -> dict[int, Status]:
    """The kernel's exit codes as the project's statuses."""
    from solvers.compiled import first_order_kernel as k

    return exit_statuses(k)


@dataclass(frozen=True)
class GradientDescentOptions:
    """The first-order loop's options (one set of defaults for every scenario)."""

    max_iter: int = checked(20, ge=1)  # the iteration cap: RCPROP's I_max, a like-for-like budget
    tol: float = checked(1e-6, ge=0)  # stop on max |g| <= tol: RCPROP's delta
    # the first trial step of every solve (restarted each closed-loop step, like RCPROP's
    # Delta_0): the unit step, about 1 / (largest Hessian eigenvalue, 0.55) of the
    # unconstrained problem at its optimum; Armijo halves it where penalties are active
    t0: float = checked(1.0, gt=0)
    max_ls: int = checked(40, ge=0)  # halvings per iteration before STALLED (as gauss_newton)
    # none | nesterov (Nesterov's momentum with function-value restart)
    accel: str = checked("none", choices=ACCELS)
    # the form of the generated C, as rcprop's: flat, stagewise (C of one stage and a loop over
    # the stages), auto (flat up to FLAT_MAX_INSTRUCTIONS instructions)
    expression: str = checked("auto", choices=EXPRESSIONS)


@dataclass(frozen=True)
class NesterovOptions(GradientDescentOptions):
    """The ``nesterov`` preset: ``accel = "nesterov"``."""

    accel: str = checked("nesterov", choices=ACCELS)


class GradientDescent(CompiledLoop):
    """Gradient descent with Armijo backtracking (or Nesterov's accelerated gradient), compiled."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="gd",
        description=(
            "Gradient descent with Armijo backtracking (or Nesterov's accelerated gradient), "
            "compiled."
        ),
        options=GradientDescentOptions,
        notes=(
            "numba-compiled gradient descent calling the shared problem's CasADi-generated cost "
            "and gradient through a function pointer (RCPROP's call path); Armijo backtracking "
            "(c1 = 1e-4, halving; a step taken at the first trial is doubled for the next "
            "iteration's first trial); accel = nesterov: Nesterov's accelerated gradient with "
            "function-value restart"
        ),
        timed_region=TIMED_REGION,
        hard_constraints=False,  # penalties only: asking for hard limits is an error
        ladder={"max_iter": (1, 2, 5, 10, 20, 50, 100, 200)},
    )
    #: Per iteration: ``cost``, ``measure`` (max|g|), ``backtrack`` (trials rejected before the
    #: step taken), ``step`` (its length ``t``), ``restart`` (1 where Nesterov's momentum was reset).
    TRACE_FIELDS: ClassVar[tuple[str, ...]] = ("cost", "measure", "backtrack", "step", "restart")

    def kernel_setup(self) -> KernelSetup:
        from solvers.compiled.loop import require_penalties

        ocp, o = self.ocp, self.options
        require_penalties(self.info.name, ocp)
        from solvers.compiled.ccall import function_address
        from solvers.compiled.cost_stages import load_fg
        from solvers.compiled.first_order_kernel import O_MAX_ITER, TRACE_COLS, fo_entry, fo_solve

        lib, fn = load_fg(ocp, o["expression"])  # the library stays loaded with the backend
        opt = np.array(
            [
                o["max_iter"],
                o["tol"],
                o["t0"],
                o["max_ls"],
                C1,
                1.0 if o["accel"] == "nesterov" else 0.0,
            ]
        )
        return KernelSetup(
            fo_solve,
            fo_entry,
            exit_status(),
            fn=function_address(fn),
            p=np.zeros(ocp.spec.n_p),
            opt=opt,
            cap=O_MAX_ITER,
            trace=np.full((o["max_iter"] + 1, TRACE_COLS), np.nan),
            library=lib,
        )


class Nesterov(GradientDescent):
    """Nesterov's accelerated gradient with Armijo backtracking: gd with accel = nesterov."""

    info: ClassVar[SolverInfo] = dataclasses.replace(
        GradientDescent.info,
        name="nesterov",
        description=(
            "Nesterov's accelerated gradient with Armijo backtracking: gd with accel = nesterov."
        ),
        options=NesterovOptions,
        notes=(
            "Nesterov's accelerated gradient preset (gd with accel = nesterov): momentum "
            "(k - 1)/(k + 2), restarted when the cost rises; Armijo backtracking at the "
            "extrapolated point; same compiled loop and C as gd and rcprop"
        ),
    )
