"""The closed-loop runner: one scenario, one solver, every step timed the same way.

Per step: the reference window is cut from the precomputed trajectory, the warm start is the
previous solution shifted by one stage (zeros at step 0), and then **only** ``solver.solve(...)`` runs
between two ``perf_counter_ns`` calls, with the garbage collector off. The per-iteration trace and
the plant step happen outside that region; the quality figures (the shared problem's cost and
gradient at the returned input, the tight reference) only after the loop, so that nothing
heavy runs between two timed steps.

A step whose solve raises or returns an unusable input is recorded as a failure (its time counts, its
status says why) and the plant gets the first input of the warm start, i.e. the previous plan
shifted (the usual fallback of a real controller). A run whose plant state becomes non-finite stops
there and is marked aborted; the steps before are kept.

A scenario with ``replay`` set runs the same loop over another solver's recorded states instead of
a plant (:mod:`benchmarks.harness.replay`); its rows say ``mode = replay``.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.harness.optimum import Optima
from benchmarks.harness.replay import recording, reference_costs
from benchmarks.store.schema import (
    INPUT_COLUMNS,
    ITERATION_COLUMNS,
    KEY_COLUMNS,
    MEAS_COLUMNS,
    REF_COLUMNS,
    STATE_COLUMNS,
    STEP_COLUMNS,
)
from scenarios import Scenario
from solvers.base import Solver, SolveResult
from solvers.problem.model import NU, NX, plant_step
from solvers.problem.ocp import OCP
from solvers.registry import make_solver

#: The smallest reference cost a suboptimality is divided by: suboptimality = (J - J_ref) /
#: max(J_ref, REF_COST_FLOOR), so that a step whose optimum costs nothing stays finite.
REF_COST_FLOOR = 1e-12


@dataclass
class RunOutput:
    """One (scenario, settings, solver) run."""

    steps: pd.DataFrame
    iterations: pd.DataFrame
    build_time_s: float
    run_status: str  # "done" or "aborted: <why>"
    options: dict[str, Any] = field(default_factory=dict)
    native_options: dict[str, Any] = field(default_factory=dict)
    returned: list[np.ndarray] = field(default_factory=list)  # each step's returned input
    call_cost_s: float = math.nan  # the fixed per-call cost: :func:`call_cost`
    #: each step's timed solves, ``steps x rounds`` in ns (the loop's, then each re-solve's)
    timings: np.ndarray | None = None
    resolve_max_du: float = math.nan  # the largest |re-solved input - loop's input|; NaN: none
    undisturbed: np.ndarray | None = None  # per step: one of its solves ran undisturbed


#: Solves of the trivial step behind one run's fixed per-call cost (their median).
CALL_COST_REPEATS = 51


def timed_solve(
    solver: Solver, state: np.ndarray, window: np.ndarray, warm: np.ndarray | None, n_u: int
) -> tuple[SolveResult, int]:
    """One timed solve: ``time.perf_counter_ns()`` around ``solver.solve(...)`` alone, the garbage
    collector off inside; a solve that raises is a failed result (:meth:`SolveResult.error`)
    with the time it took. Returns the result and the time in ns."""
    gc_was_enabled = gc.isenabled()
    gc.disable()
    start = time.perf_counter_ns()
    try:
        res = solver.solve(state, window, warm)
    except Exception as e:  # noqa: BLE001 -- any backend failure is a failed step, not a crash
        stop = time.perf_counter_ns()
        res = SolveResult.error(n_u, f"{type(e).__name__}: {e}")
    else:
        stop = time.perf_counter_ns()
    finally:
        if gc_was_enabled:
            gc.enable()
    return res, stop - start


def call_cost(solver: Solver, ocp: OCP, repeats: int = CALL_COST_REPEATS) -> float:
    """The fixed cost of one call of ``solver``'s path, in seconds: the median time of a trivial
    step, timed as every closed-loop step is (the robot at rest on a reference at rest, from a zero
    warm start: the optimum is the start itself, ``J = 0``, so a solver returns after its first
    optimality test). What a step costs beyond this is the solver's work on that step."""
    state = np.zeros(NX)
    window = np.zeros((ocp.spec.Np + 1, NX))
    times = np.empty(repeats)
    for i in range(repeats):
        res, ns = timed_solve(solver, state, window, None, ocp.spec.n_u)
        if not res.success:
            return math.nan  # never a fast figure from a failed solve
        times[i] = ns * 1e-9
    return float(np.median(times))


