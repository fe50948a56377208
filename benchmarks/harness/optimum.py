"""The tight reference every step's answer is measured against, in this process or spread over
worker processes.

Each step's problem is solved again to ``max|g| <= 1e-10`` from the answer under test (warm) and
from zeros (cold), and the lower cost is the reference. Without hard constraints (eq. 4, or eq. 16
with penalties) the solver is a compiled Newton method on the shared cost, its exact gradient and
(at short horizons) its exact Hessian (:mod:`solvers.compiled.newton_kernel`), every step of a closed loop
in one compiled call; a step where it converges from neither start, and every step of a problem
with hard limits, is solved by IPOPT at tolerance 1e-10 from the same two starts instead
(``method = "ipopt"`` always uses IPOPT); with penalties IPOPT solves the penalised problem's smooth
epigraph form (:meth:`~solvers.problem.ocp.OCP.nlp_epigraph`: a slack per penalty), whose optimum
is the penalised cost's, where a stiff penalty (a limit of 80 N squared) stalls both Newton and
IPOPT on the cost's kink. Both give the same reference costs (the test suite
compares them on sampled steps of every scenario); Newton takes microseconds a solve where IPOPT
takes a millisecond or more, most of it a fixed cost per call.

The reference solves run in this process after each closed loop, or, where they are slow
(:func:`wants_workers`, or as ``--jobs`` says), in worker processes: only after a closed loop has
finished, never while a loop is being timed (the workers are started and ready before the first
timed step, and are idle between batches).
"""

from __future__ import annotations

import itertools
from typing import Protocol

import numpy as np

from benchmarks.harness import interrupts
from benchmarks.workers import spawn_pool
from solvers.problem.ocp import OCP, ProblemSpec
from solvers.registry import make_solver

REFERENCE_TOL = 1e-10  # the reference's tolerance: max|g| (Newton), IPOPT's tol
REFERENCE_MAX_ITER = 500
#: Newton's budget from zeros: a start far from the answer under test, worth trying for a better
#: local optimum, which Newton reaches in a few tens of iterations when it reaches it; a point not
#: converged still bounds the optimum.
REFERENCE_COLD_MAX_ITER = 100
#: How the reference is solved: Newton where the problem allows it (IPOPT where it does not, or
#: where Newton fails from both starts), or IPOPT always.
METHODS = ("newton", "ipopt")
NEWTON_MAX_LS = 60  # Armijo halvings per Newton iteration
C1 = 1e-4  # Armijo's constant
#: Above this horizon a Newton reference solve takes milliseconds (against tens of microseconds at
#: the paper's Np = 6: ``python -m benchmarks.micro.optimum`` measures it): worth worker processes,
#: which cost seconds to start.
WORKERS_FROM_NP = 20


def wants_workers(spec: ProblemSpec) -> bool:
    """Whether the reference solves of ``spec`` are slow enough for worker processes: IPOPT's
    (hard limits) or a long horizon."""
    return spec.constraints == "hard" or spec.Np > WORKERS_FROM_NP


class Optima(Protocol):
    """What the runner needs: the reference cost of many steps of one problem."""

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray: ...


