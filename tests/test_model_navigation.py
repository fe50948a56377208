"""The navigation model (OpEn's trailer past an obstacle), checked independently: its kinematics
against SciPy's integration of the equations written again here, and the optimum of its problem,
with the obstacle active, against SciPy's SLSQP on the same NLP written in numpy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from scenarios.scenario import load
from solvers.errors import ConfigError
from solvers.models.navigation import Navigation
from solvers.problem.library import model_class
from solvers.problem.ocp import OCP
from solvers.registry import make_solver

L = 0.5  # m, the source's trailer


def trailer(z: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The source's kinematics, written from its equations: ``theta' = (uy cos - ux sin) / L``,
    ``x' = ux + L sin(theta) theta'``, ``y' = uy - L cos(theta) theta'``."""
    th = z[2]
    w = (u[1] * np.cos(th) - u[0] * np.sin(th)) / L
    return np.array([u[0] + L * np.sin(th) * w, u[1] - L * np.cos(th) * w, w])


def test_scenario_loads_and_model_satisfies_the_contract() -> None:
    assert model_class("navigation") is Navigation
    sc = load("navigation")
    assert sc.model.name == "navigation" and (sc.model.nx, sc.model.nu) == (3, 2)
    spec = sc.spec
    assert (spec.T, spec.Np, spec.Nc, spec.integrator, spec.constraints) == (
        0.1, 20, 20, "euler", "native"
    )
    assert sc.q0 == (-2.0, -2.0, 0.0) and spec.R == (1.0, 1.0)
    assert sc.problem("ipopt").constraints == "hard"
    assert sc.problem("rcprop").constraints == "penalty"
    b = spec.system.bounds()
    np.testing.assert_array_equal(b.u_hi, [3.0, 3.0])
    np.testing.assert_array_equal(b.u_lo, [-3.0, -3.0])
    assert b.state_rows().size == 0
    # the straight segment from the start to the target crosses the disc: the limit is active
    lim = spec.limits
    centre = np.array([lim.obstacle_x, lim.obstacle_y])
    start, target = np.array(sc.q0[:2]), sc.reference_trajectory(1)[0, :2]
    d = target - start
    nearest = start + np.clip(np.dot(centre - start, d) / np.dot(d, d), 0, 1) * d
    assert np.hypot(*(nearest - centre)) < lim.obstacle_r
    assert (lim.obstacle_x, lim.obstacle_y, lim.obstacle_r) == (-0.2, 0.2, 1.0)


def test_obstacle_is_outside_the_disc_in_square_metres() -> None:
    m = Navigation()
    assert m.path([0.0, 0.5, 0.0], [0, 0]) == [pytest.approx(0.75)]  # inside by r^2 - 0.25
    assert m.path([2.0, 0.0, 1.0], [0, 0]) == [pytest.approx(-3.0)]
    states, inputs = np.array([[0.0, 0.5, 0.0], [3.0, 0.0, 0.0]]), np.array([[3.5, 0.0], [0, 0]])
    v = m.violation(states, inputs)
    np.testing.assert_allclose(v, [0.75, 0.0])  # the larger breach: 0.75 m^2 against 0.5 m/s
    # the tables report each apart, in its own unit
    assert m.limit_units() == {"u_max": "m/s", "obstacle": "m^2"}
    got = m.breaches(states, inputs)
    np.testing.assert_allclose(got["u_max"], [0.5, 0.0])
    np.testing.assert_allclose(got["obstacle"], [0.75, 0.0])


def test_a_negative_radius_is_refused_in_one_line() -> None:
    sc = load("navigation")
    with pytest.raises(ConfigError, match="obstacle_r must be >= 0"):
        sc.with_overrides({"obstacle_r": -1.0}, "test")


def rk4_steps(m, z: np.ndarray, u: np.ndarray, T: float, n: int) -> np.ndarray:
    """``n`` of the model's RK4 steps of ``T / n``."""
    for _ in range(n):
        z = np.array(m.step(z, u, T / n, "rk4"))
    return z


