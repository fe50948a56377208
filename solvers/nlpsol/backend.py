"""What the CasADi ``nlpsol`` backends (IPOPT, sqpmethod) share: transcription, call, result.

A subclass declares its ``info`` (its options among them), names its plugin (``PLUGIN``), writes
the native options it hands to CasADi (:meth:`NlpsolBackend.native`), and maps the plugin's
``return_status`` strings onto :class:`~solvers.base.Status` (``STATUS_MAP``).

What CasADi writes to ``sys.stderr`` during a solve goes to a sink (:data:`SINK`): the whole QP
(every input, every matrix) that a QP solver which raised inside sqpmethod is printed with
(``Function::operator()`` prints its inputs before re-raising, whatever the options), alpaqa's and
fatrop's warnings on a NaN met, and "Failed to calculate multipliers" after a solve that ended on
one. No option silences the first: a QP that does not raise (``error_on_fail = False``) is one that
sqpmethod goes on from as if it had been solved, and its step would count as a usable one. The
solve's outcome is its status; the exception's own message is kept in the step's result.
"""

from __future__ import annotations

import abc
import os
import sys
import tempfile
import time
from collections.abc import Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from solvers.base import Solver, SolveResult, Status
from solvers.errors import SolverBuildError

if TYPE_CHECKING:
    from solvers.problem.ocp import OCP

#: What the harness's timer holds for the nlpsol call path (the report prints it per solver).
TIMED_REGION = (
    "through CasADi's Python binding: the parameter vector (numpy), the multiple-shooting lift "
    "where used, the nlpsol call (inputs converted to DM, the solve, outputs back), the input "
    "read out, sys.stderr swapped for a sink around the call; the return status, iteration count "
    "and t_wall_total (CasADi's stats()) are read after the timer, before the next solve, and so "
    "is the per-iteration trace"
)


