"""Every registered solver honours the contract (parametrized over the registry)."""

import numpy as np
import pytest

from scenarios import load
from solvers.base import SolveResult, Status
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP, ProblemSpec
from solvers.registry import available_solvers, make_solver, resolve_options

SOLVERS = available_solvers()


@pytest.fixture(scope="module")
def eight():
    sc = load("eight")
    ocp = OCP(sc.problem())
    ref = sc.reference_trajectory(sc.spec.Np + 1)
    return sc, ocp, ref


@pytest.mark.parametrize("solver", SOLVERS)
def test_solve_returns_the_contract(solver, eight):
    sc, ocp, ref = eight
    s = make_solver(solver, ocp, {})
    r = s.solve(np.array(sc.q0), ref, None)
    assert isinstance(r, SolveResult) and isinstance(r.status, Status)
    assert r.u.shape == (ocp.spec.n_u,) and np.all(np.isfinite(r.u))
    assert r.success and r.iterations >= 0 and np.isfinite(r.cost)
    assert r.cost == pytest.approx(float(ocp.cost(r.u, ocp.param(sc.q0, ref))), rel=1e-6)
    for row in s.trace():
        assert {"iteration", "cost", "measure"} <= set(row)


@pytest.mark.parametrize("solver", SOLVERS)
def test_deterministic_and_warm_start_does_not_hurt(solver, eight):
    sc, ocp, ref = eight
    s = make_solver(solver, ocp, {})
    q0 = np.array(sc.q0)
    a, b = s.solve(q0, ref, None), s.solve(q0, ref, None)
    np.testing.assert_array_equal(a.u, b.u)
    warm = s.solve(q0, ref, a.u)
    assert warm.cost <= a.cost * (1 + 1e-9)


@pytest.mark.parametrize("solver", SOLVERS)
def test_unknown_option_names_the_valid_ones(solver):
    with pytest.raises(ConfigError) as e:
        resolve_options(solver, {"no_such_option": 1})
    msg = str(e.value)
    assert f"{solver}.no_such_option" in msg and "valid:" in msg


@pytest.mark.parametrize("solver", SOLVERS)
def test_defaults_are_valid_and_documented(solver):
    from solvers.registry import solver_class

    cls = solver_class(solver)
    assert resolve_options(solver, {}) == cls.info.defaults
    assert cls.info.notes and cls.info.description and cls.__doc__


@pytest.mark.parametrize("solver", SOLVERS)
def test_penalised_problem_solved_close_to_the_reference(solver):
    """On eq. 16 every solver ends near IPOPT's tight optimum (RCPROP: within its budget's reach)."""
    spec = ProblemSpec(constraints="penalty")
    ocp = OCP(spec)
    rng = np.random.default_rng(1)
    q0 = np.array([0.1, -0.2, 0.05, 1.8, -1.5, 2.5])
    ref = rng.normal(scale=0.3, size=(spec.Np + 1, 6))
    best = make_solver("ipopt", ocp, {"tol": 1e-12}).solve(q0, ref, None)
    r = make_solver(solver, ocp, {}).solve(q0, ref, best.u * 0.9)
    assert r.success
    assert (r.cost - best.cost) / best.cost < 1e-2
