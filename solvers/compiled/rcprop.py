"""RCPROP (paper Algorithm 1; Bailey 2015), plain RPROP (eq. 19-20) and iRprop-, compiled end to end.

The whole iteration loop is one numba function that calls the cost and gradient through a C function
pointer: no Python interpreter runs between iterations, so a timed solve measures the algorithm, not
CPython. Two interchangeable gradients (option ``gradient``): the shared CasADi problem's own cost
and gradient as generated C (:mod:`solvers.compiled.codegen`, the default), or the hand-written costate
recursion of :mod:`solvers.problem.adjoint`, which ``tests/test_gradient.py`` proves equal to it.

The generated C comes in two forms of the same function ``double f(w, p, g)`` (option
``expression``): ``"flat"``, one expression of the whole horizon and its gradient, without loops
(:func:`solvers.compiled.codegen.c_source`), whose compile time grows faster than the horizon
and the model; ``"stagewise"``, the C of one stage's step, cost and vector-Jacobian product and a
loop over the stages with a backward pass of costates (:mod:`solvers.compiled.cost_stages`), the
same size at every horizon; ``"auto"`` (the default), flat up to
:data:`~solvers.compiled.cost_stages.FLAT_MAX_INSTRUCTIONS` instructions of the flat form (the
paper's problems), stage-wise beyond.

Choices where the paper is open (docs/paper.md#choices-where-the-paper-is-open), each an option:

- convergence test ``max |g| <= delta`` (the paper prints ``max(dH/du) <= delta``);
- the first iteration steps ``u - sign(g) Delta_0`` from the warm start with no acceptance test;
- step sizes restart from ``Delta_0`` at every closed-loop step;
- on reaching ``I_max`` the last accepted point (the lowest ``J`` seen) is returned.

Iterations: ``I_max`` steps, each followed by one cost-and-gradient evaluation, after one evaluation
at the warm start (so at most ``I_max + 1`` evaluations).

The compiled loop itself is :mod:`solvers.compiled.rcprop_kernel`, imported when a backend is built.

iRprop- (Igel and Hüsken 2000) is an option of the ``rprop`` backend, ``variant = "irprop-"``
(default ``"rprop"``, so every existing figure stays the same), and the preset backend ``irprop``
(``rprop`` with that variant), so that it is listed, run and reported beside ``rprop`` and
``rcprop`` without a sweep: it is RCPROP's nearest relative without a global cost test. On a sign
change it shrinks that coordinate's step and zeroes its stored derivative (no step on it this
iteration) instead of returning it to its previous value. It has a kernel function of its own
(:func:`solvers.compiled.rcprop_kernel.irprop_minus_solve`); RCPROP's loop and options are untouched
(``rcprop`` has no ``variant`` option).

Status mapping: exit 0 ``max|g| <= delta`` -> CONVERGED; exit 1 ``I_max`` reached ->
BUDGET_EXHAUSTED; exit 2 every step size at ``Delta_min`` and no decrease -> STALLED; exit 3 a
non-finite cost or gradient -> NONFINITE.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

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
from solvers.errors import ConfigError


def exit_status() -> dict[int, Status]:
    """The kernel's exit codes as the project's statuses."""
    from solvers.compiled import rcprop_kernel as k

    return exit_statuses(k)


#: The RPROP variants of the ``rprop`` backend's ``variant`` option.
VARIANTS = ("rprop", "irprop-")


@dataclass(frozen=True)
class RcpropOptions:
    """The paper's options (Algorithm 1, eq. 19-20), shared by every RPROP backend."""

    eta_plus: float = checked(1.6, gt=1)
    eta_minus: float = checked(0.5, gt=0, lt=1)
    Delta_min: float = checked(1e-10, gt=0)
    Delta_max: float = checked(15.0, at_least="Delta_min")
    delta: float = checked(1e-6, ge=0)
    I_max: int = checked(20, ge=1)
    Delta_0: float = checked(0.1, gt=0)
    # codegen: the shared CasADi problem's cost and gradient as generated C (needs a C
    # compiler); handwritten: the costate recursion of solvers.problem.adjoint, tested equal to it
    gradient: str = checked("codegen", choices=("codegen", "handwritten"))
    # the form of the generated C (gradient = codegen): flat (one expression of the whole
    # horizon), stagewise (C of one stage, a loop over the stages and their costates: its size
    # independent of the horizon), auto (flat up to FLAT_MAX_INSTRUCTIONS instructions)
    expression: str = checked("auto", choices=EXPRESSIONS)


@dataclass(frozen=True)
class RpropOptions(RcpropOptions):
    """RCPROP's options and the variant."""

    # rprop: eq. 20's weight-backtracking on a sign change; irprop-: Igel and Hüsken's
    # iRprop-, no step on that coordinate instead
    variant: str = checked("rprop", choices=VARIANTS)


@dataclass(frozen=True)
class IrpropOptions(RpropOptions):
    """The ``irprop`` preset: ``variant = "irprop-"``."""

    variant: str = checked("irprop-", choices=VARIANTS)