def test_kinematics_against_an_independent_integration() -> None:
    """``f`` equals the equations at random points; over the source's 0.1 s the model's RK4 step
    agrees with RK45 at tight tolerances to RK4's error (the turn rate reaches 12 rad/s, so one
    step is off by up to 1e-3; 20 steps of 5 ms agree to 1e-8, and halving the step divides the
    error by about 2^4, RK4's order); Euler is ``z + T f``."""
    m = Navigation()
    rng = np.random.default_rng(1)
    T = 0.1
    for _ in range(4):
        z = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
        u = rng.uniform(-3, 3, size=2)
        np.testing.assert_allclose(m.f(z, u), trailer(z, u), rtol=1e-14, atol=1e-14)
        ref = solve_ivp(lambda t, s, u: trailer(s, u), (0, T), z, args=(u,), rtol=1e-12, atol=1e-12)
        ref = ref.y[:, -1]
        np.testing.assert_allclose(rk4_steps(m, z, u, T, 1), ref, rtol=0, atol=1e-3)
        np.testing.assert_allclose(rk4_steps(m, z, u, T, 20), ref, rtol=0, atol=1e-8)
        e1 = np.abs(rk4_steps(m, z, u, T, 2) - ref).max()
        e2 = np.abs(rk4_steps(m, z, u, T, 4) - ref).max()
        assert 10 < e1 / e2 < 25
        np.testing.assert_allclose(m.step(z, u, T, "euler"), z + T * trailer(z, u), rtol=1e-15)


# -- the optimum against SLSQP -----------------------------------------------------------------
N = 8  # a shorter horizon than the scenario's 20: the obstacle is met within it


def nlp(spec, q0: np.ndarray, ref: np.ndarray):
    """The scenario's hard-constrained NLP in numpy: Euler steps, ``1/2`` weighted squares at
    stages 0..N-1 and the terminal weight at N, the obstacle at stages 1..N-1, ``|u| <= u_max``."""
    Q, Q0, R = (np.asarray(v) for v in (spec.Q, spec.Q0, spec.R))
    lim = spec.limits

    def states(w):
        z = [np.asarray(q0, dtype=w.dtype)]
        for u in w.reshape(N, 2):
            z.append(z[-1] + spec.T * trailer(z[-1], u))
        return z

    def cost(w):
        z, u = states(w), w.reshape(N, 2)
        J = sum(Q @ (z[k] - ref[k]) ** 2 + R @ u[k] ** 2 for k in range(N))
        return 0.5 * (J + Q0 @ (z[N] - ref[N]) ** 2)

    def keep_out(w):  # >= 0 outside the disc (SLSQP's sign)
        z = states(w)
        return np.array(
            [(p[0] - lim.obstacle_x) ** 2 + (p[1] - lim.obstacle_y) ** 2 - lim.obstacle_r**2
             for p in z[1:N]]
        )

    return cost, keep_out


def complex_step(fun, w: np.ndarray) -> np.ndarray:
    """The exact derivative of ``fun`` (analytic in ``w``) by complex steps."""
    h = 1e-30
    cols = [np.imag(fun(w + 1j * h * e)) / h for e in np.eye(len(w))]
    return np.array(cols).T


@pytest.fixture(scope="module")
def short():
    """The scenario's problem as IPOPT gets it (hard), over ``N`` stages, with IPOPT built."""
    sc = load("navigation")
    spec = dataclasses.replace(sc.problem("ipopt"), Np=N, Nc=N)
    ocp = OCP(spec)
    return ocp, sc.reference_trajectory(N + 1), make_solver("ipopt", ocp, {"tol": 1e-10})


@pytest.mark.parametrize(
    "q0",
    [
        (-2.0, -2.0, 0.0),  # the scenario's start, the disc straight ahead
        (-1.5, -1.0, 0.0),  # closer, the disc on the way to the target
        (-1.0, -1.6, 0.3),  # below and left of the disc, turned towards the target
    ],
)
def test_optimum_agrees_with_slsqp(short, q0) -> None:
    ocp, ref, ip = short
    spec = ocp.spec
    got = ip.solve(np.array(q0), ref, None)
    assert got.converged
    cost, keep_out = nlp(spec, np.array(q0), ref)
    u_max = spec.limits.u_max
    res = minimize(
        cost,
        np.zeros(2 * N),
        jac=lambda w: complex_step(cost, w),
        bounds=[(-u_max, u_max)] * (2 * N),
        constraints=[
            {"type": "ineq", "fun": keep_out, "jac": lambda w: complex_step(keep_out, w)}
        ],
        method="SLSQP",
        options={"ftol": 1e-8, "maxiter": 500},
    )
    assert res.success, res.message
    assert keep_out(got.u).min() > -1e-7  # IPOPT's answer keeps out of the disc
    assert keep_out(res.x).min() < 1e-6  # and the obstacle is active at the optimum
    assert float(ocp.cost(got.u, ocp.param(q0, ref))) == pytest.approx(res.fun, rel=1e-6)
    np.testing.assert_allclose(got.u, res.x, atol=1e-4)
