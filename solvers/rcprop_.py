"""RCPROP (paper Algorithm 1; Bailey 2015) and plain RPROP (eq. 19-20), compiled end to end.

The whole iteration loop is one numba function calling the compiled costate gradient of
:mod:`solvers.adjoint`: no Python interpreter runs between iterations, so a timed solve measures the
algorithm, not CPython. ``tests/test_gradient.py`` proves that gradient equal to the shared CasADi
problem's.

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

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numba import njit

from solvers.adjoint import cost_grad, pack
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


@njit(cache=True)
def rprop_solve(w0, q0, ref, prm, opt, trace):
    """Algorithm 1 (``opt[O_ROBUST] = 1``) or plain RPROP eq. 19-20 (``0``) from the warm start ``w0``.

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
    J = cost_grad(u, q0, ref, prm, g)
    gmax = np.max(np.abs(g))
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
        J = cost_grad(u, q0, ref, prm, g)
        gmax = np.max(np.abs(g))
        if not (np.isfinite(J) and np.isfinite(gmax)):
            _trace_row(trace, it, J, gmax, d, 0.0)
            return ua, Ja, gmax_a, it, backtracks, EXIT_NONFINITE
        if robust:
            if gmax <= delta:
                _trace_row(trace, it, J, gmax, d, 0.0)
                return u.copy(), J, gmax, it, backtracks, EXIT_CONVERGED
            if J > Ja - delta * np.min(d):  # the last step did not pay off
                _trace_row(trace, it, J, gmax, d, 1.0)
                if np.all(d <= dmin):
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
    }
    NOTES: ClassVar[str] = (
        "numba-compiled loop and hand-written costate gradient (eq. 9-11, 17-18), tested equal to "
        "the shared CasADi problem's gradient; Delta_0 restarts every closed-loop step"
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

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        if ocp.spec.constraints == "hard":
            raise ConfigError(
                f'{self.name} has no hard constraints: use constraints = "penalty" or "none"'
            )
        self.ocp = ocp
        self.options = dict(options)
        o = self.options
        self._prm = pack(ocp.spec)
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
        q0 = np.zeros(6)
        ref = np.zeros((ocp.spec.Np + 1, 6))
        rprop_solve(self._zeros, q0, ref, self._prm, self._opt, self._trace)

    @property
    def native_options(self) -> dict[str, Any]:
        return {}

    def solve(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None
    ) -> SolveResult:
        w0 = self._zeros if warm is None else warm
        w, J, gmax, it, bt, code = rprop_solve(
            w0, state, ref_window, self._prm, self._opt, self._trace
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
        import time

        w0 = self._zeros if warm is None else warm
        opt = self._opt.copy()
        scratch = np.empty_like(self._trace)
        out = []
        for i in range(iterations + 1):
            opt[O_IMAX] = i
            best = np.inf
            for _ in range(3):
                t0 = time.perf_counter_ns()
                rprop_solve(w0, state, ref_window, self._prm, opt, scratch)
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