class _Sink:
    """A text stream that keeps nothing (what CasADi writes to ``sys.stderr`` during a solve)."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


#: Where ``sys.stderr`` points during a solve (the module's docstring says why).
SINK = _Sink()


def _restore(stderr: object) -> None:
    """Point ``sys.stderr`` back at what it was before a solve; never at :data:`SINK` (which it
    was if another thread's solve had swapped it first), so that no solve leaves it there."""
    if stderr is not SINK:
        sys.stderr = stderr


#: The ``extras`` of a solve that did not start (:meth:`NlpsolBackend.start` gave no point).
NO_START = {"native_status": "not started: no start point the solver can take"}


@contextmanager
def quiet_stdout():
    """Swallow what C code prints on file descriptor 1 (qpOASES' banner, IPOPT's header).

    C's own stdout buffer is flushed into the sink before file descriptor 1 is restored: left in the
    buffer, the banner would reach the real output at the next flush, long after.
    """
    import ctypes

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield
        finally:
            libc.fflush(None)
            os.dup2(saved, 1)
            os.close(saved)


#: The most work ``shooting = "auto"`` gives single shooting (IPOPT): free inputs times the
#: instructions of the flat cost and gradient. CasADi builds the exact Hessian of the Lagrangian
#: in about one sweep of the cost's expression per free input, dense under single shooting, so its
#: build time grows with this product; multiple shooting's Hessian is block-sparse, its build
#: grows with the horizon alone. The library's problems but the largest chain are below the bound
#: (the robot at the paper's horizon: a thousandth of it).
SINGLE_MAX_WORK = 5_000_000


def shooting_path(shooting: str, ocp: OCP) -> str:
    """The transcription of the ``shooting`` option, ``auto`` resolved by the problem's size
    (:data:`SINGLE_MAX_WORK`)."""
    if shooting != "auto":
        return shooting
    work = ocp.spec.n_u * ocp.cost_grad.n_instructions()
    return "single" if work <= SINGLE_MAX_WORK else "multiple"


def jit_options(jit: bool) -> dict[str, Any]:
    """CasADi options that compile the problem's functions to C with the system compiler (as
    RCPROP's ``gradient = "codegen"`` does) instead of evaluating them in CasADi's virtual machine."""
    if not jit:
        return {}
    return {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"], "verbose": False}}


class NlpsolBackend(Solver):
    """Base of the nlpsol backends. Not registered itself."""

    #: The nlpsol plugin's name in CasADi (``ca.nlpsol(name, PLUGIN, ...)``).
    PLUGIN: ClassVar[str] = ""
    #: The plugin's ``return_status`` strings -> the project's status (anything else: FAILED).
    STATUS_MAP: ClassVar[Mapping[str, Status]] = {}

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        import casadi as ca

        super().__init__(ocp, options)
        self._multiple = shooting_path(self.options["shooting"], ocp) == "multiple"
        nlp = self.transcription()
        self._native = self.native(nlp)
        problem = {k: nlp[k] for k in ("x", "p", "f", "g")}
        try:
            with quiet_stdout():
                self._solver = ca.nlpsol(self.info.name, self.PLUGIN, problem, self._native)
        except RuntimeError as e:
            name = self.info.name
            raise SolverBuildError(f"{name}: CasADi could not build the solver: {e}") from e
        # converted once: handing numpy bounds to the solver converts them on every call (tens of
        # microseconds a solve), which a real controller would not pay either
        self._bounds = {k: ca.DM(nlp[k]) for k in ("lbx", "ubx", "lbg", "ubg")}
        self._n_u = ocp.spec.n_u
        # where the free inputs sit in the solution (the first n_u entries unless it says otherwise)
        self._u_at = nlp.get("u_index", slice(0, self._n_u))
        self._zeros = np.zeros(self._n_u)
        self._nans = np.full(self._n_u, np.nan)  # the input of a solve that did not start
        self._stats: dict[str, Any] = {}
        self._pending: NlpsolResult | None = None  # the last result, until its stats are read
        self._traced: Any = None

    @abc.abstractmethod
    def native(self, nlp: dict) -> dict[str, Any]:
        """The options handed to ``ca.nlpsol`` (all of them differ from CasADi's defaults)."""

    def transcription(self) -> dict:
        """The NLP of the ``shooting`` option, from :class:`~solvers.problem.ocp.OCP`."""
        return self.ocp.nlp_multiple() if self._multiple else self.ocp.nlp_single()

    def start(self, w0: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The solver's initial point from free inputs ``w0`` (lifted for multiple shooting); None:
        no point the plugin can be started from (the solve fails without calling it)."""
        return self.ocp.lift(w0, p) if self._multiple else w0

    def status(self, stats: Mapping[str, Any]) -> tuple[Status, Any]:
        """The project's status and the plugin's own, from ``stats()``."""
        native = stats["return_status"]
        return self.STATUS_MAP.get(native, Status.FAILED), native

    @property
    def native_options(self) -> dict[str, Any]:
        import casadi as ca

        return {
            k: (v if not isinstance(v, ca.Function) else f"<Function {v.name()}>")
            for k, v in self._native.items()
        }

    def solve(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None
    ) -> SolveResult:
        if self._pending is not None:  # a result nobody read yet keeps its own solve's stats
            self._pending.settle()
        p = self.ocp.param(state, ref_window)
        w0 = self._zeros if warm is None else warm
        x0 = self.start(w0, p)
        if x0 is None:
            self._stats = {}  # no statistics, no trace
            return SolveResult(self._nans, np.nan, Status.FAILED, 0, extras=dict(NO_START))
        stderr, sys.stderr = sys.stderr, SINK
        try:
            sol = self._solver(x0=x0, p=p, **self._bounds)
        finally:
            _restore(stderr)
        self._pending = res = NlpsolResult(sol["x"].full().ravel()[self._u_at], sol["f"], self)
        return res

    def read_stats(self) -> dict[str, Any]:
        """The statistics of the last solve (``stats()``), read once per solve, after the timer."""
        self._stats = self._solver.stats()
        self._pending = None
        return self._stats

    def iterations_of(self, stats: Mapping[str, Any]) -> int:
        """The iteration count a solve's ``stats`` report."""
        return int(stats.get("iter_count", 0))

    def iteration_times(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None, iterations: int
    ) -> list[float] | None:
        """Seconds from the start of a solve to each iteration, from a solver built with an
        ``iteration_callback`` (a ``--trace`` pass only: the callback costs time itself); None for
        a solve that did not start (:meth:`start`)."""
        if self._traced is None:
            import casadi as ca

            self._stamps: list[int] = []
            self._callback = _stamp_callback(self._stamps, self._solver)
            nlp = self.transcription()
            opts = {**self._native, "iteration_callback": self._callback}
            with quiet_stdout():
                self._traced = ca.nlpsol(
                    self.info.name + "_traced",
                    self.PLUGIN,
                    {k: nlp[k] for k in ("x", "p", "f", "g")},
                    opts,
                )
        p = self.ocp.param(state, ref_window)
        w0 = self._zeros if warm is None else warm
        self._stamps.clear()
        x0 = self.start(w0, p)
        if x0 is None:
            return None
        stderr, sys.stderr = sys.stderr, SINK
        t0 = time.perf_counter_ns()
        try:
            self._traced(x0=x0, p=p, **self._bounds)
        except RuntimeError:
            pass  # the timed solve failed the same way (its step says so): the iterations before
        finally:
            _restore(stderr)
        return [(t - t0) * 1e-9 for t in self._stamps]

    def trace(self) -> list[dict[str, float]]:
        return self.trace_from(self.trace_snapshot())

    def trace_snapshot(self) -> dict[str, Any]:
        """The last solve's statistics as CasADi returned them (a new dictionary every solve), for
        :meth:`trace_from` after the loop."""
        if self._pending is not None:
            self._pending.settle()
        return self._stats

    def trace_from(self, stats: dict[str, Any]) -> list[dict[str, float]]:
        """:meth:`trace` of the solve whose ``stats`` these are."""
        it = stats.get("iterations")
        if not it or "obj" not in it:
            return []
        pr, du = it.get("inf_pr", []), it.get("inf_du", [])
        return [
            {
                "iteration": i,
                "cost": float(f),
                "measure": float(max(pr[i], du[i])) if i < len(pr) and i < len(du) else np.nan,
            }
            for i, f in enumerate(it["obj"])
        ]


class NlpsolResult(SolveResult):
    """A :class:`SolveResult` of an nlpsol solve whose status, iteration count and solver time
    come from CasADi's ``stats()`` when first read, after the harness's timer has stopped: the
    timed region holds the call and the input read out, as a controller's loop would, and no
    dictionary of statistics. A failed solve is never read as a success: ``success`` reads the
    return status like every other field. The backend reads the stats of a result nobody read
    before its next solve, so each result keeps its own solve's."""

    def __init__(self, u: np.ndarray, f: Any, backend: NlpsolBackend) -> None:
        self.u = u
        self._f = f
        self._backend = backend
        self._stats: dict[str, Any] | None = None

    def settle(self) -> None:
        """Read this solve's statistics now (the backend does before its next solve)."""
        if self._stats is None:
            self._stats = self._backend.read_stats()

    @property
    def stats(self) -> dict[str, Any]:
        self.settle()
        return self._stats  # type: ignore[return-value]

    @property
    def cost(self) -> float:
        return float(self._f)

    @property
    def reported(self) -> Status:
        return self._backend.status(self.stats)[0]

    @property
    def iterations(self) -> int:
        return self._backend.iterations_of(self.stats)

    @property
    def solver_time_s(self) -> float:
        return float(self.stats.get("t_wall_total", np.nan))

    @property
    def extras(self) -> dict[str, Any]:
        return {"native_status": self._backend.status(self.stats)[1]}


def _stamp_callback(stamps: list[int], solver: Any) -> Any:
    """An nlpsol ``iteration_callback`` that only records when each iteration ended."""
    import casadi as ca

    class _Stamp(ca.Callback):
        def __init__(self, stamps: list[int], solver: ca.Function) -> None:
            ca.Callback.__init__(self)
            self._stamps = stamps
            self._n_in = {n: solver.size_out(n) for n in solver.name_out()}
            self._names = list(solver.name_out())
            self.construct("stamp", {})

        def get_n_in(self) -> int:
            return len(self._names)

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return self._names[i]

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> ca.Sparsity:
            return ca.Sparsity.dense(*self._n_in[self._names[i]])

        def eval(self, arg: list) -> list:
            self._stamps.append(time.perf_counter_ns())
            return [0]

    return _Stamp(stamps, solver)
