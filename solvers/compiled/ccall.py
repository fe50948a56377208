"""The C-call layer of every compiled loop: calling generated C functions from numba by address,
and the one int64 table through which a loop receives its fixed buffers.

A loop receives the address of a generated C function (:mod:`solvers.compiled.codegen`) as an
integer and calls it through :func:`call_fg` (cost and gradient) or :func:`call_frj` (residuals and
Jacobian, or gradient and Hessian): one cached compilation then serves every problem and every
gradient. :func:`buffer_table` packs a loop's fixed buffers into one array, which the ``*_entry``
functions of the kernels unpack with :func:`table_vector` and :func:`table_matrix`.
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic


@intrinsic
def call_fg(typingctx, addr, w, p, g):
    """Call the C function ``double f(double* w, double* p, double* g)`` at address ``addr``.

    Passing the address as an integer (rather than a ctypes function object, which numba unboxes
    at every call, costing more than the call itself) keeps the kernel's call overhead near that of plain arrays, and keeps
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
    unboxes each array argument at a cost, the views made from the table inside compiled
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


@intrinsic
def call_frj(typingctx, addr, w, p, r, jac):
    """Call the C function ``double f(double* w, double* p, double* r, double* J)`` at ``addr``.

    The four-pointer sibling of :func:`solvers.compiled.ccall.call_fg` (the address as an integer,
    the arrays as their data addresses).
    """
    sig = types.float64(addr, w, p, r, jac)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [i8p, i8p, i8p, i8p])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fptr, [builder.inttoptr(a, i8p) for a in args[1:]])

    return sig, codegen


@njit(cache=True, inline="always")
def absmax(g):
    """``max |g|`` without the temporary array of ``np.max(np.abs(g))``."""
    m = 0.0
    for x in g:
        a = abs(x)
        if a > m or np.isnan(a):  # a NaN propagates
            m = a
    return m
