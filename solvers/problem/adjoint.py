"""The cost and its costate gradient (paper eq. 9-11, 17-18), hand-written and compiled with numba.

This is the gradient RCPROP's compiled loop uses. It computes the same function as the shared CasADi
problem (:class:`solvers.problem.ocp.OCP`); ``tests/test_gradient.py`` holds the two equal to rounding
and checks both against central differences.

Costates, backwards from ``lambda_N = Q0 e_N``::

    lambda_k = Q e_k + (df/dq_k)' lambda_{k+1} + dM/dq_k
    dJ/du_k  = R u_k + (df/du_k)' lambda_{k+1} + dM/du_k

and with move blocking the gradient of a free input sums those of the stage inputs it stands for.
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, njit
from numba import types as nb_types

from solvers.problem.spec import ProblemSpec

# Layout of the packed parameter vector handed to the compiled code (one array: numba's call
# overhead grows with the number of arguments).
P_T, P_MU, P_VMAX, P_WMAX, P_ATMAX, P_ANMAX, P_NP, P_NC, P_HOLD, P_TERM, P_PEN = range(11)
P_Q = 11
P_Q0 = P_Q + 6
P_R = P_Q0 + 6
P_LEN = P_R + 3


def pack(spec: ProblemSpec) -> np.ndarray:
    """The packed parameter vector of ``spec`` (see the ``P_*`` offsets)."""
    if spec.constraints == "hard":
        raise ValueError("the hand-written gradient has no hard constraints")
    lim = spec.limits
    head = [
        spec.T,
        spec.mu,
        lim.vmax,
        lim.wmax,
        lim.atmax,
        lim.anmax,
        spec.Np,
        spec.Nc,
        1.0 if spec.blocking == "hold" else 0.0,
        1.0 if spec.terminal_penalty else 0.0,
        1.0 if spec.penalised else 0.0,
    ]
    return np.array(head + list(spec.Q) + list(spec.Q0) + list(spec.R), dtype=np.float64)


@njit(cache=True, inline="always")
def _free_index(k, Nc, hold):
    """The free input stage ``k`` uses under move blocking, or -1 for a zero input."""
    if k < Nc:
        return k
    return Nc - 1 if hold else -1


@njit(cache=True, fastmath=False)
def cost_grad(w, q0, ref, prm, grad):
    """Cost ``J(w)`` (eq. 4 or 16) and its gradient, written into ``grad``; returns ``J``.

    Args:
        w: free inputs ``(3 Nc,)``.
        q0: measured state ``(6,)``.
        ref: reference window ``(Np+1, 6)``.
        prm: packed parameters (:func:`pack`).
        grad: output ``(3 Nc,)``.
    """
    T = prm[P_T]
    mu = prm[P_MU]
    Np = int(prm[P_NP])
    Nc = int(prm[P_NC])
    hold = prm[P_HOLD] > 0.5
    term = prm[P_TERM] > 0.5
    pen = prm[P_PEN] > 0.5
    lq0 = prm[P_VMAX] * prm[P_VMAX]
    lq2 = prm[P_WMAX] * prm[P_WMAX]
    lu0 = prm[P_ATMAX] * prm[P_ATMAX]
    lu2 = prm[P_ANMAX] * prm[P_ANMAX]

    # forward: states q_0..q_Np and stage inputs u_0..u_{Np-1}
    q = np.empty((Np + 1, 6))
    u = np.zeros((Np, 3))
    for k in range(Np):
        j = _free_index(k, Nc, hold)
        if j >= 0:
            for i in range(3):
                u[k, i] = w[3 * j + i]
    for i in range(6):
        q[0, i] = q0[i]
    for k in range(Np):
        th = q[k, 2]
        c = np.cos(th)
        s = np.sin(th)
        vx = q[k, 3]
        vy = q[k, 4]
        q[k + 1, 0] = q[k, 0] + T * (vx * c - vy * s)
        q[k + 1, 1] = q[k, 1] + T * (vx * s + vy * c)
        q[k + 1, 2] = th + T * q[k, 5]
        q[k + 1, 3] = vx + T * u[k, 0]
        q[k + 1, 4] = vy + T * u[k, 1]
        q[k + 1, 5] = q[k, 5] + T * u[k, 2]

    # cost
    J = 0.0
    for k in range(Np):
        for i in range(6):
            e = q[k, i] - ref[k, i]
            J += 0.5 * prm[P_Q + i] * e * e
        for i in range(3):
            J += 0.5 * prm[P_R + i] * u[k, i] * u[k, i]
    for i in range(6):
        e = q[Np, i] - ref[Np, i]
        J += 0.5 * prm[P_Q0 + i] * e * e

    # backward: lam holds lambda_{k+1}
    lam = np.empty(6)
    for i in range(6):
        lam[i] = prm[P_Q0 + i] * (q[Np, i] - ref[Np, i])
    if pen:
        last = Np if term else Np - 1
        for k in range(last + 1):
            for i in range(3):
                v = q[k, 3 + i]
                h = v * v - (lq2 if i == 2 else lq0)
                if h > 0.0:
                    J += mu * h * h
            if k < Np:
                for i in range(3):
                    a = u[k, i]
                    h = a * a - (lu2 if i == 2 else lu0)
                    if h > 0.0:
                        J += mu * h * h
        if term:
            for i in range(3):
                v = q[Np, 3 + i]
                h = v * v - (lq2 if i == 2 else lq0)
                if h > 0.0:
                    lam[3 + i] += 4.0 * mu * h * v
    for i in range(3 * Nc):
        grad[i] = 0.0
    gu = np.empty(3)
    for k in range(Np - 1, -1, -1):
        # dJ/du_k = R u_k + (df/du)' lambda_{k+1} + dM/du_k
        for i in range(3):
            gu[i] = prm[P_R + i] * u[k, i] + T * lam[3 + i]
            if pen:
                a = u[k, i]
                h = a * a - (lu2 if i == 2 else lu0)
                if h > 0.0:
                    gu[i] += 4.0 * mu * h * a
        j = _free_index(k, Nc, hold)
        if j >= 0:
            for i in range(3):
                grad[3 * j + i] += gu[i]
        # lambda_k = Q e_k + (df/dq)' lambda_{k+1} + dM/dq_k
        th = q[k, 2]
        c = np.cos(th)
        s = np.sin(th)
        vx = q[k, 3]
        vy = q[k, 4]
        lx = lam[0]
        ly = lam[1]
        lth = lam[2]
        lam[2] = lth + T * ((-vx * s - vy * c) * lx + (vx * c - vy * s) * ly)
        lam[3] += T * (c * lx + s * ly)
        lam[4] += T * (-s * lx + c * ly)
        lam[5] += T * lth
        for i in range(6):
            lam[i] += prm[P_Q + i] * (q[k, i] - ref[k, i])
        if pen:
            for i in range(3):
                v = q[k, 3 + i]
                h = v * v - (lq2 if i == 2 else lq0)
                if h > 0.0:
                    lam[3 + i] += 4.0 * mu * h * v
    return J


# -- the same function behind a C function pointer ------------------------------------------------
# RCPROP's compiled loop calls its cost-and-gradient through a pointer ``double f(w, p, g)`` so that
# this hand-written version and the CasADi-generated C (solvers.compiled.codegen) are interchangeable. Here
# ``p`` is ``[pack(spec), q0, ref window]``: the packed problem numbers first, then CasADi's ``p``.

_VOIDP3 = nb_types.float64(nb_types.voidptr, nb_types.voidptr, nb_types.voidptr)


@cfunc(_VOIDP3, cache=True)
def cost_grad_ptr(w_ptr, p_ptr, g_ptr):  # pragma: no cover - compiled
    head = carray(p_ptr, (P_LEN,), dtype=np.float64)
    Np = int(head[P_NP])
    n = 3 * int(head[P_NC])
    p = carray(p_ptr, (P_LEN + 6 * (Np + 2),), dtype=np.float64)
    w = carray(w_ptr, (n,), dtype=np.float64)
    g = carray(g_ptr, (n,), dtype=np.float64)
    return cost_grad(w, p[P_LEN : P_LEN + 6], p[P_LEN + 6 :].reshape((Np + 1, 6)), p[:P_LEN], g)


def handwritten_param(prm: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The ``p`` that :data:`cost_grad_ptr` reads: packed problem numbers, then CasADi's ``p``."""
    return np.concatenate([prm, p])
