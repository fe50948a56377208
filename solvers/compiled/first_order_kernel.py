"""The compiled first-order loop (numba): gradient descent or Nesterov's accelerated gradient, Armijo.

The machinery of :mod:`solvers.compiled.rcprop_kernel`: the loop receives the address of the shared
problem's C function ``double fg(const double* w, const double* p, double* g)`` (CasADi-generated,
:func:`solvers.compiled.codegen.load_cost_grad`) as an integer and calls it through
:func:`solvers.compiled.ccall.call_fg`. One cached compilation serves every problem. Imported only
when a :mod:`solvers.compiled.first_order` backend is built.

One iteration: from the base point ``y`` (gradient descent: the current iterate ``x``; Nesterov:
``x + beta (x - x_prev)``), the trial ``y - t g(y)`` is accepted if it meets Armijo's
``J(y - t g) <= J(y) - c1 t |g|^2``; else ``t`` is halved, at most ``max_ls`` times. Near the optimum
the decrease falls below the cost's resolution: as :mod:`solvers.compiled.gn_kernel` does, a trial within
``10 eps |J|`` of the test passes, but (a gradient step, unlike a Gauss-Newton one, can overshoot
there unseen) only if it also lowers ``max|g|``; otherwise a step a little too long for the
largest curvature is taken again and again and ``max|g|`` stalls at about 1e-7 on ``eight``. An
iteration whose first trial passed lets the next one try twice that step (so the step grows back
after the penalty phase); otherwise the next one starts from the step taken. ``t0`` is the first
trial of a solve. Nesterov's momentum is ``beta = (k - 1) / (k + 2)``, ``k`` the iterations since
the last restart, restarted (``k = 0``) whenever an accepted iterate costs more than the one before
it (O'Donoghue and Candès 2015, function-value restart), since with a line search the accelerated
sequence is not monotone.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.compiled.ccall import absmax, call_fg, p_opt_trace

# Layout of the packed option vector.
O_MAX_ITER, O_TOL, O_T0, O_MAX_LS, O_C1, O_NESTEROV = range(6)
EXIT_CONVERGED, EXIT_BUDGET, EXIT_STALLED, EXIT_NONFINITE = range(4)
# Trace columns: cost and max|g| at the iterate, rejected trials before the step taken, the step
# length t taken, momentum restart (1 where the iterate cost more than the previous one, Nesterov).
TRACE_COLS = 5
# As solvers.compiled.gn_kernel.CMP_EPS: a difference within 10 machine epsilons of |J| is no difference.
CMP_EPS = 10.0 * np.finfo(np.float64).eps
# Halving of a rejected trial step, and growth of the next iteration's first trial.
SHRINK = 0.5
GROW = 2.0


@njit(cache=True)
def fo_solve(fg, w0, p, opt, trace):
    """Gradient descent (``opt[O_NESTEROV] = 0``) or Nesterov's accelerated gradient (``1``), each
    step by Armijo backtracking, from the warm start ``w0``.

    ``fg`` is the address of ``double fg(w, p, g)`` (see :func:`solvers.compiled.rcprop_kernel.
    function_address`), ``p`` its parameters. Returns ``(w, J, max|g| at w, iterations, rejected
    trials, exit code)`` and fills ``trace`` row ``i`` with the iterate after iteration ``i`` (row
    0: the warm start; at a STALLED exit the last row is the trial rejected).

    Exits: ``max|g| <= tol`` at the warm start or an iterate (EXIT_CONVERGED, returning it);
    ``max_iter`` steps taken (EXIT_BUDGET); Armijo not met after ``max_ls`` halvings (EXIT_STALLED);
    a non-finite cost or gradient at the warm start or at an accepted iterate (EXIT_NONFINITE). All
    but the first return the lowest-cost iterate (gradient descent: the last one).
    """
    n = w0.shape[0]
    imax = int(opt[O_MAX_ITER])
    tol = opt[O_TOL]
    t = opt[O_T0]
    max_ls = int(opt[O_MAX_LS])
    c1 = opt[O_C1]
    nesterov = opt[O_NESTEROV] > 0.5

    x = w0.copy()
    g = np.empty(n)
    J = call_fg(fg, x.ctypes.data, p.ctypes.data, g.ctypes.data)
    gmax = absmax(g)
    _trace_row(trace, 0, J, gmax, 0.0, 0.0, 0.0)
    if not (np.isfinite(J) and np.isfinite(gmax)):
        return x, J, gmax, 0, 0, EXIT_NONFINITE
    if gmax <= tol:
        return x, J, gmax, 0, 0, EXIT_CONVERGED

    xb = x.copy()  # the lowest-cost iterate
    Jb = J
    gmax_b = gmax
    xp = x.copy()  # the previous iterate (momentum)
    y = x.copy()  # the base point of the line search, its cost and gradient
    Jy = J
    gy = g.copy()
    xt = np.empty(n)
    gt = np.empty(n)
    k = 0
    rejected = 0
    for it in range(1, imax + 1):
        gg = 0.0
        for i in range(n):
            gg += gy[i] * gy[i]
        trials = 0
        while True:
            for i in range(n):
                xt[i] = y[i] - t * gy[i]
            Jt = call_fg(fg, xt.ctypes.data, p.ctypes.data, gt.ctypes.data)
            # False for NaN: a non-finite trial is rejected as well
            excess = Jt - Jy + c1 * t * gg
            if excess <= 0.0:
                break
            if excess <= CMP_EPS * abs(Jy) and absmax(gt) < absmax(gy):
                break  # equal cost to rounding, and a smaller gradient
            if trials >= max_ls:
                _trace_row(trace, it, Jt, np.nan, trials, t, 0.0)
                return xb, Jb, gmax_b, it, rejected, EXIT_STALLED
            trials += 1
            t *= SHRINK
        rejected += trials
        gmax = absmax(gt)
        restart = 0.0
        if nesterov and Jt > J:
            k = 0
            restart = 1.0
        xp[:] = x
        x[:] = xt
        J = Jt
        _trace_row(trace, it, J, gmax, trials, t, restart)
        if not np.isfinite(gmax):
            return xb, Jb, gmax_b, it, rejected, EXIT_NONFINITE
        if J < Jb:
            xb[:] = x
            Jb = J
            gmax_b = gmax
        if gmax <= tol:
            return x.copy(), J, gmax, it, rejected, EXIT_CONVERGED
        if trials == 0:
            t *= GROW
        k += 1
        beta = (k - 1.0) / (k + 2.0) if nesterov else 0.0
        if beta > 0.0:
            for i in range(n):
                y[i] = x[i] + beta * (x[i] - xp[i])
            Jy = call_fg(fg, y.ctypes.data, p.ctypes.data, gy.ctypes.data)
            if np.isfinite(Jy) and np.isfinite(absmax(gy)):
                continue
            k = 0  # a non-finite extrapolated point: restart from the iterate
        y[:] = x
        Jy = J
        gy[:] = gt
    return xb, Jb, gmax_b, imax, rejected, EXIT_BUDGET


@njit(cache=True)
def fo_entry(table, w0, state, window):
    """:func:`fo_solve` as :func:`solvers.compiled.rcprop_kernel.rprop_entry` runs RCPROP's loop."""
    return fo_solve(table[0], w0, *p_opt_trace(table, state, window))


@njit(cache=True)
def _trace_row(trace, i, J, gmax, rejected, t, restart):
    if i < trace.shape[0]:
        trace[i, 0] = J
        trace[i, 1] = gmax
        trace[i, 2] = rejected
        trace[i, 3] = t
        trace[i, 4] = restart