class Rprop(CompiledLoop):
    """Plain RPROP (eq. 19-20): per-coordinate sign test, no global backtracking (or iRprop-)."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="rprop",
        description=(
            "Plain RPROP (eq. 19-20): per-coordinate sign test, no global backtracking "
            "(or iRprop-)."
        ),
        options=RpropOptions,
        notes=(
            "plain RPROP (eq. 19-20) in the same compiled loop as rcprop (variant = irprop-: "
            "iRprop-, Igel and Hüsken 2000); returns the lowest-cost point it evaluated"
        ),
        timed_region=TIMED_REGION,
        hard_constraints=False,  # penalties only: asking for hard limits is an error
        ladder={"I_max": (1, 2, 5, 10, 20, 50, 100, 200)},
    )
    #: Global backtracking (RCPROP) or none (RPROP, iRprop-).
    ROBUST: ClassVar[bool] = False
    TRACE_FIELDS: ClassVar[tuple[str, ...]] = (
        "cost",
        "measure",
        "delta_min",
        "delta_max",
        "backtrack",
    )

    def kernel_setup(self) -> KernelSetup:
        from solvers.compiled.loop import require_penalties

        ocp, o = self.ocp, self.options
        require_penalties(self.info.name, ocp)
        from solvers.compiled.ccall import function_address
        from solvers.compiled.rcprop_kernel import (
            O_IMAX,
            TRACE_COLS,
            irprop_minus_entry,
            irprop_minus_solve,
            rprop_entry,
            rprop_solve,
        )
        from solvers.problem.adjoint import cost_grad_ptr, handwritten_param, pack

        solve, entry = (
            (irprop_minus_solve, irprop_minus_entry)
            if o.get("variant") == "irprop-"
            else (rprop_solve, rprop_entry)
        )
        if o["gradient"] == "codegen":
            from solvers.compiled.cost_stages import load_fg

            lib, fn = load_fg(ocp, o["expression"])  # the library stays loaded with the backend
            prm = None
        else:
            lib, fn = None, cost_grad_ptr.ctypes
            prm = pack(ocp.spec)
        opt = np.array(
            [
                o["eta_plus"],
                o["eta_minus"],
                o["Delta_min"],
                o["Delta_max"],
                o["delta"],
                o["I_max"],
                o["Delta_0"],
                1.0 if self.ROBUST else 0.0,
            ]
        )
        return KernelSetup(
            solve,
            entry,
            exit_status(),
            fn=function_address(fn),
            p=(
                handwritten_param(prm, np.zeros(ocp.spec.n_p))
                if prm is not None
                else np.zeros(ocp.spec.n_p)
            ),
            opt=opt,
            cap=O_IMAX,
            trace=np.full((o["I_max"] + 1, TRACE_COLS), np.nan),
            p0=0 if prm is None else prm.size,
            library=lib,
        )


    @classmethod
    def check_problem(cls, spec: Any, options: Mapping[str, Any]) -> None:
        """The hand-written costate gradient is the robot's own (eq. 9-11, 17-18), and has no
        generated C whose form ``expression`` would choose."""
        handwritten = options.get("gradient") == "handwritten"
        if handwritten and options.get("expression", "auto") != "auto":
            raise ConfigError(
                f"{cls.info.name}.expression={options['expression']}: the form of the generated "
                "C; gradient = handwritten has none (use gradient = codegen)"
            )
        if handwritten and not spec.system.info.handwritten_gradient:
            raise ConfigError(
                f"{cls.info.name}.gradient=handwritten: the hand-written costate gradient is the "
                f"robot's own; model {spec.model!r} has none (use gradient = codegen)"
            )


class Irprop(Rprop):
    """iRprop- (Igel and Hüsken 2000): rprop with variant = irprop-, no weight-backtracking."""

    info: ClassVar[SolverInfo] = dataclasses.replace(
        Rprop.info,
        name="irprop",
        description=(
            "iRprop- (Igel and Hüsken 2000): rprop with variant = irprop-, no "
            "weight-backtracking."
        ),
        options=IrpropOptions,
        notes=(
            "iRprop- preset (rprop with variant = irprop-): on a sign change the step of that "
            "coordinate shrinks and its stored derivative is zeroed (no step on it that "
            "iteration); same compiled loop machinery, C and stop rule as rprop; returns the "
            "lowest-cost point it evaluated"
        ),
    )


class Rcprop(Rprop):
    """RCPROP, Algorithm 1: sign-based steps with global backtracking (docs/paper.md#rcprop-algorithm-1)."""

    info: ClassVar[SolverInfo] = dataclasses.replace(
        Rprop.info,
        name="rcprop",
        description=(
            "RCPROP, Algorithm 1: sign-based steps with global backtracking "
            "(docs/paper.md#rcprop-algorithm-1)."
        ),
        options=RcpropOptions,  # the paper's options, no variant
        notes=(
            "numba-compiled Algorithm 1 loop calling the cost and gradient through a C function "
            "pointer: CasADi-generated C of the shared problem (gradient = codegen, default) or "
            "the hand-written costate recursion, eq. 9-11/17-18 (gradient = handwritten); "
            "Delta_0 restarts every closed-loop step"
        ),
    )
    ROBUST: ClassVar[bool] = True
