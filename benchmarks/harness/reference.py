"""The tight reference every step's answer is measured against, in this process or spread over
worker processes.

Each step's problem is solved again to ``max|g| <= 1e-10`` from the answer under test (warm) and
from zeros (cold), and the lower cost is the reference. Without hard constraints (eq. 4, or eq. 16
with penalties) the solver is a compiled Newton method on the shared cost and its exact gradient
(:mod:`solvers.newton_kernel`); a step where it converges from neither start, and every step of a
problem with hard limits, is solved by IPOPT at tolerance 1e-10 from the same two starts instead
(``method = "ipopt"`` always uses IPOPT). Both give the same reference costs (the test suite
compares them on sampled steps of every scenario); Newton takes tens of microseconds a solve where
IPOPT takes a millisecond or more, most of it a fixed cost per call.

The reference solves run in this process after each closed loop, or, where they are slow
(:func:`wants_workers`, or as ``--jobs`` says), in worker processes: only after a closed loop has
finished, never while a loop is being timed (the workers are started and ready before the first
timed step, and are idle between batches).
"""

from __future__ import annotations

import itertools
import math
from typing import Protocol

import numpy as np

from benchmarks.workers import spawn_pool
from solvers.problem import OCP, ProblemSpec
from solvers.registry import make_solver

REFERENCE_TOL = 1e-10  # the reference's tolerance: max|g| (Newton), IPOPT's tol
REFERENCE_MAX_ITER = 500
#: How the reference is solved: Newton where the problem allows it (IPOPT where it does not, or
#: where Newton fails from both starts), or IPOPT always.
METHODS = ("newton", "ipopt")
NEWTON_MAX_LS = 60  # Armijo halvings per Newton iteration
C1 = 1e-4  # Armijo's constant
#: Above this horizon a Newton reference solve takes milliseconds (about 2.6 ms at Np = 50, 18 ms
#: at 100, against 0.1 ms at the paper's Np = 6): worth worker processes, which cost seconds to
#: start.
WORKERS_FROM_NP = 20


def wants_workers(spec: ProblemSpec) -> bool:
    """Whether the reference solves of ``spec`` are slow enough for worker processes: IPOPT's
    (hard limits) or a long horizon."""
    return spec.constraints == "hard" or spec.Np > WORKERS_FROM_NP


class References(Protocol):
    """What the runner needs: the reference cost of many steps of one problem."""

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray: ...


class Newton:
    """The compiled Newton method of :mod:`solvers.newton_kernel` on one problem's cost."""

    def __init__(self, ocp: OCP) -> None:
        from solvers.codegen import load_cost_grad
        from solvers.newton_kernel import newton_solve
        from solvers.rcprop_kernel import function_address

        self.ocp = ocp
        self._lib, fn = load_cost_grad(ocp.cost_grad)  # RCPROP's C: compiled once, cached
        self._fg = function_address(fn)
        self._solve = newton_solve
        self._opt = np.array([REFERENCE_MAX_ITER, REFERENCE_TOL, C1, NEWTON_MAX_LS], float)
        self._zeros = np.zeros(ocp.spec.n_u)

    def solve(self, p: np.ndarray, start: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """``(w, converged)`` from ``start`` (None: zeros) for the parameters ``p``; ``w`` is NaN
        when the cost is not finite there."""
        from solvers.newton_kernel import EXIT_CONVERGED

        w0 = self._zeros if start is None else np.ascontiguousarray(start, dtype=float)
        w, J, _, _, code = self._solve(self._fg, w0, p, self._opt)
        if not math.isfinite(J):
            return np.full_like(w0, np.nan), False
        return w, code == EXIT_CONVERGED

    def costs(self, ws: list[np.ndarray], ps: list[np.ndarray]) -> np.ndarray:
        """The cost at each ``(w, p)`` as every step's own cost is evaluated (the shared CasADi
        function of cost and gradient, in one mapped call), so that a solver at the same point is
        exactly at the reference: the generated C can differ from it in the last bits."""
        if not ws:
            return np.zeros(0)
        batch = self.ocp.cost_grad.map(len(ws))
        return np.asarray(batch(np.column_stack(ws), np.column_stack(ps))[0], float).ravel()


class Reference:
    """The reference of one problem, solved in this process (see the module docstring)."""

    def __init__(self, ocp: OCP, method: str = "newton") -> None:
        if method not in METHODS:
            raise ValueError(f"reference method must be one of {METHODS}, got {method!r}")
        self.ocp = ocp
        use_newton = method == "newton" and ocp.spec.constraints != "hard"
        self.newton = Newton(ocp) if use_newton else None
        self._ipopt = None
        self.fallbacks = 0  # steps Newton did not converge on (solved by IPOPT)

    @property
    def ipopt(self):
        if self._ipopt is None:
            self._ipopt = make_solver(
                "ipopt", self.ocp, {"tol": REFERENCE_TOL, "max_iter": REFERENCE_MAX_ITER}
            )
        return self._ipopt

    @staticmethod
    def _starts(candidate: np.ndarray | None) -> list[np.ndarray | None]:
        warm = candidate is not None and bool(np.all(np.isfinite(candidate)))
        return [candidate, None] if warm else [None]

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray:
        """The reference cost of each step: the best of a warm start from its candidate (the
        answer under test) and a cold start, NaN if both fail. Newton from every start, one
        evaluation of every point it reached, then IPOPT from both starts at each step Newton
        converged on from neither."""
        n = len(states)
        best = np.full(n, np.inf)
        todo = list(range(n))  # the steps IPOPT solves
        if self.newton is not None:
            converged = np.zeros(n, bool)
            points, params, owner = [], [], []
            for i, (q, window, c) in enumerate(zip(states, windows, candidates)):
                p = self.ocp.param(q, window)
                for start in self._starts(c):
                    w, ok = self.newton.solve(p, start)
                    converged[i] |= ok
                    if np.all(np.isfinite(w)):  # a point not converged still bounds the optimum
                        points.append(w)
                        params.append(p)
                        owner.append(i)
            np.minimum.at(best, np.asarray(owner, int), self.newton.costs(points, params))
            todo = [i for i in range(n) if not converged[i]]
            self.fallbacks += len(todo)
        for i in todo:
            for start in self._starts(candidates[i]):
                try:
                    r = self.ipopt.solve(states[i], windows[i], start)
                except RuntimeError:
                    continue
                if r.success:  # IPOPT's objective is the shared cost itself
                    best[i] = min(best[i], r.cost)
        return np.where(np.isfinite(best), best, np.nan)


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