class Newton:
    """The compiled Newton method of :mod:`solvers.compiled.newton_kernel` on one problem's cost."""

    def __init__(self, ocp: OCP) -> None:
        from solvers.compiled.ccall import function_address
        from solvers.compiled.codegen import hessian_function, load_cost_grad_hess
        from solvers.compiled.cost_stages import load_fg

        self.ocp = ocp
        self._lib, fn = load_fg(ocp)  # RCPROP's C (its default form): compiled once, cached
        self._fg = function_address(fn)
        # the exact Hessian's C where it is small (0: by differences of the gradient)
        self._hess_lib, self._fh = None, 0
        if (hess := hessian_function(ocp)) is not None:
            self._hess_lib, fh = load_cost_grad_hess(hess)
            self._fh = function_address(fh)
        self._opt = np.array(
            [REFERENCE_MAX_ITER, REFERENCE_TOL, C1, NEWTON_MAX_LS, REFERENCE_COLD_MAX_ITER], float
        )

    def solve_all(
        self, P: np.ndarray, W0: np.ndarray, warm: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Newton at every step ``i`` (parameters ``P[i]``) from ``W0[i]`` where ``warm[i]``, and
        from zeros, in one compiled call: ``(W, converged)``, ``W[i, k]`` the point reached from
        the warm (``k = 0``) or cold (``k = 1``) start, NaN where that start was not run or the
        cost is not finite there; ``converged[i, k]`` whether it met the tolerance."""
        from solvers.compiled.newton_kernel import EXIT_CONVERGED, newton_batch

        W, codes = newton_batch(self._fg, self._fh, P, W0, warm, self._opt)
        return W, codes == EXIT_CONVERGED

    def costs(self, W: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The cost at each point ``W[k]`` with parameters ``P[k]`` as every step's own cost is
        evaluated (the shared CasADi function of cost and gradient, in one mapped call), so that a
        solver at the same point is exactly at the reference: the generated C can differ from it
        in the last bits."""
        if not len(W):
            return np.zeros(0)
        batch = self.ocp.cost_grad.map(len(W))
        J = batch(np.ascontiguousarray(W.T), np.ascontiguousarray(P.T))[0]
        return np.asarray(J, float).ravel()


class Epigraph:
    """IPOPT at the reference's tolerance on the penalised problem's epigraph form
    (:meth:`~solvers.problem.ocp.OCP.nlp_epigraph`), answering as a backend's ``solve`` does."""

    def __init__(self, ocp: OCP) -> None:
        import casadi as ca

        from solvers.base import SolveResult

        self.ocp, self._result = ocp, SolveResult
        nlp = ocp.nlp_epigraph()
        self._h, self._bounds = nlp.pop("h"), {k: nlp.pop(k) for k in ("lbx", "ubx", "lbg", "ubg")}
        opts = {
            "ipopt.tol": REFERENCE_TOL,
            "ipopt.max_iter": REFERENCE_MAX_ITER,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "show_eval_warnings": False,
            # no multipliers of p after the solve: unused, and a warning on stderr where the
            # solve ended at a NaN ("Failed to calculate multipliers", a diverged closed loop)
            "calc_lam_p": False,
        }
        self._solver = ca.nlpsol("reference", "ipopt", nlp, opts)

    def solve(self, state: np.ndarray, window: np.ndarray, start: np.ndarray | None):
        from solvers.base import Status

        ocp = self.ocp
        p = ocp.param(state, window)
        w0 = np.zeros(ocp.spec.n_u) if start is None else np.asarray(start, float)
        s0 = np.maximum(0.0, np.asarray(self._h(w0, p), float).ravel())
        sol = self._solver(x0=np.concatenate([w0, s0]), p=p, **self._bounds)
        w = np.asarray(sol["x"], float).ravel()[: ocp.spec.n_u]
        ok = bool(self._solver.stats()["success"]) and np.all(np.isfinite(w))
        cost = float(ocp.cost(w, p)) if ok else np.nan
        status = Status.CONVERGED if ok else Status.FAILED
        return self._result(w, cost, status, int(self._solver.stats()["iter_count"]))


class Optimum:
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
            if self.ocp.spec.penalised:
                self._ipopt = Epigraph(self.ocp)
            else:
                self._ipopt = make_solver(
                    "ipopt", self.ocp, {"tol": REFERENCE_TOL, "max_iter": REFERENCE_MAX_ITER}
                )
        return self._ipopt

    @staticmethod
    def _usable(candidate: np.ndarray | None) -> bool:
        """Whether the answer under test can be a warm start: given, and finite."""
        return candidate is not None and bool(np.all(np.isfinite(candidate)))

    @classmethod
    def _starts(cls, candidate: np.ndarray | None) -> list[np.ndarray | None]:
        return [candidate, None] if cls._usable(candidate) else [None]

    def _params(self, states: np.ndarray, windows: list) -> np.ndarray:
        """Every step's parameter vector (:meth:`~solvers.problem.ocp.OCP.param`), one row each."""
        n = len(states)
        rows = [np.asarray(states, float).reshape(n, -1), np.asarray(windows, float).reshape(n, -1)]
        return np.ascontiguousarray(np.hstack(rows))

    def _warm_starts(self, candidates: list, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(W0, warm)``: each step's candidate as a warm start, where it is :meth:`_usable` (a
        row of zeros and ``warm`` False where it is not)."""
        W0 = np.zeros((n, self.ocp.spec.n_u))
        warm = np.zeros(n, bool)
        for i, c in enumerate(candidates):
            if self._usable(c):
                W0[i], warm[i] = c, True
        return W0, warm

    def costs(self, states: np.ndarray, windows: list, candidates: list) -> np.ndarray:
        """The reference cost of each step: the best of a warm start from its candidate (the
        answer under test) and a cold start, NaN if both fail. Newton from every start, one
        evaluation of every point it reached, then IPOPT from both starts at each step Newton
        converged on from neither."""
        n = len(states)
        best = np.full(n, np.inf)
        todo = list(range(n))  # the steps IPOPT solves
        if self.newton is not None and n:
            P = self._params(states, windows)
            W0, warm = self._warm_starts(candidates, n)
            W, converged = self.newton.solve_all(P, W0, warm)
            # a point not converged still bounds the optimum: every finite one is evaluated
            owner, start = np.nonzero(np.isfinite(W).all(axis=2))
            np.minimum.at(best, owner, self.newton.costs(W[owner, start], P[owner]))
            todo = np.flatnonzero(~converged.any(axis=1)).tolist()
            self.fallbacks += len(todo)
        for i in todo:
            for start in self._starts(candidates[i]):
                try:
                    r = self.ipopt.solve(states[i], windows[i], start)
                except RuntimeError:
                    continue
                finally:
                    interrupts.check()  # a Ctrl-C IPOPT's callback turned into a failed solve
                if r.success:  # IPOPT's objective is the shared cost itself
                    best[i] = min(best[i], r.cost)
        return np.where(np.isfinite(best), best, np.nan)


# -- worker processes ---------------------------------------------------------------------------
_WORKER_REFS: dict[ProblemSpec, Optimum] = {}


def _ready() -> bool:
    return True


def _worker_costs(spec: ProblemSpec, states, windows, candidates) -> np.ndarray:
    if spec not in _WORKER_REFS:
        _WORKER_REFS[spec] = Optimum(OCP(spec))
    return _WORKER_REFS[spec].costs(states, windows, candidates)


class OptimumPool:
    """Optima of any problem, computed in ``jobs`` worker processes (spawned, so that nothing
    of the parent's CasADi or numba state is forked)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self._pool = spawn_pool(jobs)
        # start every worker now and wait: none may be starting up while a loop is timed
        for f in [self._pool.submit(_ready) for _ in range(jobs)]:
            f.result()

    def reference(self, spec: ProblemSpec) -> _PooledOptimum:
        return _PooledOptimum(self, spec)

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


class _PooledOptimum:
    """The :class:`Optimum` interface (``costs``) of one problem, served by a pool."""

    def __init__(self, pool: OptimumPool, spec: ProblemSpec) -> None:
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
