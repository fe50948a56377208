"""RCPROP (paper Algorithm 1; Bailey 2015), plain RPROP (eq. 19-20) and iRprop-, compiled end to end.

The whole iteration loop is one numba function that calls the cost and gradient through a C function
pointer: no Python interpreter runs between iterations, so a timed solve measures the algorithm, not
CPython. Two interchangeable gradients (option ``gradient``): the shared CasADi problem's own cost
and gradient as generated C (:mod:`solvers.compiled.codegen`, the default), or the hand-written costate
recursion of :mod:`solvers.problem.adjoint`, which ``tests/test_gradient.py`` proves equal to it.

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

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from solvers.base import Status
from solvers.compiled.loop import CompiledLoop, exit_statuses
from solvers.registry import require

if TYPE_CHECKING:
    from solvers.problem.ocp import OCP


def exit_status() -> dict[int, Status]:
    """The kernel's exit codes as the project's statuses."""
    from solvers.compiled import rcprop_kernel as k

    return exit_statuses(k)


#: The RPROP variants of the ``rprop`` backend's ``variant`` option.
VARIANTS = ("rprop", "irprop-")


class Rprop(CompiledLoop):
    """Plain RPROP (eq. 19-20): per-coordinate sign test, no global backtracking (or iRprop-)."""

    name: ClassVar[str] = "rprop"
    ROBUST: ClassVar[bool] = False
    HARD_CONSTRAINTS: ClassVar[bool] = False  # penalties only: asking for hard limits is an error
    _COMMON: ClassVar[Mapping[str, Any]] = {
        "eta_plus": 1.6,
        "eta_minus": 0.5,
        "Delta_min": 1e-10,
        "Delta_max": 15.0,
        "delta": 1e-6,
        "I_max": 20,
        "Delta_0": 0.1,
        # codegen: the shared CasADi problem's cost and gradient as generated C (needs a C
        # compiler); handwritten: the costate recursion of solvers.problem.adjoint, tested equal to it
        "gradient": "codegen",
    }
    DEFAULTS: ClassVar[Mapping[str, Any]] = {
        **_COMMON,
        # rprop: eq. 20's weight-backtracking on a sign change; irprop-: Igel and Hüsken's
        # iRprop-, no step on that coordinate instead
        "variant": "rprop",
    }
    #: The accuracy knob a work-precision study sweeps (``run --precision``).
    LADDER: ClassVar[Mapping[str, tuple[Any, ...]]] = {"I_max": (1, 2, 5, 10, 20, 50, 100, 200)}
    TRACE_FIELDS: ClassVar[tuple[str, ...]] = (
        "cost",
        "measure",
        "delta_min",
        "delta_max",
        "backtrack",
    )
    NOTES: ClassVar[str] = (
        "plain RPROP (eq. 19-20) in the same compiled loop as rcprop (variant = irprop-: "
        "iRprop-, Igel and Hüsken 2000); returns the lowest-cost point it evaluated"
    )

    @classmethod
    def check_options(cls, o: Mapping[str, Any]) -> None:
        p = cls.name
        require(o["eta_plus"] > 1.0, f"{p}.eta_plus must be > 1, got {o['eta_plus']}")
        require(
            0.0 < o["eta_minus"] < 1.0, f"{p}.eta_minus must be in (0, 1), got {o['eta_minus']}"
        )
        require(o["Delta_min"] > 0.0, f"{p}.Delta_min must be > 0, got {o['Delta_min']}")
        require(
            o["Delta_max"] >= o["Delta_min"],
            f"{p}.Delta_max must be >= Delta_min, got {o['Delta_max']}",
        )
        require(o["Delta_0"] > 0.0, f"{p}.Delta_0 must be > 0, got {o['Delta_0']}")
        require(o["delta"] >= 0.0, f"{p}.delta must be >= 0, got {o['delta']}")
        require(o["I_max"] >= 1, f"{p}.I_max must be >= 1, got {o['I_max']}")
        require(
            o["gradient"] in ("codegen", "handwritten"),
            f"{p}.gradient must be codegen or handwritten, got {o['gradient']!r}",
        )
        if "variant" in cls.DEFAULTS:  # rcprop has none
            require(
                o["variant"] in VARIANTS,
                f"{p}.variant must be {' or '.join(VARIANTS)}, got {o['variant']!r}",
            )

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        from solvers.compiled.loop import require_penalties

        require_penalties(self.name, ocp)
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

        self.ocp = ocp
        self.options = dict(options)
        o = self.options
        self._solve, self._entry = (
            (irprop_minus_solve, irprop_minus_entry)
            if o.get("variant") == "irprop-"
            else (rprop_solve, rprop_entry)
        )
        self._status = exit_status()
        if o["gradient"] == "codegen":
            from solvers.compiled.codegen import load_cost_grad

            self._lib, fn = load_cost_grad(ocp.cost_grad)  # the library stays loaded with self
            self._prm = None
        else:
            self._lib, fn = None, cost_grad_ptr.ctypes
            self._prm = pack(ocp.spec)
        self._fg = function_address(fn)
        self._p0 = 0 if self._prm is None else self._prm.size
        self._p = (
            handwritten_param(self._prm, np.zeros(ocp.spec.n_p))
            if self._prm is not None
            else np.zeros(ocp.spec.n_p)
        )
        self._opt = np.array(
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
        self._trace = np.full((o["I_max"] + 1, TRACE_COLS), np.nan)
        self._cap = O_IMAX
        self._load_kernel()


class Irprop(Rprop):
    """iRprop- (Igel and Hüsken 2000): rprop with variant = irprop-, no weight-backtracking."""

    name: ClassVar[str] = "irprop"
    DEFAULTS: ClassVar[Mapping[str, Any]] = {**Rprop.DEFAULTS, "variant": "irprop-"}
    NOTES: ClassVar[str] = (
        "iRprop- preset (rprop with variant = irprop-): on a sign change the step of that "
        "coordinate shrinks and its stored derivative is zeroed (no step on it that iteration); "
        "same compiled loop machinery, C and stop rule as rprop; returns the lowest-cost point "
        "it evaluated"
    )


class Rcprop(Rprop):
    """RCPROP, Algorithm 1: sign-based steps with global backtracking (docs/paper.md#rcprop-algorithm-1)."""

    name: ClassVar[str] = "rcprop"
    ROBUST: ClassVar[bool] = True
    DEFAULTS: ClassVar[Mapping[str, Any]] = dict(Rprop._COMMON)  # the paper's options, no variant
    NOTES: ClassVar[str] = (
        "numba-compiled Algorithm 1 loop calling the cost and gradient through a C function "
        "pointer: CasADi-generated C of the shared problem (gradient = codegen, default) or the "
        "hand-written costate recursion, eq. 9-11/17-18 (gradient = handwritten); Delta_0 restarts "
        "every closed-loop step"
    )
