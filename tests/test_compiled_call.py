"""The compiled backends' call path: the parameter buffer they write per solve."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.scenario import load
from solvers.problem import OCP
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
    with pytest.raises(ValueError, match="reference window of shape"):
        backend.solve(q, one_row, None)
