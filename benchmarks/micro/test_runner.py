"""The closed-loop runner's own cost per step, around a solver that does nothing."""

from __future__ import annotations

import pytest

from benchmarks.harness.closed_loop import run_closed_loop
from benchmarks.micro.direct import null_solver_registered
from benchmarks.micro.points import SCENARIOS, problem


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_runner_null_solver(benchmark, scenario: str) -> None:
    """A whole closed loop of the null solver; ``extra_info`` has the cost per step."""
    sc, ocp = problem(scenario)
    # the null solver applies nothing: the robot drifts off the track, so no lost-track bound
    sc = sc.with_overrides({"duration": 3.0, "lost_track": [0.0] * 6}, scenario)
    with null_solver_registered() as name:
        out = benchmark.pedantic(
            run_closed_loop,
            args=(sc, name, "micro", ocp, None),
            rounds=10,
            iterations=1,
            warmup_rounds=1,
        )
    steps = len(out.steps)
    assert steps == sc.n_steps and out.run_status == "done"
    per_step = benchmark.stats.stats.median / steps
    benchmark.extra_info.update(
        scenario=scenario,
        steps=steps,
        success=True,
        per_step_us=round(per_step * 1e6, 2),
        timed_region_median_us=round(float(out.steps["solve_time_s"].median()) * 1e6, 3),
    )
