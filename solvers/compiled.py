"""What the compiled backends (RCPROP's and Gauss-Newton's numba loops) share outside the loop."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from solvers.errors import ConfigError


def truncated_solve_times(solve_capped: Callable[[int], object], iterations: int) -> list[float]:
    """Seconds from the start of a solve to the end of each iteration ``0..iterations``.

    For a ``--trace`` pass only: a compiled loop has no clock, so iteration ``i`` is timed as the
    same solve stopped after ``i`` iterations (``solve_capped(i)``), best of three.
    """
    out = []
    for i in range(iterations + 1):
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter_ns()
            solve_capped(i)
            best = min(best, time.perf_counter_ns() - t0)
        out.append(best * 1e-9)
    return out


def trace_rows(trace, iterations: int, columns: tuple[str, ...]) -> list[dict[str, float]]:
    """The per-iteration rows of a compiled loop's trace array: row ``i`` (``0..iterations``) holds
    ``columns`` in order."""
    return [
        {"iteration": i, **{c: trace[i, j] for j, c in enumerate(columns)}}
        for i in range(iterations + 1)
    ]


def require_penalties(name: str, ocp: Any) -> None:
    """A compiled loop minimises the penalised cost only: hard constraints are a ConfigError (the
    planner refuses them earlier through the backend's ``HARD_CONSTRAINTS = False``)."""
    if ocp.spec.constraints == "hard":
        raise ConfigError(f'{name} has no hard constraints: use constraints = "penalty" or "none"')
