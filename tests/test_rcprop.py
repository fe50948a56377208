"""RCPROP (Algorithm 1): a hand-checked case, an independent re-implementation, every exit path."""

import numpy as np
import pytest

from solvers.base import Status
from solvers.problem.adjoint import cost_grad, pack
from solvers.problem.ocp import OCP, ProblemSpec
from solvers.registry import make_solver

OPTS = {
    "eta_plus": 1.6,
    "eta_minus": 0.5,
    "Delta_min": 1e-10,
    "Delta_max": 15.0,
    "delta": 1e-6,
    "I_max": 20,
    "Delta_0": 0.1,
}


def tiny():
    """Np = Nc = 1 from rest at the origin, the reference asking for velocity T*a at step 1.

    Then J(u) = sum_i 1/2 r u_i^2 + 1/2 q T^2 (u_i - a_i)^2 + const: separable quadratics with
    minimiser u_i* = q T^2 a_i / (r + q T^2).
    """
    T, q, r = 0.1, 100.0, 1.0
    spec = ProblemSpec(T=T, Np=1, Nc=1, Q=(0,) * 6, Q0=(0, 0, 0, q, q, q), R=(r, r, r))
    a = np.array([2.0, -2.0, 0.5])
    ref = np.zeros((2, 6))
    ref[1, 3:] = T * a
    u_star = q * T * T * a / (r + q * T * T)
    return spec, ref, u_star


def algorithm1(f, w0, o):
    """Algorithm 1 as docs/paper.md#rcprop-algorithm-1 words it, in plain Python: the kernel's independent twin."""
    u = np.array(w0, float)
    J, g = f(u)
    d = np.full(u.size, o["Delta_0"])
    if np.max(np.abs(g)) <= o["delta"]:
        return u, J, 0, "converged", [u.copy()]
    ua, Ja, ga = u.copy(), J, g.copy()
    u = ua - np.sign(ga) * d
    path = [u.copy()]
    for it in range(1, o["I_max"] + 1):
        J, g = f(u)
        if np.max(np.abs(g)) <= o["delta"]:
            return u, J, it, "converged", path
        if J > Ja - o["delta"] * d.min():
            if np.all(d <= o["Delta_min"]):
                return ua, Ja, it, "stalled", path
            d = np.maximum(o["eta_minus"] * d, o["Delta_min"])
            u = ua - np.sign(ga) * d
        else:
            s = ga * g
            d = np.where(
                s > 0,
                np.minimum(o["eta_plus"] * d, o["Delta_max"]),
                np.where(s < 0, np.maximum(o["eta_minus"] * d, o["Delta_min"]), d),
            )
            ua, Ja, ga = u.copy(), J, g.copy()
            u = ua - np.sign(ga) * d
        path.append(u.copy())
    return ua, Ja, o["I_max"], "budget_exhausted", path


def test_tiny_case_by_hand():
    spec, ref, u_star = tiny()
    s = make_solver("rcprop", OCP(spec), {"I_max": 3})
    res = s.solve(np.zeros(6), ref, None)
    # from u = 0 every gradient points towards a: first step +-Delta_0, then growth by 1.6 while
    # the sign holds: 0.1, 0.1 + 0.16, 0.26 + 0.256 (for a_i far enough from 0)
    tr = s.trace()
    assert [r["delta_max"] for r in tr[:3]] == pytest.approx([0.1, 0.16, 0.256])
    assert u_star[0] > 0.516 and u_star[1] < -0.516  # both still on their way after 3 iterations
    np.testing.assert_allclose(res.u[:2], [0.516, -0.516])
    assert res.status is Status.BUDGET_EXHAUSTED and res.iterations == 3 and res.success
    assert not res.converged


def test_tiny_case_converges_to_the_closed_form_optimum():
    spec, ref, u_star = tiny()
    s = make_solver("rcprop", OCP(spec), {"I_max": 2000, "delta": 1e-9})
    res = s.solve(np.zeros(6), ref, None)
    assert res.status is Status.CONVERGED and res.converged
    np.testing.assert_allclose(res.u, u_star, atol=1e-8)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("constraints", ["none", "penalty"])
