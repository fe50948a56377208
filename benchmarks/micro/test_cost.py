"""One cost-and-gradient evaluation of the shared problem: CasADi's Function and the numba adjoint."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.micro.points import SCENARIOS, point
from solvers.problem.adjoint import cost_grad, pack


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_cost_grad_casadi(benchmark, scenario: str) -> None:
    pt = point(scenario, "steady")
    p = pt.p
    J, _ = pt.ocp.cost_grad(pt.warm, p)
    benchmark.extra_info.update(scenario=scenario, J=float(J), success=bool(np.isfinite(float(J))))
    benchmark.pedantic(
        pt.ocp.cost_grad, args=(pt.warm, p), rounds=30, iterations=200, warmup_rounds=2
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_cost_grad_numba(benchmark, scenario: str) -> None:
    pt = point(scenario, "steady")
    prm = pack(pt.ocp.spec)
    grad = np.empty(pt.ocp.spec.n_u)
    J = cost_grad(pt.warm, pt.state, pt.window, prm, grad)
    J_ca, _ = pt.ocp.cost_grad(pt.warm, pt.p)
    assert np.isclose(J, float(J_ca), rtol=1e-12, atol=0)
    benchmark.extra_info.update(scenario=scenario, J=J, success=True)
    benchmark.pedantic(
        cost_grad,
        args=(pt.warm, pt.state, pt.window, prm, grad),
        rounds=30,
        iterations=2000,
        warmup_rounds=2,
    )


@pytest.mark.parametrize("route", ["codegen", "handwritten"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_cost_grad_pointer(benchmark, scenario: str, route: str) -> None:
    """What RCPROP's loop pays per evaluation: 1000 calls through its C function pointer, from one
    compiled loop (the time per call is the benchmark's time / 1000)."""
    from benchmarks.micro.direct import cost_grad_n
    from solvers.registry import make_solver

    pt = point(scenario, "steady")
    backend = make_solver("rcprop", pt.ocp, {"gradient": route})
    fg, p, _opt, _trace = backend.kernel_inputs(pt.state, pt.window)
    grad = np.empty(pt.ocp.spec.n_u)
    J = cost_grad_n(fg, pt.warm, p, grad, 1)
    J_ca, g_ca = pt.ocp.cost_grad(pt.warm, pt.p)
    assert np.isclose(J, float(J_ca), rtol=1e-12, atol=0)
    np.testing.assert_allclose(grad, np.asarray(g_ca).ravel(), rtol=1e-10, atol=1e-12)
    benchmark.extra_info.update(scenario=scenario, route=route, J=J, success=True, calls=1000)
    benchmark.pedantic(
        cost_grad_n, args=(fg, pt.warm, p, grad, 1000), rounds=30, iterations=5, warmup_rounds=2
    )
