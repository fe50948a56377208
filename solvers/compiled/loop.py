"""What the compiled backends (RCPROP's, the first-order and Gauss-Newton numba loops) share outside
the loop; :class:`CompiledLoop`, the backend around such a loop, and :class:`KernelSetup`, what a
backend hands it."""

from __future__ import annotations

import abc
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from solvers.base import Solver, SolveResult, Status, required
from solvers.errors import ConfigError

if TYPE_CHECKING:
    from solvers.problem.ocp import OCP

#: What the harness's timer holds for a compiled loop on the cost and gradient (the report prints
#: it per solver).
TIMED_REGION = (
    "one call of numba-compiled code that writes the state and reference window into the "
    "parameter vector and runs the loop, which calls the generated C of the cost and gradient "
    "through a function pointer and returns the input, cost, max|g|, iteration count and exit "
    "code; the trace array is read after the timer"
)

#: The values of the ``expression`` option of the loops on the cost and gradient: the form of its
#: generated C (:func:`solvers.compiled.cost_stages.expression_form`).
EXPRESSIONS = ("auto", "flat", "stagewise")


@dataclass(frozen=True)
class KernelSetup:
    """Everything :class:`CompiledLoop` needs to run a backend's compiled loop.

    Attributes:
        solve: the loop, ``solve(fn, warm, p, opt, *buffers, trace) -> (u, J, max|g|, iterations,
            backtracks, exit code)`` on a packed parameter vector.
        entry: the same loop called as ``entry(table, warm, state, window)``, which writes the
            parameter vector first (see :func:`solvers.compiled.rcprop_kernel.rprop_entry`): what
            :meth:`CompiledLoop.solve` calls.
        statuses: exit code -> the project's status.
        fn: the address of the generated (or hand-written) C function the loop calls.
        p: the parameter buffer; the state and window are written into it from ``p0`` on.
        opt: the loop's options vector.
        cap: where ``opt`` holds the iteration cap (a ``--trace`` pass lowers it).
        trace: the trace array the loop fills, one row per iteration, ``TRACE_FIELDS`` columns.
        buffers: work arrays the loop fills, passed between ``opt`` and ``trace``.
        p0: where the state starts in ``p`` (after the packed problem of a hand-written gradient).
        library: what ``fn`` lives in (a loaded shared library), kept alive with the backend.
    """

    solve: Callable[..., tuple[Any, ...]]
    entry: Callable[..., tuple[Any, ...]]
    statuses: Mapping[int, Status]
    fn: int
    p: np.ndarray
    opt: np.ndarray
    cap: int
    trace: np.ndarray
    buffers: tuple[np.ndarray, ...] = ()
    p0: int = 0
    library: Any = None