def test_kernel_matches_independent_algorithm1(seed, constraints):
    spec = ProblemSpec(constraints=constraints)
    ocp = OCP(spec)
    rng = np.random.default_rng(seed)
    q0 = rng.normal(scale=[1, 1, 1, 1.5, 1.5, 2])
    ref = rng.normal(scale=0.5, size=(spec.Np + 1, 6))
    w0 = rng.normal(scale=0.5, size=spec.n_u)
    prm = pack(spec)

    def f(u):
        g = np.empty(spec.n_u)
        return cost_grad(u, q0, ref, prm, g), g

    u_py, J_py, it_py, why_py, _ = algorithm1(f, w0, OPTS)
    res = make_solver("rcprop", ocp, OPTS).solve(q0, ref, w0)
    np.testing.assert_allclose(res.u, u_py, rtol=1e-12, atol=1e-14)
    assert res.iterations == it_py and res.status.value == why_py
    assert res.cost == pytest.approx(J_py, rel=1e-13)


def test_returns_lowest_cost_accepted_point():
    spec = ProblemSpec()
    ocp = OCP(spec)
    rng = np.random.default_rng(11)
    q0, ref = rng.normal(size=6), rng.normal(size=(7, 6))
    s = make_solver("rcprop", ocp, {})
    res = s.solve(q0, ref, None)
    costs = [r["cost"] for r in s.trace()]
    assert res.cost == pytest.approx(min(costs))
    assert res.cost == pytest.approx(float(ocp.cost(res.u, ocp.param(q0, ref))), rel=1e-12)


def test_exit_converged_at_the_warm_start():
    spec, ref, u_star = tiny()
    res = make_solver("rcprop", OCP(spec), {"delta": 1e-3}).solve(np.zeros(6), ref, u_star)
    assert res.status is Status.CONVERGED and res.iterations == 0
    np.testing.assert_array_equal(res.u, u_star)


def test_exit_stalled_when_every_step_size_is_at_its_floor():
    spec, ref, u_star = tiny()
    # at the optimum with Delta_0 = Delta_min = 0.5, every step overshoots and cannot shrink
    res = make_solver("rcprop", OCP(spec), {"delta": 0.0, "Delta_0": 0.5, "Delta_min": 0.5}).solve(
        np.zeros(6), ref, u_star + 1e-3
    )
    assert res.status is Status.STALLED and res.success and not res.converged
    np.testing.assert_allclose(res.u, u_star + 1e-3)


def test_exit_nonfinite():
    spec, ref, _ = tiny()
    q0 = np.zeros(6)
    q0[3] = np.nan
    res = make_solver("rcprop", OCP(spec), {}).solve(q0, ref, None)
    assert res.status is Status.NONFINITE and not res.success


def test_backtracks_are_counted_and_traced():
    spec = ProblemSpec(constraints="penalty")
    rng = np.random.default_rng(2)
    s = make_solver("rcprop", OCP(spec), {"Delta_0": 5.0})  # too large: forces global backtracks
    res = s.solve(rng.normal(size=6), rng.normal(size=(7, 6)), None)
    flags = [r["backtrack"] for r in s.trace()]
    assert res.extras["backtracks"] == sum(flags) > 0


def test_plain_rprop_makes_progress_without_global_backtracking():
    spec, ref, u_star = tiny()
    res = make_solver("rprop", OCP(spec), {"I_max": 200}).solve(np.zeros(6), ref, None)
    assert res.success
    J0 = float(OCP(spec).cost(np.zeros(3), OCP(spec).param(np.zeros(6), ref)))
    J_star = float(OCP(spec).cost(u_star, OCP(spec).param(np.zeros(6), ref)))
    assert res.cost < J0 and res.cost == pytest.approx(J_star, rel=1e-6)


def test_hard_constraints_are_refused_before_anything_runs():
    from solvers.errors import ConfigError

    with pytest.raises(ConfigError, match="no hard constraints"):
        make_solver("rcprop", OCP(ProblemSpec(constraints="hard")), {})


@pytest.mark.parametrize(
    "bad",
    [
        {"I_max": 0},
        {"eta_plus": 0.9},
        {"eta_minus": 1.5},
        {"Delta_0": 0.0},
        {"Delta_min": -1.0},
        {"I_max": 2.5},
        {"Delta_max": 1e-12},
    ],
)
def test_out_of_range_options_are_refused(bad):
    from solvers.errors import ConfigError

    with pytest.raises(ConfigError, match="rcprop"):
        make_solver("rcprop", OCP(ProblemSpec()), bad)