def violations(states: np.ndarray, u: np.ndarray, sc: Scenario) -> np.ndarray:
    """Per row: the largest breach of the eq. 13 limits by a state (a row of ``states``, ``n x 6``)
    and the input applied with it (the same row of ``u``), 0 when within."""
    lim = sc.spec.limits
    v = np.concatenate(
        [np.abs(states[:, 3:6]) - lim.state_bounds(), np.abs(u) - lim.input_bounds()], axis=1
    )
    return np.maximum(0.0, np.max(v, axis=1))


def run_closed_loop(
    sc: Scenario,
    solver_name: str,
    settings: str,
    ocp: OCP,
    reference: Optima | None,
    *,
    on_step: Any = None,
    traced: bool = False,
    call_cost_too: bool = True,
) -> RunOutput:
    """Run ``solver_name`` on scenario ``sc`` in closed loop, every step timed once inline.

    Args:
        sc: the scenario (overrides already applied).
        solver_name: a registered backend.
        settings: the readable key of the overrides, written into every row.
        ocp: the shared problem for ``sc.problem(solver_name)`` (built once, shared by all solvers
            that get the same problem).
        reference: the tight reference, or None to skip suboptimality.
        on_step: called with no argument after every step (a progress bar's update).
        traced: a ``--trace`` pass: after each (still timed, then discarded) solve, time every
            iteration of the same solve again (``solver.iteration_times``) into ``time_s``. The
            loop follows the same trajectory as an untraced one, since no result depends on it.
        call_cost_too: after the loop, measure the run's fixed per-call cost (:func:`call_cost`);
            off for a replay's source loop, whose figures nobody reads.

    A sweep times its runs with :class:`Loop` and :mod:`benchmarks.harness.timing` instead: the
    same loop, advanced a block at a time beside the other runs of its group, then re-solved.
    """
    loop = Loop(sc, solver_name, settings, ocp, on_step=on_step, traced=traced)
    loop.advance(loop.n)
    return loop.finish(reference, call_cost_too=call_cost_too)


