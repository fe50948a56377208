"""A compiled Newton method to a tight tolerance: the harness's reference solver (not a benchmarked
backend).

It minimises the shared single-shooting cost ``J(w)`` of a problem without hard constraints (eq. 4,
or eq. 16 with its exterior penalties) and calls the same generated C of the cost and its exact
gradient as RCPROP (``double fg(w, p, g)``, :func:`solvers.compiled.cost_stages.load_fg`, in
RCPROP's default form) through a function pointer, in a numba loop. Each iteration:

1. the Hessian: exact, from the generated C of the cost's Hessian (``double fh(w, p, g, H)``,
   :func:`solvers.compiled.codegen.load_cost_grad_hess`) where the problem is small enough for it
   (:func:`solvers.compiled.codegen.hessian_function`; ``fh = 0`` otherwise), else by central differences
   of the exact gradient (``2 n`` more gradient evaluations, column ``j`` from the steps
   ``+-h_j``, ``h_j = eps^(1/3) max(1, |w_j|)``); symmetrised. Where an exterior penalty is at its
   kink, the exact Hessian is that of one side;
2. ``H + tau I`` factorised by Cholesky, ``tau = 0`` when ``H`` is positive definite, else grown
   from ``1e-3 max|diag H|`` by tens until it is (Nocedal and Wright's Algorithm 3.3);
3. the step ``d = -(H + tau I)^-1 g``, with Armijo backtracking ``J(w + t d) <= J(w) + c1 t g'd``
   (``t`` halved; compared within ``10 eps |J|`` as IPOPT compares), or, within the cost's
   rounding noise (``1000 eps |J|``), a trial that lowers ``max|g|``.

It stops when ``max|g| <= tol max(1, |J|)`` on the exact gradient of ``fg`` (CONVERGED) and nowhere
else (relative to the cost above 1: the gradient of a cost of 1e4 carries rounding errors far above
an absolute 1e-10): the
Hessian (exact or by differences) only sets the steps, it never moves the point where the loop
stops. Out of line-search trials or iterations, the answer is a failure, and the reference falls
back to IPOPT for that step (:mod:`benchmarks.harness.optimum`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.compiled.ccall import absmax, call_fg, call_frj
from solvers.compiled.gn_kernel import cholesky, newton_step

# Layout of the packed option vector.
O_MAX_ITER, O_TOL, O_C1, O_MAX_LS, O_COLD_MAX_ITER = range(5)
EXIT_CONVERGED, EXIT_BUDGET, EXIT_STALLED, EXIT_NONFINITE = range(4)
#: Armijo's comparison tolerance, relative to |J| (IPOPT's Compare_le: 10 machine epsilons).
CMP_EPS = 10.0 * np.finfo(np.float64).eps
#: Near the optimum the cost's rounding noise (a sum of many squares: a few 1e-15 relative) hides
#: the decrease a Newton step predicts; a trial within this much of ``|J|`` is accepted when it
#: lowers ``max|g|`` (the stopping measure), so the method does not stall on noise.
NOISE_EPS = 1e3 * np.finfo(np.float64).eps
#: The central-difference step of the Hessian, relative to max(1, |w_j|): its error, about
#: ``h^2 |g'''| + eps |g| / h``, is least near ``eps^(1/3)``.
FD_STEP = np.finfo(np.float64).eps ** (1.0 / 3.0)


@njit(cache=True)
def newton_solve(fg, fh, w0, p, opt):
    """Newton from ``w0``; returns ``(w, J, max|g|, iterations, exit code)``.

    ``fg`` is the address of ``double fg(w, p, g)`` (the cost, its gradient written into ``g``);
    ``fh`` that of ``double fh(w, p, g, H)`` (also the Hessian, into ``H``), or 0: the Hessian by
    central differences of ``fg``'s gradient.
    Exits: EXIT_CONVERGED ``max|g| <= tol``; EXIT_BUDGET ``max_iter`` steps taken; EXIT_STALLED no
    Armijo point in ``max_ls`` halvings, or no descent direction; EXIT_NONFINITE the cost or
    gradient is not finite at ``w0``, or no positive definite shift exists.
    """
    n = w0.shape[0]
    imax = int(opt[O_MAX_ITER])
    tol = opt[O_TOL]
    c1 = opt[O_C1]
    max_ls = int(opt[O_MAX_LS])
    w = w0.copy()
    wt = np.empty(n)
    g = np.empty(n)
    gt = np.empty(n)  # the gradient at a trial point, or at w + h e_j
    gb = np.empty(n)  # the gradient at w - h e_j (or fh's, unused)
    d = np.empty(n)
    inv = np.empty(n)
    H = np.empty((n, n))
    L = np.empty((n, n))
    J = call_fg(fg, w.ctypes.data, p.ctypes.data, g.ctypes.data)
    gmax = absmax(g)
    if not (np.isfinite(J) and np.isfinite(gmax)):
        return w, J, gmax, 0, EXIT_NONFINITE
    for it in range(imax + 1):
        if gmax <= tol * max(1.0, abs(J)):
            return w, J, gmax, it, EXIT_CONVERGED
        if it == imax:
            break
        if fh != 0:  # the exact Hessian (its J and g are not used: fg's are the loop's)
            call_frj(fh, w.ctypes.data, p.ctypes.data, gb.ctypes.data, H.ctypes.data)
        else:  # central differences of the exact gradient, column by column
            for j in range(n):
                h = FD_STEP * max(1.0, abs(w[j]))
                wj = w[j]
                w[j] = wj + h
                hp = w[j] - wj  # the steps actually represented
                call_fg(fg, w.ctypes.data, p.ctypes.data, gt.ctypes.data)
                w[j] = wj - h
                hm = wj - w[j]
                call_fg(fg, w.ctypes.data, p.ctypes.data, gb.ctypes.data)
                w[j] = wj
                for i in range(n):
                    H[i, j] = (gt[i] - gb[i]) / (hp + hm)
        dmax = 0.0
        dmin = np.inf
        for i in range(n):
            for j in range(i):
                s = 0.5 * (H[i, j] + H[j, i])
                H[i, j] = s
                H[j, i] = s
            dmax = max(dmax, abs(H[i, i]))
            dmin = min(dmin, H[i, i])
        if not np.isfinite(dmax):
            return w, J, gmax, it, EXIT_NONFINITE
        beta = 1e-3 * dmax if dmax > 0.0 else 1e-3
        tau = 0.0 if dmin > 0.0 else beta - dmin
        while True:
            for a in range(n):
                for b in range(a + 1):
                    L[a, b] = H[a, b]
                L[a, a] += tau
            if cholesky(L, inv, n):
                break
            tau = max(10.0 * tau, beta)
            if not tau < 1e300:
                return w, J, gmax, it, EXIT_NONFINITE
        slope = newton_step(L, inv, g, d, n)  # d = -(L L')^-1 g
        if not slope < 0.0:
            return w, J, gmax, it, EXIT_STALLED
        t = 1.0
        accepted = False
        for _k in range(max_ls + 1):
            for a in range(n):
                wt[a] = w[a] + t * d[a]
            Jt = call_fg(fg, wt.ctypes.data, p.ctypes.data, gt.ctypes.data)
            # False for NaN: a non-finite trial is rejected
            if Jt - J <= c1 * t * slope + CMP_EPS * abs(J):
                accepted = True
                break
            # at the cost's rounding noise: a step that shrinks the exact gradient is progress
            if Jt - J <= NOISE_EPS * abs(J) and absmax(gt) < gmax:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            return w, J, gmax, it, EXIT_STALLED
        w[:] = wt
        g[:] = gt
        J = Jt
        gmax = absmax(g)
        if not np.isfinite(gmax):
            return w, J, gmax, it + 1, EXIT_NONFINITE
    return w, J, gmax, imax, EXIT_BUDGET


@njit(cache=True)
def newton_batch(fg, fh, P, W0, warm, opt):
    """:func:`newton_solve` at many steps in one call: step ``i`` (parameters ``P[i]``) from its
    warm start ``W0[i]`` where ``warm[i]``, and from zeros. Returns ``(W, codes)``: ``W[i, 0]``
    the point reached from the warm start, ``W[i, 1]`` from zeros (NaN where the cost is not
    finite there, or where that start was not run), ``codes[i, k]`` their exit codes (-1: not
    run). The start from zeros has its own iteration budget (``opt[O_COLD_MAX_ITER]``)."""
    n, m = W0.shape
    W = np.full((n, 2, m), np.nan)
    codes = np.full((n, 2), -1, np.int64)
    zeros = np.zeros(m)
    cold = opt.copy()
    cold[O_MAX_ITER] = opt[O_COLD_MAX_ITER]
    for i in range(n):
        for k in range(2):
            if k == 0 and not warm[i]:
                continue
            start, o = (W0[i], opt) if k == 0 else (zeros, cold)
            w, J, _gmax, _it, code = newton_solve(fg, fh, start, P[i], o)
            codes[i, k] = code
            if np.isfinite(J):
                W[i, k] = w
    return W, codes
