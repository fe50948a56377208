"""The compiled backends' call path: the parameter buffer they write per solve."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.scenario import load
from solvers.problem.ocp import OCP
from solvers.registry import make_solver


@pytest.fixture(scope="module")
def case():
    sc = load("eight")
    return sc, OCP(sc.problem("gauss_newton"))


@pytest.mark.parametrize("solver", ["rcprop", "gauss_newton", "gd"])
def test_solve_is_the_kernel_on_the_packed_parameters(case, solver) -> None:
    sc, ocp = case
    backend = make_solver(solver, ocp, sc.solver_options(solver))
    q = np.array(sc.q0, float) + 0.01
    window = sc.reference_trajectory(sc.spec.Np + 1)
    fn, p, *rest = backend.kernel_inputs(q, window)
    offset = p.size - ocp.spec.n_p  # RCPROP's hand-written gradient packs its numbers first
    assert np.array_equal(p[offset:], ocp.param(q, window))
    warm = np.full(ocp.spec.n_u, 0.1)
    expected = backend.kernel(fn, warm, p, *rest)[0]
    assert np.array_equal(backend.solve(q, window, warm).u, expected)


def test_a_window_of_the_wrong_shape_is_refused_not_broadcast(case) -> None:
    sc, ocp = case
    backend = make_solver("gauss_newton", ocp, sc.solver_options("gauss_newton"))
    q = np.array(sc.q0, float)
    one_row = sc.reference_trajectory(1)  # would broadcast over the whole window
    with pytest.raises(ValueError, match="reference window or state of the wrong shape"):
        backend.solve(q, one_row, None)


@pytest.mark.parametrize("solver", ["rcprop", "gauss_newton", "gd"])
def test_the_entry_is_what_solve_returns_and_outlives_its_backend(case, solver) -> None:
    """``entry`` is the compiled call ``solve`` makes (the same input, cost, max|g|, count and
    exit code); its buffer table keeps the backend's arrays alive after the backend is gone."""
    import gc

    sc, ocp = case
    backend = make_solver(solver, ocp, sc.solver_options(solver))
    q = np.array(sc.q0, float) + 0.01
    window = sc.reference_trajectory(sc.spec.Np + 1)
    warm = np.full(ocp.spec.n_u, 0.1)
    res = backend.solve(q, window, warm)
    f, table = backend.entry
    u, J, gmax, iterations, backtracks, code = f(table, warm, q, window)
    assert np.array_equal(res.u, u)
    assert (res.cost, res.kkt, res.iterations) == (J, gmax, iterations)
    assert res.reported is backend._status[code] and res.success
    del backend, res
    gc.collect()
    again = f(table, warm, q, window)  # reads and writes the freed backend's buffers if not kept
    assert np.array_equal(again[0], u) and again[1:] == (J, gmax, iterations, backtracks, code)


def test_a_buffer_the_entry_cannot_view_is_refused() -> None:
    from solvers.compiled.ccall import buffer_table

    for bad in (np.zeros(4, dtype=np.float32), np.zeros((4, 4))[:, 0], np.zeros((2, 2, 2))):
        with pytest.raises(ValueError, match="C-contiguous float64"):
            buffer_table(0, 0, np.zeros(3), bad)