class Loop:
    """One run's closed loop: built, advanced a block of steps at a time, its recorded steps
    re-solved and timed again, then assessed.

    Building the solver (timed apart, as build time) and, for a replay, recording the source's
    closed loop happen in the constructor, before any timed step. :meth:`advance` runs the next
    steps of the loop (each timed inline); :meth:`resolve` solves recorded steps again from the
    inputs they had (measured state, reference window, warm start), times each, and records how
    far the input it returns is from the loop's; :meth:`finish` builds the run's tables after
    the last timed solve.
    """

    def __init__(
        self,
        sc: Scenario,
        solver_name: str,
        settings: str,
        ocp: OCP,
        *,
        on_step: Any = None,
        traced: bool = False,
    ) -> None:
        self.sc, self.solver_name, self.settings, self.ocp = sc, solver_name, settings, ocp
        self.on_step, self.traced = on_step, traced
        self.options = sc.solver_options(solver_name)
        self.failure: str | None = None  # the run cannot step: why (its solver or source failed)
        self.solver: Any = None
        self.rec: Any = None
        self.n = 0
        self.done: list[tuple[Any, ...]] = []  # per step, what its rows are built from
        self.resolved: list[np.ndarray] = []  # per re-solve round: each step's time (ns; NaN: none)
        self.undisturbed: np.ndarray | None = None  # per step: a solve between calm probe readings
        self.resolve_max_du = 0.0  # the largest |re-solved input - loop's input| of any repeat
        t0 = time.perf_counter()
        try:
            self.solver = make_solver(solver_name, ocp, self.options)
        except Exception as e:  # noqa: BLE001 -- a backend that cannot be built is a failed run
            self.build_time_s = time.perf_counter() - t0
            self.failure = f"build failed: {type(e).__name__}: {e}".splitlines()[0]
            return
        self.build_time_s = time.perf_counter() - t0
        try:  # a replay: the source's recorded states (made once, before any timed step of this run)
            self.rec = recording(sc) if sc.replay else None
        except Exception as e:  # noqa: BLE001 -- a source that cannot run fails this run, not the sweep
            self.failure = f"replay failed: {type(e).__name__}: {e}".splitlines()[0]
            return
        self.n = self.rec.n_steps if self.rec else sc.n_steps
        self.Np = sc.spec.Np
        self.mode = "replay" if self.rec else "closed_loop"
        self.refs = sc.reference_trajectory(self.n + self.Np + 1)
        self.q = np.array(sc.q0, dtype=float)
        # the same noise sequence for every solver of the scenario: drawn up front from its seed
        self.noise = np.random.default_rng(sc.seed).standard_normal((self.n, NX)) * np.asarray(
            sc.noise_std
        )
        self.gain = np.asarray(sc.actuator_gain)
        self.warm: np.ndarray | None = None
        self.returned: list[np.ndarray] = []
        self.inputs: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
        self.run_status = "done"
        self.ended = False  # the plant state became non-finite: no further step

    @property
    def steps_done(self) -> int:
        return len(self.done)

    def advance(self, stop: int) -> None:
        """Run the loop's steps up to (not including) ``stop``, each timed inline."""
        if self.failure is not None:
            return
        sc, ocp, solver, rec = self.sc, self.ocp, self.solver, self.rec
        for j in range(self.steps_done, min(stop, self.n)):
            if self.ended:
                break
            window = self.refs[j : j + self.Np + 1]
            warm = self.warm
            if rec is not None:
                q, meas, warm = rec.states[j], rec.meas[j], rec.warm(ocp, j)
            else:
                q = self.q
                meas = q + self.noise[j]
            res, ns = timed_solve(solver, meas, window, warm, ocp.spec.n_u)
            # ---- outside the timed region: only what the next step needs; rows after the
            # loop, so that as little as possible runs between two timed solves ----
            ok = res.success
            plan = res.u if ok else (warm if warm is not None else np.zeros(ocp.spec.n_u))
            u_apply = plan[:NU]
            self.returned.append(res.u)
            self.inputs.append((meas, window, warm))
            trace = solver.trace_snapshot()
            times = None
            if self.traced:  # None: the backend has no per-iteration clock
                times = solver.iteration_times(meas, window, warm, res.iterations)
            self.done.append((q, meas, u_apply, ns, res, trace, times))
            if self.on_step is not None:
                self.on_step()
            if rec is not None:
                continue
            self.warm = ocp.shift(plan)
            self.q = plant_step(q, self.gain * u_apply, sc.spec.T)
            if not np.all(np.isfinite(self.q)):
                self.run_status = f"aborted: the plant state became non-finite after step {j}"
                self.ended = True

    def resolve(self, start: int, stop: int, times: np.ndarray) -> None:
        """Solve the loop's recorded steps ``start .. stop - 1`` again, each from the inputs it had
        in the loop, timed as the loop times a step, into ``times[j]`` (ns); the largest distance
        of a re-solved input from the loop's goes into :attr:`resolve_max_du`."""
        solver, n_u = self.solver, self.ocp.spec.n_u
        for j in range(start, min(stop, self.steps_done)):
            meas, window, warm = self.inputs[j]
            res, times[j] = timed_solve(solver, meas, window, warm, n_u)
            res.success  # noqa: B018 -- its status read now, outside the timer
            self.resolve_max_du = max(self.resolve_max_du, input_distance(res.u, self.returned[j]))
            if self.on_step is not None:
                self.on_step()

    def timings(self) -> np.ndarray:
        """Each step's timed solves (``steps x rounds``, ns): the loop's, then each re-solve's (NaN
        where a round did not solve that step again)."""
        first = np.array([d[3] for d in self.done], dtype=float)
        return np.column_stack([first, *(r[: self.steps_done] for r in self.resolved)])

    def finish(self, reference: Optima | None, *, call_cost_too: bool = True) -> RunOutput:
        """The run's tables, its per-call cost and its assessment, after its last timed solve.
        Each step's ``solve_time_s`` is the fastest of its timed solves
        (:mod:`benchmarks.harness.timing` says why)."""
        if self.failure is not None:
            return RunOutput(
                pd.DataFrame(columns=STEP_COLUMNS),
                pd.DataFrame(columns=ITERATION_COLUMNS),
                self.build_time_s,
                self.failure,
                dict(self.options),
            )
        sc, ocp, solver = self.sc, self.ocp, self.solver
        key = [sc.name, self.settings, self.solver_name]
        timings = self.timings()
        steps, trace_rows = _rows(self.done, self.refs, solver, sc, key, self.mode)
        if len(steps):
            steps["solve_time_s"] = np.fmin.reduce(timings, axis=1) * 1e-9
        measured = call_cost_too and self.run_status == "done" and not self.traced
        cost_s = call_cost(solver, ocp) if measured else math.nan
        returned = self.returned
        windows = [self.refs[j : j + self.Np + 1] for j in range(len(returned))]
        ref_cost = None
        if self.rec is not None and reference is not None:
            ref_cost = reference_costs(sc, self.rec, ocp, windows, reference)[: len(returned)]
        hard = sc.spec.constraints == "hard"
        _assess(steps, returned, windows, ocp, reference, hard, ref_cost)
        iters = pd.DataFrame(trace_rows, columns=ITERATION_COLUMNS)
        return RunOutput(
            steps,
            iters,
            self.build_time_s,
            self.run_status,
            dict(solver.options),
            solver.native_options,
            returned,
            cost_s,
            timings=timings,
            resolve_max_du=self.resolve_max_du if self.resolved else math.nan,
            undisturbed=self.undisturbed,
        )


