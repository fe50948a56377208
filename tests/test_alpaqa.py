"""The alpaqa backend: the shared optimum, hard limits, its settings reaching the plugin, silence."""

import numpy as np
import pytest

from scenarios import load
from solvers.base import Status
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP
from solvers.registry import make_solver, resolve_options


def _points(sc, n=4):
    refs = sc.reference_trajectory(400)
    rng = np.random.default_rng(6)
    for j in np.linspace(0, 300, n).astype(int):
        q = refs[j] + rng.normal(scale=[0.05, 0.05, 0.05, 0.2, 0.2, 0.2])
        yield q, refs[j : j + sc.spec.Np + 1]


@pytest.mark.parametrize("constraints", ["none", "hard"])
def test_alpaqa_reaches_the_ipopt_optimum(constraints):
    sc = load("eight_constrained").with_overrides({"constraints": constraints}, "test")
    ocp = OCP(sc.problem())
    ip = make_solver("ipopt", ocp, {"tol": 1e-12})
    al = make_solver("alpaqa", ocp, {"tol": 1e-10})
    for q, window in _points(sc):
        window = window * (2 if constraints == "hard" else 1)  # the limits bind
        a, b = ip.solve(q, window, None), al.solve(q, window, None)
        assert b.converged, b.extras
        assert b.cost == pytest.approx(a.cost, rel=1e-6)
        np.testing.assert_allclose(b.u, a.u, rtol=1e-4, atol=1e-5)
        assert b.iterations > 0  # gradient evaluations
        if constraints == "hard":
            assert np.max(np.abs(b.u.reshape(-1, 3)) - ocp.spec.limits.input_bounds()) <= 1e-7


def test_alpaqa_settings_reach_the_plugin_and_it_is_silent(capfd):
    """tol, max_iter (PANOC's) and memory change what alpaqa does: the plugin does not hard-code
    them; and it prints nothing."""
    sc = load("eight_constrained")
    ocp = OCP(sc.problem())
    q0, ref = np.array(sc.q0), sc.reference_trajectory(sc.spec.Np + 1)
    capfd.readouterr()
    base = make_solver("alpaqa", ocp, {}).solve(q0, ref, None)
    capped = make_solver("alpaqa", ocp, {"max_iter": 3}).solve(q0, ref, None)
    loose = make_solver("alpaqa", ocp, {"tol": 1e-2}).solve(q0, ref, None)
    short = make_solver("alpaqa", ocp, {"memory": 1}).solve(q0, ref, None)
    assert capfd.readouterr().out == ""
    assert base.success
    assert capped.status is Status.BUDGET_EXHAUSTED
    assert capped.extras["native_status"] == "SOLVER_RET_LIMITED"
    assert loose.iterations < base.iterations
    assert short.iterations != base.iterations


def test_alpaqa_native_takes_alpaqa_tables_only():
    with pytest.raises(ConfigError, match="alm, panoc and lbfgs"):
        resolve_options("alpaqa", {"native": {"print_level": 1}})
