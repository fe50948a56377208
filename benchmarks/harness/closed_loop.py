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

from benchmarks.harness.reference import References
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
from solvers.base import SolveResult
from solvers.model import NU, NX, plant_step
from solvers.problem import OCP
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


#: Solves of the trivial step behind one run's fixed per-call cost (their median).
CALL_COST_REPEATS = 51


def call_cost(solver: Any, ocp: OCP, repeats: int = CALL_COST_REPEATS) -> float:
    """The fixed cost of one call of ``solver``'s path, in seconds: the median time of a trivial
    step, timed as every closed-loop step is (the robot at rest on a reference at rest, from a zero
    warm start: the optimum is the start itself, ``J = 0``, so a solver returns after its first
    optimality test). What a step costs beyond this is the solver's work on that step."""
    state = np.zeros(NX)
    window = np.zeros((ocp.spec.Np + 1, NX))
    times = np.empty(repeats)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for i in range(repeats):
            start = time.perf_counter_ns()
            res = solver.solve(state, window, None)
            times[i] = (time.perf_counter_ns() - start) * 1e-9
            if not res.success:
                return math.nan  # never a fast figure from a failed solve
    except Exception:  # noqa: BLE001 -- a solver that fails here has no figure, the run stands
        return math.nan
    finally:
        if gc_was_enabled:
            gc.enable()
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
    reference: References | None,
    *,
    on_step: Any = None,
    traced: bool = False,
    call_cost_too: bool = True,
) -> RunOutput:
    """Run ``solver_name`` on scenario ``sc`` in closed loop.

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
    """
    options = sc.solver_options(solver_name)
    t0 = time.perf_counter()
    try:
        solver = make_solver(solver_name, ocp, options)
    except Exception as e:  # noqa: BLE001 -- a backend that cannot be built is a failed run
        return RunOutput(
            pd.DataFrame(columns=STEP_COLUMNS),
            pd.DataFrame(columns=ITERATION_COLUMNS),
            time.perf_counter() - t0,
            f"build failed: {type(e).__name__}: {e}".splitlines()[0],
            dict(options),
        )
    build_time_s = time.perf_counter() - t0

    try:  # a replay: the source's recorded states (made once, before any timed step of this run)
        rec = recording(sc) if sc.replay else None
    except Exception as e:  # noqa: BLE001 -- a source that cannot run fails this run, not the sweep
        return RunOutput(
            pd.DataFrame(columns=STEP_COLUMNS),
            pd.DataFrame(columns=ITERATION_COLUMNS),
            build_time_s,
            f"replay failed: {type(e).__name__}: {e}".splitlines()[0],
            dict(options),
        )
    n, Np, T = (rec.n_steps if rec else sc.n_steps), sc.spec.Np, sc.spec.T
    mode = "replay" if rec else "closed_loop"
    refs = sc.reference_trajectory(n + Np + 1)
    hard = sc.spec.constraints == "hard"
    q = np.array(sc.q0, dtype=float)
    # the same noise sequence for every solver of the scenario: drawn up front from its seed
    noise = np.random.default_rng(sc.seed).standard_normal((n, NX)) * np.asarray(sc.noise_std)
    gain = np.asarray(sc.actuator_gain)
    warm: np.ndarray | None = None
    done: list[tuple[Any, ...]] = []  # per step, what its rows are built from after the loop
    returned: list[np.ndarray] = []
    run_status = "done"
    gc_was_enabled = gc.isenabled()
    snapshot = getattr(solver, "trace_snapshot", None)
    try:
        for j in range(n):
            window = refs[j : j + Np + 1]
            if rec is not None:
                q, meas, warm = rec.states[j], rec.meas[j], rec.warm(ocp, j)
            else:
                meas = q + noise[j]
            gc.disable()
            start = time.perf_counter_ns()
            try:
                res = solver.solve(meas, window, warm)
            except Exception as e:  # noqa: BLE001 -- any backend failure is a failed step, not a crash
                stop = time.perf_counter_ns()
                res = SolveResult.error(ocp.spec.n_u, f"{type(e).__name__}: {e}")
            else:
                stop = time.perf_counter_ns()
            if gc_was_enabled:
                gc.enable()
            # ---- outside the timed region: only what the next step needs; rows after the loop,
            # so that as little as possible runs between two timed solves ----
            plan = res.u if res.success else (warm if warm is not None else np.zeros(ocp.spec.n_u))
            u_apply = plan[:NU]
            returned.append(res.u)
            trace = snapshot() if snapshot is not None else solver.trace()
            times = None
            if traced and hasattr(solver, "iteration_times"):
                times = solver.iteration_times(meas, window, warm, res.iterations)
            done.append((q, meas, u_apply, stop - start, res, trace, times))
            if on_step is not None:
                on_step()
            if rec is not None:
                continue
            warm = ocp.shift(plan)
            q = plant_step(q, gain * u_apply, T)
            if not np.all(np.isfinite(q)):
                run_status = f"aborted: the plant state became non-finite after step {j}"
                break
    finally:
        if gc_was_enabled:
            gc.enable()
    key = [sc.name, settings, solver_name]
    steps, trace_rows = _rows(done, refs, solver, snapshot is not None, sc, key, mode)
    measured = call_cost_too and run_status == "done" and not traced
    cost_s = call_cost(solver, ocp) if measured else math.nan
    windows = [refs[j : j + Np + 1] for j in range(len(returned))]
    ref_cost = None
    if rec is not None and reference is not None:
        ref_cost = reference_costs(sc, rec, ocp, windows, reference)[: len(returned)]
    _assess(steps, returned, windows, ocp, reference, hard, ref_cost)
    iters = pd.DataFrame(trace_rows, columns=ITERATION_COLUMNS)
    return RunOutput(
        steps,
        iters,
        build_time_s,
        run_status,
        dict(solver.options),
        solver.native_options,
        returned,
        cost_s,
    )


def _rows(
    done: list[tuple[Any, ...]],
    refs: np.ndarray,
    solver: Any,
    snapshots: bool,
    sc: Scenario,
    key: list[str],
    mode: str,
) -> tuple[pd.DataFrame, list[list[Any]]]:
    """The step table and the iteration rows of a finished loop, from what each step kept
    (``key``: scenario, settings, solver). The step table is built column by column."""
    trace_rows: list[list[Any]] = []
    kkts = np.empty(len(done))
    for j, (_q, _meas, _u, _ns, res, trace, times) in enumerate(done):
        it_rows = solver.trace_from(trace) if snapshots else trace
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
    reference: References | None,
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