def input_distance(a: np.ndarray, b: np.ndarray) -> float:
    """``max |a - b|`` of two returned inputs: 0 when equal (NaN where both are NaN), infinity
    when only one is finite there."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return math.inf
    both_nan = np.isnan(a) & np.isnan(b)
    d = np.where(both_nan, 0.0, np.abs(a - b))
    d = np.where(np.isnan(d), np.inf, d)
    return float(d.max()) if d.size else 0.0


def _rows(
    done: list[tuple[Any, ...]],
    refs: np.ndarray,
    solver: Solver,
    sc: Scenario,
    key: list[str],
    mode: str,
) -> tuple[pd.DataFrame, list[list[Any]]]:
    """The step table and the iteration rows of a finished loop, from what each step kept
    (``key``: scenario, settings, solver; each step's trace snapshot turned into rows by
    ``solver.trace_from``). The step table is built column by column."""
    trace_rows: list[list[Any]] = []
    kkts = np.empty(len(done))
    for j, (_q, _meas, _u, _ns, res, trace, times) in enumerate(done):
        it_rows = solver.trace_from(trace)
        if times is not None:
            if not it_rows:
                it_rows = [{"iteration": i} for i in range(len(times))]
            for r, ts in zip(it_rows, times):
                r["time_s"] = ts
        kkt = res.kkt
        if math.isnan(kkt) and it_rows:
            kkt = it_rows[-1].get("measure", np.nan)
        kkts[j] = kkt
        for r in it_rows:
            trace_rows.append(
                key
                + [
                    j,
                    r["iteration"],
                    r.get("cost", np.nan),
                    r.get("measure", np.nan),
                    r.get("delta_min", np.nan),
                    r.get("delta_max", np.nan),
                    r.get("backtrack", np.nan),
                    r.get("time_s", np.nan),
                ]
            )
    n = len(done)
    if not n:
        return pd.DataFrame(columns=STEP_COLUMNS), trace_rows
    q = np.array([d[0] for d in done], dtype=float)
    u = np.array([d[2] for d in done], dtype=float)
    results = [d[4] for d in done]
    steps = np.arange(n)
    columns: dict[str, Any] = dict(zip(KEY_COLUMNS, key, strict=True))
    columns["step"] = steps
    columns["t"] = steps * sc.spec.T
    for block, values in (
        (STATE_COLUMNS, q),
        (REF_COLUMNS, refs[:n]),
        (INPUT_COLUMNS, u),
        (MEAS_COLUMNS, np.array([d[1] for d in done], dtype=float)),
    ):
        columns.update(zip(block, values.T, strict=True))
    columns["solve_time_s"] = np.array([d[3] for d in done], dtype=np.int64) * 1e-9
    columns["solver_time_s"] = np.array([r.solver_time_s for r in results], dtype=float)
    columns["iterations"] = np.array([r.iterations for r in results], dtype=np.int64)
    for c in ("cost", "reference_cost", "suboptimality", "grad_inf"):
        columns[c] = np.full(n, np.nan)
    columns["kkt"] = kkts
    columns["violation"] = violations(q, u, sc)
    columns["success"] = np.array([r.success for r in results], dtype=bool)
    columns["converged"] = np.array([r.converged for r in results], dtype=bool)
    columns["status"] = [r.status.value for r in results]
    columns["mode"] = mode
    return pd.DataFrame(columns, index=pd.RangeIndex(n))[STEP_COLUMNS], trace_rows


def _assess(
    steps: pd.DataFrame,
    returned: list[np.ndarray],
    windows: list[np.ndarray],
    ocp: OCP,
    reference: Optima | None,
    hard: bool,
    ref_cost: np.ndarray | None = None,
) -> None:
    """Cost, gradient and suboptimality of every step's returned input, after the loop.

    Done once the timed loop is over, so that neither the reference solves nor the shared problem's
    evaluations run between two timed steps (they would evict the solver's data from the caches
    and bill it to the next step). ``ref_cost``: the reference costs already known (a replay's,
    solved once for every solver).
    """
    states = steps[list(MEAS_COLUMNS)].to_numpy(float)  # the states the solver solved from
    cost = np.full(len(steps), np.nan)
    grad_inf = np.full(len(steps), np.nan)
    finite = [j for j, u in enumerate(returned) if np.all(np.isfinite(u))]
    if finite:  # one mapped call of the shared function (the same arithmetic as one call a step)
        batch = ocp.cost_grad.map(len(finite))
        J, g = batch(
            np.column_stack([returned[j] for j in finite]),
            np.column_stack([ocp.param(states[j], windows[j]) for j in finite]),
        )
        cost[finite] = np.asarray(J, float).ravel()
        if not hard:
            grad_inf[finite] = np.max(np.abs(np.asarray(g, float)), axis=0)
    if ref_cost is None:
        ref_cost = (
            reference.costs(states, windows, returned)
            if reference is not None
            else np.full(len(steps), np.nan)
        )
    ok = steps["success"].to_numpy(bool)
    steps["cost"] = cost
    steps["grad_inf"] = grad_inf
    steps["reference_cost"] = ref_cost
    steps["suboptimality"] = np.where(
        ok, (cost - ref_cost) / np.maximum(ref_cost, REF_COST_FLOOR), np.nan
    )


def merge_trace(timed: pd.DataFrame, traced: pd.DataFrame) -> pd.DataFrame:
    """The timed run's iteration rows with ``time_s`` from a traced pass over the same loop.

    Rows the timed run lacks (a backend without a native trace) come from the traced pass.
    """
    key = ["step", "iteration"]
    t = traced[key + ["time_s"]]
    if timed.empty:
        return traced[ITERATION_COLUMNS]
    out = timed.drop(columns="time_s").merge(t, on=key, how="left")
    return out[ITERATION_COLUMNS]