class CompiledLoop(Solver):
    """The backend around a numba-compiled loop that calls the shared problem's generated C
    through a function pointer: the cost and gradient (RPROP, RCPROP, iRprop-, gradient descent,
    Nesterov) or the residuals and their Jacobian (Gauss-Newton, RTI).

    A subclass declares ``info`` and ``TRACE_FIELDS`` and writes :meth:`kernel_setup`; the
    constructor calls it, then compiles the loop (or loads it from numba's cache) by solving once.
    """

    #: The trace array's columns, in order (each iteration's row of :meth:`trace`).
    TRACE_FIELDS: ClassVar[tuple[str, ...]] = required("the trace array's columns")
    _last: KernelResult | None = None

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        super().__init__(ocp, options)
        k = self.kernel_setup()
        self._solve, self._entry, self._status = k.solve, k.entry, dict(k.statuses)
        self._fg, self._p, self._opt, self._cap = k.fn, k.p, k.opt, k.cap
        self._trace, self._buffers, self._p0, self._lib = k.trace, k.buffers, k.p0, k.library
        self._load_kernel()

    @abc.abstractmethod
    def kernel_setup(self) -> KernelSetup:
        """The compiled loop for ``self.ocp`` and ``self.options``, with its buffers (build time:
        code generation and loading happen here)."""

    def _load_kernel(self) -> None:
        """The zero warm start, and one solve from it at rest through each entry (the kernel on a
        packed parameter vector, and ``_entry``): numba compiles them now (or loads them from its
        cache), so that build time is not charged to step 1."""
        from solvers.compiled.ccall import buffer_table

        n_u, o, nx = self.ocp.spec.n_u, self._p0, self.ocp.nx
        self._zeros = np.zeros(n_u)
        self._p_state = self._p[o : o + nx]  # views of the parameter buffer, written per solve
        self._p_ref = self._p[o + nx :].reshape(self.ocp.spec.Np + 1, nx)
        p = self._param(np.zeros(nx), np.zeros(self._p_ref.shape))
        self._solve(self._fg, self._zeros, p, self._opt, *self._buffers, self._trace)
        # the fixed inputs of _entry in one int64 array, which keeps the arrays it points to
        self._table = buffer_table(self._fg, o, self._p, self._opt, *self._buffers, self._trace)
        self._entry(self._table, self._zeros, np.zeros(nx), np.zeros(self._p_ref.shape))

    def _param(self, state: np.ndarray, ref_window: np.ndarray) -> np.ndarray:
        """The parameter vector, written into one reused buffer (no allocation)."""
        if ref_window.shape != self._p_ref.shape:  # it would broadcast, silently
            raise ValueError(
                f"reference window of shape {ref_window.shape}, not {self._p_ref.shape}"
            )
        self._p_state[:] = state
        self._p_ref[:] = ref_window
        return self._p

    @property
    def kernel(self) -> Any:
        """The compiled loop, as ``kernel(fn, warm, *kernel_inputs()[1:])`` on a packed parameter
        vector (:meth:`solve` calls it through :attr:`entry`, which packs it first)."""
        return self._solve

    @property
    def entry(self) -> tuple[Any, np.ndarray]:
        """``(f, table)``: :meth:`solve` runs ``f(table, warm, state, window)``, the compiled code
        that writes the state and window into the parameter vector, then runs the loop."""
        return self._entry, self._table

    def kernel_inputs(self, state: np.ndarray, ref_window: np.ndarray) -> tuple[Any, ...]:
        """``(fn, p, opt, *buffers, trace)``: what :attr:`kernel` takes after the warm start, for
        benchmarks that call it with no backend around it (``p`` is a packed copy)."""
        p = self._param(state, ref_window).copy()
        return (self._fg, p, self._opt, *self._buffers, self._trace)

    def solve(self, state: np.ndarray, ref: np.ndarray, warm: np.ndarray | None) -> SolveResult:
        out = self._entry(self._table, self._zeros if warm is None else warm, state, ref)
        self._last = res = KernelResult(out, self._status)
        return res

    @property
    def _iters(self) -> int:
        """The last solve's iteration count (0 before the first)."""
        return 0 if self._last is None else self._last._out[3]

    def iteration_times(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None, iterations: int
    ) -> list[float]:
        """Seconds from the start of a solve to the end of each iteration (``--trace`` only)."""
        w0 = self._zeros if warm is None else warm
        opt = self._opt.copy()
        p = self._param(state, ref_window).copy()
        buffers = [np.empty_like(b) for b in self._buffers]
        scratch = np.empty_like(self._trace)

        def capped(i: int) -> None:
            opt[self._cap] = i
            self._solve(self._fg, w0, p, opt, *buffers, scratch)

        return truncated_solve_times(capped, iterations)

    def trace(self) -> list[dict[str, float]]:
        """Per iteration (``0..iterations``): the ``TRACE_FIELDS`` of the last solve."""
        return trace_rows(self._trace, self._iters, self.TRACE_FIELDS)

    def trace_snapshot(self) -> tuple[np.ndarray, int]:
        """The last solve's trace as it is (a copy of its rows), for :meth:`trace_from` later: the
        harness keeps this between two timed solves instead of building rows there."""
        return self._trace[: self._iters + 1].copy(), self._iters

    def trace_from(self, snapshot: tuple[np.ndarray, int]) -> list[dict[str, float]]:
        """:meth:`trace` of the solve ``snapshot`` was taken after."""
        trace, iters = snapshot
        return trace_rows(trace, iters, self.TRACE_FIELDS)


class KernelResult(SolveResult):
    """A :class:`SolveResult` over a compiled loop's own return ``(u, J, max|g|, iterations,
    backtracks, exit code)``, decoded when a field is read.

    :meth:`CompiledLoop.solve` returns it so that the timed region holds the compiled call and
    one small object, not the decoding of the exit code and the building of a dataclass (a
    sizeable share of a Gauss-Newton step): the exit code itself comes back inside the timer.
    Its fields read as a SolveResult's (``kkt`` is max|g|, ``extras`` the backtracks, no
    ``solver_time_s``); they are read-only.
    """

    __slots__ = ("_out", "_statuses")

    def __init__(self, out: tuple[Any, ...], statuses: dict[int, Any]) -> None:
        self._out = out
        self._statuses = statuses

    @property
    def u(self) -> np.ndarray:
        return self._out[0]

    @property
    def cost(self) -> float:
        return self._out[1]

    @property
    def reported(self) -> Any:
        return self._statuses[self._out[5]]

    @property
    def iterations(self) -> int:
        return self._out[3]

    @property
    def kkt(self) -> float:
        return self._out[2]

    @property
    def extras(self) -> dict[str, Any]:
        return {"backtracks": self._out[4]}


def exit_statuses(kernel: Any) -> dict[int, Any]:
    """A compiled loop's four exit codes (``EXIT_CONVERGED``, ``EXIT_BUDGET``, ``EXIT_STALLED``,
    ``EXIT_NONFINITE`` of its ``kernel`` module) as the project's statuses."""
    from solvers.base import Status

    return {
        kernel.EXIT_CONVERGED: Status.CONVERGED,
        kernel.EXIT_BUDGET: Status.BUDGET_EXHAUSTED,
        kernel.EXIT_STALLED: Status.STALLED,
        kernel.EXIT_NONFINITE: Status.NONFINITE,
    }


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
    planner refuses them earlier through the backend's ``info.hard_constraints = False``)."""
    if ocp.spec.constraints == "hard":
        raise ConfigError(f'{name} has no hard constraints: use constraints = "penalty" or "none"')
