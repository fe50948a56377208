"""What building costs: the shared problem, each solver, and compiling RCPROP's kernel afresh."""

from __future__ import annotations

import pytest
from numba import njit

from benchmarks.micro.points import SCENARIOS, SOLVERS, point, problem
from solvers.compiled import rcprop_kernel
from solvers.problem import adjoint
from solvers.problem.ocp import OCP
from solvers.registry import make_solver


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_build_problem(benchmark, scenario: str) -> None:
    sc, _ = problem(scenario)
    benchmark.extra_info.update(scenario=scenario, what="OCP (CasADi construction)", success=True)
    benchmark.pedantic(OCP, args=(sc.problem(),), rounds=5, iterations=1, warmup_rounds=1)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_build_solver(benchmark, scenario: str, solver: str) -> None:
    """``make_solver`` in a warm process: nlpsol construction; RCPROP's kernel is already loaded."""
    sc, ocp = problem(scenario)
    opts = sc.solver_options(solver)
    pt = point(scenario, "steady")
    built = benchmark.pedantic(
        make_solver, args=(solver, ocp, opts), rounds=5, iterations=1, warmup_rounds=1
    )
    ok = built.solve(pt.state, pt.window, pt.warm).success
    benchmark.extra_info.update(scenario=scenario, solver=solver, success=ok)
    assert ok


def test_compile_rcprop(benchmark) -> None:
    """Compiling the cost-and-gradient and the RCPROP loop from scratch (numba, no cache)."""
    pt = point("eight", "steady")
    # call both from Python (numba's cache loads them) so that their signatures are known
    adjoint.cost_grad(pt.warm, pt.state, pt.window, adjoint.pack(pt.ocp.spec), pt.warm.copy())
    make_solver("rcprop", pt.ocp).solve(pt.state, pt.window, pt.warm)
    sig_cg = adjoint.cost_grad.signatures[0]
    sig_rp = rcprop_kernel.rprop_solve.signatures[0]

    def compile_both():
        njit(cache=False)(adjoint.cost_grad.py_func).compile(sig_cg)
        njit(cache=False)(rcprop_kernel.rprop_solve.py_func).compile(sig_rp)

    benchmark.extra_info.update(what="numba compile of cost_grad + rprop_solve", success=True)
    benchmark.pedantic(compile_both, rounds=2, iterations=1, warmup_rounds=0)
