"""The compiled RPROP/RCPROP and iRprop- loops (numba), calling the cost and gradient through a C pointer.

One cached compilation serves every problem and both gradients: the loop receives the address of a
C function ``double fg(const double* w, const double* p, double* g)`` as an integer. Imported only
when an :mod:`solvers.rcprop_` backend is built (numba takes about half a second to load).
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

# Layout of the packed option vector.
O_ETA_P, O_ETA_M, O_DMIN, O_DMAX, O_DELTA, O_IMAX, O_D0, O_ROBUST = range(8)
EXIT_CONVERGED, EXIT_BUDGET, EXIT_STALLED, EXIT_NONFINITE = range(4)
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


def buffer_table(fn: int, offset: int, *arrays: np.ndarray) -> np.ndarray:
    """The int64 table an ``*_entry`` function reads its fixed inputs from: ``[fn, offset]``, then
    per array its address, its length (rows) and its columns (0 for a vector).

    A compiled loop's ``solve`` passes this one array instead of its six or seven buffers: numba
    unboxes each array argument at about 0.1 us, the views made from the table inside compiled
    code cost nothing. The arrays must be float64 and C-contiguous. The table keeps them alive (its
    memory is a ctypes array that holds them), so it never outlives what it points to.
    """
    row = [fn, offset]
    for a in arrays:
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.ndim > 2:
            raise ValueError(
                "a compiled loop's buffers are C-contiguous float64 vectors or matrices"
            )
        row += [a.ctypes.data, a.shape[0], a.shape[1] if a.ndim == 2 else 0]
    memory = (ctypes.c_int64 * len(row))(*row)
    memory.arrays = arrays  # the table's base is this memory: the arrays live as long as the table
    return np.frombuffer(memory, dtype=np.int64)


@intrinsic
def _float_pointer(typingctx, addr):
    """The integer ``addr`` as a ``double*`` (for :func:`numba.carray`)."""
    sig = types.CPointer(types.float64)(addr)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


@njit(cache=True, inline="always")
def table_vector(table, k):
    """The ``k``-th array of a :func:`buffer_table`, a vector, as an array over its memory."""
    return carray(_float_pointer(table[2 + 3 * k]), (table[3 + 3 * k],))


@njit(cache=True, inline="always")
def table_matrix(table, k):
    """The ``k``-th array of a :func:`buffer_table`, a matrix, as an array over its memory."""
    return carray(_float_pointer(table[2 + 3 * k]), (table[3 + 3 * k], table[4 + 3 * k]))


@njit(cache=True)
def put_param(p, o, state, window):
    """Write the measured state (6) at ``p[o:o+6]`` and the reference window ``(Np + 1, 6)`` row by
    row after it, to the end of ``p``: the parameter vector of every compiled loop, written in
    compiled code by the ``*_entry`` functions (a ValueError, not a broadcast, when the shapes do
    not fill ``p`` exactly)."""
    nx = state.shape[0]
    if window.shape[1] != nx or o + nx + window.size != p.shape[0]:
        raise ValueError("reference window or state of the wrong shape for the parameter vector")
    for i in range(nx):
        p[o + i] = state[i]
    k = o + nx
    for a in range(window.shape[0]):
        for b in range(nx):
            p[k] = window[a, b]
            k += 1


@njit(cache=True, inline="always")
def p_opt_trace(table, state, window):
    """``(p, opt, trace)`` of a :func:`buffer_table` of these three, ``p`` written with the state
    and window (:func:`put_param`): the fixed inputs of every loop of the form
    ``solve(fg, w0, p, opt, trace)``."""
    p, opt, trace = table_vector(table, 0), table_vector(table, 1), table_matrix(table, 2)
    put_param(p, table[1], state, window)
    return p, opt, trace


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
    gmax = _absmax(g)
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
        gmax = _absmax(g)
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
