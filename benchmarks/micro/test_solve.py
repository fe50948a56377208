"""One warm-started solve per solver at fixed representative states (see ``conftest.py``)."""

from __future__ import annotations

import pytest

from benchmarks.micro.points import SCENARIOS, SOLVERS, STATES, point
from solvers.registry import make_solver

#: (rounds, iterations per round) so that a round lasts about a millisecond or more.
PEDANTIC = {"rcprop": (50, 100), "ipopt": (30, 3), "active_set": (30, 10)}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("which", list(STATES))
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_solve(benchmark, scenario: str, which: str, solver: str) -> None:
    pt = point(scenario, which)
    s = make_solver(solver, pt.ocp, pt.scenario.solver_options(solver))
    first = s.solve(pt.state, pt.window, pt.warm)
    # a failed solve is never timed
    assert first.success, f"{solver} failed at {scenario}/{which}: {first.status.value}"
    outcomes: list[bool] = []

    def once():
        r = s.solve(pt.state, pt.window, pt.warm)
        outcomes.append(r.success)
        return r

    rounds, iterations = PEDANTIC[solver]
    benchmark.extra_info.update(
        scenario=scenario,
        state=which,
        solver=solver,
        iterations=first.iterations,
        status=first.status.value,
        success=first.success,
    )
    benchmark.pedantic(once, rounds=rounds, iterations=iterations, warmup_rounds=3)
    assert all(outcomes), f"{solver} failed in a timed round at {scenario}/{which}"
