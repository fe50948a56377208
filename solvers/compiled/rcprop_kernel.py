"""The compiled RPROP/RCPROP and iRprop- loops (numba), calling the cost and gradient through a C pointer.

One cached compilation serves every problem and both gradients: the loop receives the address of a
C function ``double fg(const double* w, const double* p, double* g)`` as an integer. Imported only
when an :mod:`solvers.compiled.rcprop` backend is built (numba takes about half a second to load).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.compiled.ccall import absmax, call_fg, p_opt_trace

# Layout of the packed option vector.
O_ETA_P, O_ETA_M, O_DMIN, O_DMAX, O_DELTA, O_IMAX, O_D0, O_ROBUST = range(8)
EXIT_CONVERGED, EXIT_BUDGET, EXIT_STALLED, EXIT_NONFINITE = range(4)
# Trace columns: cost, max|g|, min Delta, max Delta, backtrack (1 where the evaluation was rejected).
TRACE_COLS = 5


@njit(cache=True)
def rprop_solve(fg, w0, p, opt, trace):
    """Algorithm 1 (``opt[O_ROBUST] = 1``) or plain RPROP eq. 19-20 (``0``) from the warm start ``w0``.

    ``fg`` is the address of a C function ``double fg(w, p, g)``: the cost at ``w``, its gradient
    written into ``g`` (:mod:`solvers.compiled.codegen` or :data:`solvers.problem.adjoint.cost_grad_ptr`; see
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
    gmax = absmax(g)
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
        gmax = absmax(g)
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


@njit(cache=True)
def irprop_minus_solve(fg, w0, p, opt, trace):
    """iRprop- (Igel and Hüsken 2000) from the warm start ``w0``: :func:`rprop_solve`'s arguments,
    returns and trace (``opt[O_ROBUST]`` is ignored).

    Per coordinate, a gradient sign that agrees with the previous one grows the step (eq. 19); a
    change of sign shrinks it and zeroes the stored gradient, so that coordinate takes no step this
    iteration and is not shrunk again at the next (no weight-backtracking: unlike plain RPROP, the
    coordinate is not returned to its previous value). A function of its own, not a branch of
    :func:`rprop_solve`, so that RCPROP's compiled loop is the same code as before iRprop- existed.
    ``backtracks`` counts the iterations with at least one sign change; trace column 4 holds that
    iteration's number of sign changes.
    """
    n = w0.shape[0]
    eta_p = opt[O_ETA_P]
    eta_m = opt[O_ETA_M]
    dmin = opt[O_DMIN]
    dmax = opt[O_DMAX]
    delta = opt[O_DELTA]
    imax = int(opt[O_IMAX])

    u = w0.copy()
    g = np.empty(n)
    J = call_fg(fg, u.ctypes.data, p.ctypes.data, g.ctypes.data)
    gmax = absmax(g)
    d = np.full(n, opt[O_D0])
    _trace_row(trace, 0, J, gmax, d, 0.0)
    if not (np.isfinite(J) and np.isfinite(gmax)):
        return u, J, gmax, 0, 0, EXIT_NONFINITE
    if gmax <= delta:
        return u, J, gmax, 0, 0, EXIT_CONVERGED

    # the lowest-cost point evaluated, and the previous gradient (zero where the sign flipped)
    ua = u.copy()
    Ja = J
    gmax_a = gmax
    gp = g.copy()
    backtracks = 0
    for i in range(n):  # first step: no previous gradient
        u[i] = u[i] - np.sign(gp[i]) * d[i]
    for it in range(1, imax + 1):
        J = call_fg(fg, u.ctypes.data, p.ctypes.data, g.ctypes.data)
        gmax = absmax(g)
        if not (np.isfinite(J) and np.isfinite(gmax)):
            _trace_row(trace, it, J, gmax, d, 0.0)
            return ua, Ja, gmax_a, it, backtracks, EXIT_NONFINITE
        if J < Ja:
            ua[:] = u
            Ja = J
            gmax_a = gmax
        if gmax <= delta:
            _trace_row(trace, it, J, gmax, d, 0.0)
            return u.copy(), J, gmax, it, backtracks, EXIT_CONVERGED
        flips = 0.0
        for i in range(n):
            s = gp[i] * g[i]
            if s < 0.0:
                d[i] = max(eta_m * d[i], dmin)
                gp[i] = 0.0  # sign(0) = 0: no step on this coordinate
                flips += 1.0
            else:
                if s > 0.0:
                    d[i] = min(eta_p * d[i], dmax)
                gp[i] = g[i]
            u[i] = u[i] - np.sign(gp[i]) * d[i]
        backtracks += int(flips > 0.0)
        _trace_row(trace, it, J, gmax, d, flips)
    return ua, Ja, gmax_a, imax, backtracks, EXIT_BUDGET


@njit(cache=True)
def rprop_entry(table, w0, state, window):
    """:func:`rprop_solve` from ``w0`` on the state and window, in one call from Python: ``table``
    (:func:`buffer_table`) holds ``fg``, where the state goes in ``p``, and ``p``, ``opt`` and
    ``trace``; :func:`put_param` writes ``p``, then the loop runs."""
    return rprop_solve(table[0], w0, *p_opt_trace(table, state, window))


@njit(cache=True)
def irprop_minus_entry(table, w0, state, window):
    """:func:`irprop_minus_solve` as :func:`rprop_entry` runs :func:`rprop_solve`."""
    return irprop_minus_solve(table[0], w0, *p_opt_trace(table, state, window))


@njit(cache=True)
def _trace_row(trace, i, J, gmax, d, flag):
    if i < trace.shape[0]:
        trace[i, 0] = J
        trace[i, 1] = gmax
        trace[i, 2] = np.min(d)
        trace[i, 3] = np.max(d)
        trace[i, 4] = flag
