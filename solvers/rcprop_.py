"""RCPROP (paper Algorithm 1; Bailey 2015) and plain RPROP (eq. 19-20), compiled end to end.

The whole iteration loop is one numba function that calls the cost and gradient through a C function
pointer: no Python interpreter runs between iterations, so a timed solve measures the algorithm, not
CPython. Two interchangeable gradients (option ``gradient``): the shared CasADi problem's own cost
and gradient as generated C (:mod:`solvers.codegen`, the default), or the hand-written costate
recursion of :mod:`solvers.adjoint`, which ``tests/test_gradient.py`` proves equal to it.

Choices where the paper is open (SPEC section 3), each an option:

- convergence test ``max |g| <= delta`` (the paper prints ``max(dH/du) <= delta``);
- the first iteration steps ``u - sign(g) Delta_0`` from the warm start with no acceptance test;
- step sizes restart from ``Delta_0`` at every closed-loop step;
- on reaching ``I_max`` the last accepted point (the lowest ``J`` seen) is returned.

Iterations: ``I_max`` steps, each followed by one cost-and-gradient evaluation, after one evaluation
at the warm start (so at most ``I_max + 1`` evaluations).

Status mapping: exit 0 ``max|g| <= delta`` -> CONVERGED; exit 1 ``I_max`` reached ->
BUDGET_EXHAUSTED; exit 2 every step size at ``Delta_min`` and no decrease -> STALLED; exit 3 a
non-finite cost or gradient -> NONFINITE.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from solvers.adjoint import cost_grad_ptr, handwritten_param, pack
from solvers.base import SolveResult, Status, register, require
from solvers.errors import ConfigError
from solvers.problem import OCP

# Layout of the packed option vector.
O_ETA_P, O_ETA_M, O_DMIN, O_DMAX, O_DELTA, O_IMAX, O_D0, O_ROBUST = range(8)
EXIT_CONVERGED, EXIT_BUDGET, EXIT_STALLED, EXIT_NONFINITE = range(4)
_STATUS = {
    EXIT_CONVERGED: Status.CONVERGED,
    EXIT_BUDGET: Status.BUDGET_EXHAUSTED,
    EXIT_STALLED: Status.STALLED,
    EXIT_NONFINITE: Status.NONFINITE,
}
# Trace columns: cost, max|g|, min Delta, max Delta, backtrack (1 where the evaluation was rejected).
TRACE_COLS = 5


@intrinsic
def call_fg(typingctx, addr, w, p, g):
    """Call the C function ``double f(double* w, double* p, double* g)`` at address ``addr``.

    Passing the address as an integer (rather than a ctypes function object, which numba unboxes
    at about 1.5 us a call) keeps the kernel's call overhead near that of plain arrays, and keeps
    one cached compilation for every problem and both gradients.
    """
    sig = types.float64(addr, w, p, g)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [i8p, i8p, i8p])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fptr, [builder.inttoptr(a, i8p) for a in args[1:]])

    return sig, codegen


def function_address(fn: ctypes._CFuncPtr) -> int:
    """The address of a ctypes function, for :func:`rprop_solve`."""
    return ctypes.cast(fn, ctypes.c_void_p).value


@njit(cache=True)
def rprop_solve(fg, w0, p, opt, trace):
    """Algorithm 1 (``opt[O_ROBUST] = 1``) or plain RPROP eq. 19-20 (``0``) from the warm start ``w0``.

    ``fg`` is the address of a C function ``double fg(w, p, g)``: the cost at ``w``, its gradient
    written into ``g`` (:mod:`solvers.codegen` or :data:`solvers.adjoint.cost_grad_ptr`; see
    :func:`function_address`); ``p`` its parameters.
    Returns ``(w, J, max|g| at w, iterations, backtracks, exit code)`` and fills ``trace`` row ``i``
    with the evaluation after iteration ``i`` (row 0: the warm start).
    """
    n = w0.shape[0]
    eta_p = opt[O_ETA_P]
    eta_m = opt[O_ETA_M]
    dmin = opt[O_DMIN]
    dmax = opt[O_DMAX]
    delta = opt[O_DELTA]
    imax = int(opt[O_IMAX])
    robust = opt[O_ROBUST] > 0.5

    u = w0.copy()
    g = np.empty(n)
    J = call_fg(fg, u.ctypes.data, p.ctypes.data, g.ctypes.data)
    gmax = _absmax(g)
    d = np.full(n, opt[O_D0])
    _trace_row(trace, 0, J, gmax, d, 0.0)
    if not (np.isfinite(J) and np.isfinite(gmax)):
        return u, J, gmax, 0, 0, EXIT_NONFINITE
    if gmax <= delta:
        return u, J, gmax, 0, 0, EXIT_CONVERGED

    # the accepted point (lowest J seen) and its gradient
    ua = u.copy()
    ga = g.copy()
    Ja = J
    gmax_a = gmax
    up = w0.copy()  # plain RPROP: each coordinate's previous value
    backtracks = 0
    for i in range(n):  # first step: no previous point, no acceptance test
        u[i] = ua[i] - np.sign(ga[i]) * d[i]
    for it in range(1, imax + 1):
        J = call_fg(fg, u.ctypes.data, p.ctypes.data, g.ctypes.data)
        gmax = _absmax(g)
        if not (np.isfinite(J) and np.isfinite(gmax)):
            _trace_row(trace, it, J, gmax, d, 0.0)
            return ua, Ja, gmax_a, it, backtracks, EXIT_NONFINITE
        if robust:
            if gmax <= delta:
                _trace_row(trace, it, J, gmax, d, 0.0)
                return u.copy(), J, gmax, it, backtracks, EXIT_CONVERGED
            if J > Ja - delta * np.min(d):  # the last step did not pay off
                _trace_row(trace, it, J, gmax, d, 1.0)
                if np.max(d) <= dmin:  # every step size at its floor
                    return ua, Ja, gmax_a, it, backtracks, EXIT_STALLED
                backtracks += 1
                for i in range(n):  # global backtrack
                    d[i] = max(eta_m * d[i], dmin)
                    u[i] = ua[i] - np.sign(ga[i]) * d[i]
                continue
            for i in range(n):
                s = ga[i] * g[i]
                if s > 0.0:
                    d[i] = min(eta_p * d[i], dmax)
                elif s < 0.0:
                    d[i] = max(eta_m * d[i], dmin)
            _trace_row(trace, it, J, gmax, d, 0.0)
            ua[:] = u
            ga[:] = g
            Ja = J
            gmax_a = gmax
            for i in range(n):
                u[i] = ua[i] - np.sign(ga[i]) * d[i]
        else:
            # eq. 19-20: per-coordinate sign test; where the sign flips, that coordinate returns to
            # its previous value and its gradient is zeroed so the next step does not shrink twice
            if J < Ja:
                ua[:] = u
                Ja = J
                gmax_a = gmax
            if gmax <= delta:
                _trace_row(trace, it, J, gmax, d, 0.0)
                return u.copy(), J, gmax, it, backtracks, EXIT_CONVERGED
            flips = 0.0
            for i in range(n):
                s = ga[i] * g[i]  # ga: the previous gradient (zero after a flip)
                if s < 0.0:
                    d[i] = max(eta_m * d[i], dmin)
                    u[i] = up[i]
                    ga[i] = 0.0
                    flips += 1.0
                else:
                    if s > 0.0:
                        d[i] = min(eta_p * d[i], dmax)
                    up[i] = u[i]
                    u[i] = u[i] - np.sign(g[i]) * d[i]
                    ga[i] = g[i]
            backtracks += int(flips > 0.0)
            _trace_row(trace, it, J, gmax, d, flips)
    return ua, Ja, gmax_a, imax, backtracks, EXIT_BUDGET


@njit(cache=True, inline="always")
def _absmax(g):
    """``max |g|`` without the temporary array of ``np.max(np.abs(g))``."""
    m = 0.0
    for x in g:
        a = abs(x)
        if a > m or np.isnan(a):  # a NaN propagates
            m = a
    return m


@njit(cache=True)
def _trace_row(trace, i, J, gmax, d, flag):
    if i < trace.shape[0]:
        trace[i, 0] = J
        trace[i, 1] = gmax
        trace[i, 2] = np.min(d)
        trace[i, 3] = np.max(d)
        trace[i, 4] = flag


@register
class Rcprop:
    """RCPROP, Algorithm 1: sign-based steps with global backtracking (SPEC section 3)."""

    name: ClassVar[str] = "rcprop"
    ROBUST: ClassVar[bool] = True
    HARD_CONSTRAINTS: ClassVar[bool] = False  # penalties only: asking for hard limits is an error
    DEFAULTS: ClassVar[Mapping[str, Any]] = {
        "eta_plus": 1.6,
        "eta_minus": 0.5,
        "Delta_min": 1e-10,
        "Delta_max": 15.0,
        "delta": 1e-6,
        "I_max": 20,
        "Delta_0": 0.1,
        # codegen: the shared CasADi problem's cost and gradient as generated C (needs a C
        # compiler); handwritten: the costate recursion of solvers.adjoint, tested equal to it
        "gradient": "codegen",
    }
    NOTES: ClassVar[str] = (
        "numba-compiled Algorithm 1 loop calling the cost and gradient through a C function "
        "pointer: CasADi-generated C of the shared problem (gradient = codegen, default) or the "
        "hand-written costate recursion, eq. 9-11/17-18 (gradient = handwritten); Delta_0 restarts "
        "every closed-loop step"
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

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        if ocp.spec.constraints == "hard":
            raise ConfigError(
                f'{self.name} has no hard constraints: use constraints = "penalty" or "none"'
            )
        self.ocp = ocp
        self.options = dict(options)
        o = self.options
        if o["gradient"] == "codegen":
            from solvers.codegen import load_cost_grad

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
        self._zeros = np.zeros(ocp.spec.n_u)
        self._iters = 0
        # compile (or load from numba's cache) now, so that build time is not charged to step 1
        p = self._param(np.zeros(6), np.zeros((ocp.spec.Np + 1, 6)))
        rprop_solve(self._fg, self._zeros, p, self._opt, self._trace)

    def _param(self, state: np.ndarray, ref_window: np.ndarray) -> np.ndarray:
        """The gradient's parameter vector, written into one reused buffer (no allocation)."""
        p, o = self._p, self._p0
        p[o : o + 6] = state
        p[o + 6 :] = ref_window.reshape(-1)
        return p

    @property
    def native_options(self) -> dict[str, Any]:
        return {}

    def kernel_inputs(
        self, state: np.ndarray, ref_window: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """``(fg, p, opt, trace)``: what :meth:`solve` hands :func:`rprop_solve` after the warm start,
        for benchmarks that call the kernel with no backend around it (``p`` is a copy)."""
        return self._fg, self._param(state, ref_window).copy(), self._opt, self._trace

    def solve(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None
    ) -> SolveResult:
        w0 = self._zeros if warm is None else warm
        w, J, gmax, it, bt, code = rprop_solve(
            self._fg, w0, self._param(state, ref_window), self._opt, self._trace
        )
        self._iters = it
        return SolveResult(w, J, _STATUS[code], it, kkt=gmax, extras={"backtracks": bt})

    def iteration_times(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None, iterations: int
    ) -> list[float]:
        """Seconds from the start of a solve to the end of each iteration ``0..iterations``.

        For a ``--trace`` pass only: the compiled loop has no clock, so iteration ``i`` is timed as
        the same solve stopped after ``i`` iterations (best of three).
        """
        w0 = self._zeros if warm is None else warm
        opt = self._opt.copy()
        p = self._param(state, ref_window).copy()
        scratch = np.empty_like(self._trace)
        out = []
        for i in range(iterations + 1):
            opt[O_IMAX] = i
            best = np.inf
            for _ in range(3):
                t0 = time.perf_counter_ns()
                rprop_solve(self._fg, w0, p, opt, scratch)
                best = min(best, time.perf_counter_ns() - t0)
            out.append(best * 1e-9)
        return out

    def trace(self) -> list[dict[str, float]]:
        t = self._trace
        return [
            {
                "iteration": i,
                "cost": t[i, 0],
                "measure": t[i, 1],
                "delta_min": t[i, 2],
                "delta_max": t[i, 3],
                "backtrack": t[i, 4],
            }
            for i in range(self._iters + 1)
        ]


@register
class Rprop(Rcprop):
    """Plain RPROP (eq. 19-20): per-coordinate sign test, no global backtracking."""

    name: ClassVar[str] = "rprop"
    ROBUST: ClassVar[bool] = False
    NOTES: ClassVar[str] = (
        "plain RPROP (eq. 19-20) in the same compiled loop as rcprop; returns the lowest-cost "
        "point it evaluated"
    )
