"""The tight reference every step's answer is measured against, in this process or spread over
worker processes.

Each step's problem is solved again by IPOPT at tolerance 1e-10, from the answer under test (warm)
and from zeros (cold), and the lower cost is the reference. This is the harness's most expensive
work (two IPOPT solves a step), so by default it runs in worker processes, one per core: only after
a closed loop has finished, never while a loop is being timed (the workers are started and ready
before the first timed step, and are idle between batches).
"""

from __future__ import annotations

import itertools
import math
from typing import Protocol

import numpy as np

from benchmarks.workers import spawn_pool
from solvers.problem import OCP, ProblemSpec
from solvers.registry import make_solver

REFERENCE_TOL = 1e-10  # the tight IPOPT reference's tolerance
REFERENCE_MAX_ITER = 500


class References(Protocol):
    """What the runner needs: the reference cost of many steps of one problem."""

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray: ...


class Reference:
    """The reference of one problem, solved in this process."""

    def __init__(self, ocp: OCP) -> None:
        self.solver = make_solver(
            "ipopt", ocp, {"tol": REFERENCE_TOL, "max_iter": REFERENCE_MAX_ITER}
        )

    def cost(self, state: np.ndarray, window: np.ndarray, candidate: np.ndarray | None) -> float:
        """The best cost of a warm start from ``candidate`` and a cold start (NaN if both fail)."""
        best = math.inf
        for start in (candidate, None):
            if start is not None and not np.all(np.isfinite(start)):
                continue
            try:
                r = self.solver.solve(state, window, start)
            except RuntimeError:
                continue
            if r.success:  # IPOPT's objective is the shared cost itself
                best = min(best, r.cost)
        return best if math.isfinite(best) else float("nan")

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray:
        return np.array([self.cost(q, w, c) for q, w, c in zip(states, windows, candidates)])


# -- worker processes ---------------------------------------------------------------------------
_WORKER_REFS: dict[ProblemSpec, Reference] = {}


def _ready() -> bool:
    return True


def _worker_costs(spec: ProblemSpec, states, windows, candidates) -> np.ndarray:
    if spec not in _WORKER_REFS:
        _WORKER_REFS[spec] = Reference(OCP(spec))
    return _WORKER_REFS[spec].costs(states, windows, candidates)


class ReferencePool:
    """References of any problem, computed in ``jobs`` worker processes (spawned, so that nothing
    of the parent's CasADi or numba state is forked)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self._pool = spawn_pool(jobs)
        # start every worker now and wait: none may be starting up while a loop is timed
        for f in [self._pool.submit(_ready) for _ in range(jobs)]:
            f.result()

    def reference(self, spec: ProblemSpec) -> _PooledReference:
        return _PooledReference(self, spec)

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


class _PooledReference:
    """The :class:`Reference` interface (``costs``) of one problem, served by a pool."""

    def __init__(self, pool: ReferencePool, spec: ProblemSpec) -> None:
        self.pool, self.spec = pool, spec

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray:
        n, jobs = len(states), self.pool.jobs
        bounds = np.linspace(0, n, jobs + 1).astype(int)
        futures = [
            self.pool._pool.submit(
                _worker_costs, self.spec, states[a:b], windows[a:b], candidates[a:b]
            )
            for a, b in itertools.pairwise(bounds)
            if b > a
        ]
        return np.concatenate([f.result() for f in futures]) if futures else np.zeros(0)
