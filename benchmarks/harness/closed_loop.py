"""The closed-loop runner: one scenario, one solver, every step timed the same way.

Per step: the reference window is cut from the precomputed trajectory, the warm start is the
previous solution shifted by one stage (zeros at step 0), and then **only** ``solver.solve(...)`` runs
between two ``perf_counter_ns`` calls, with the garbage collector off. The per-iteration trace and
the plant step happen outside that region; the quality figures (the shared problem's cost and
gradient at the returned input, the tight reference) only after the loop, so that nothing
heavy runs between two timed steps.

A step whose solve raises or returns an unusable input is recorded as a failure (its time counts, its
status says why) and the plant gets the first input of the warm start, i.e. the previous plan
shifted (the usual fallback of a real controller). The plant is the scenario's
(:mod:`benchmarks.harness.plant`: the controller's model unless its plant keys say otherwise), the
step table's inputs those that reached it. A run whose plant state becomes non-finite stops
there and is marked aborted; the steps before are kept. A closed loop whose plant state is further
from the reference than the scenario's ``lost_track`` bound in some state stops after solving that
step (its last row) and is marked ``lost_track``: a controller that lost the track is a failed run,
and the steps after would only measure how it diverges.

A scenario with ``replay`` set runs the same loop over another solver's recorded states instead of
a plant (:mod:`benchmarks.harness.replay`; the recordings are kept by whoever runs the loops and
handed to each :class:`Loop`); its rows say ``mode = replay``. The run's tables are built after the
loop by :mod:`benchmarks.harness.step_table`.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.harness import interrupts
from benchmarks.harness.optimum import Optima
from benchmarks.harness.plant import Plant
from benchmarks.harness.replay import Recording, Replays
from benchmarks.harness.step_table import assess, model_step_columns, step_rows
from benchmarks.store.schema import ITERATION_COLUMNS, LOST_TRACK, RUN_DONE
from scenarios import Scenario
from solvers.base import Solver, SolveResult
from solvers.problem.ocp import OCP
from solvers.registry import make_solver


@dataclass
class RunOutput:
    """One (scenario, settings, solver) run."""

    steps: pd.DataFrame
    iterations: pd.DataFrame
    build_time_s: float
    run_status: str  # "done", "lost_track" or "aborted: <why>"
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
    interrupts.check()  # a Ctrl-C the backend's library turned into a failed solve
    return res, stop - start


def call_cost(solver: Solver, ocp: OCP, repeats: int = CALL_COST_REPEATS) -> float:
    """The fixed cost of one call of ``solver``'s path, in seconds: the median time of a trivial
    step, timed as every closed-loop step is (the model at an equilibrium, :meth:`~solvers.problem.
    model.Model.rest`, tracking it, warm-started with its input: the robot at rest from zeros; the
    optimum is the start itself, so a solver returns after its first optimality test). What a
    step costs beyond this is the solver's work on that step."""
    state, u = ocp.model.rest()
    window = np.tile(state, (ocp.spec.Np + 1, 1))
    warm = np.tile(u, ocp.spec.Nc) if np.any(u != 0) else None
    times = np.empty(repeats)
    for i in range(repeats):
        res, ns = timed_solve(solver, state, window, warm, ocp.spec.n_u)
        if not res.success:
            return math.nan  # never a fast figure from a failed solve
        times[i] = ns * 1e-9
    return float(np.median(times))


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
    replays: Replays | None = None,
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
        replays: the recordings a replay draws on (None: a new store, :func:`new_replays`).

    A sweep times its runs with :class:`Loop` and :mod:`benchmarks.harness.timing` instead: the
    same loop, advanced a block at a time beside the other runs of its group, then re-solved.
    """
    loop = Loop(sc, solver_name, settings, ocp, on_step=on_step, traced=traced, replays=replays)
    loop.advance(loop.n)
    return loop.finish(reference, call_cost_too=call_cost_too)


def source_loop(sc: Scenario, solver_name: str, ocp: OCP) -> RunOutput:
    """The closed loop a replay records (:class:`~benchmarks.harness.replay.Replays`): ``sc`` (a
    closed loop, its solvers at their defaults) run by ``solver_name``, without reference or
    per-call cost."""
    return run_closed_loop(sc, solver_name, "source", ocp, None, call_cost_too=False)


def new_replays() -> Replays:
    """An empty store of recordings whose sources run through :func:`source_loop`."""
    return Replays(source_loop)


class Loop:
    """One run's closed loop: built, advanced a block of steps at a time, its recorded steps
    re-solved and timed again, then assessed.

    Building the solver (timed apart, as build time) and, for a replay, recording the source's
    closed loop (or finding it in ``replays``) happen in the constructor, before any timed step.
    :meth:`advance` runs the next steps of the loop (each timed inline); :meth:`resolve` solves
    recorded steps again from the inputs they had (measured state, reference window, warm start),
    times each, and records how far the input it returns is from the loop's; :meth:`finish` builds
    the run's tables after the last timed solve.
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
        replays: Replays | None = None,
    ) -> None:
        self.sc, self.solver_name, self.settings, self.ocp = sc, solver_name, settings, ocp
        self.on_step, self.traced = on_step, traced
        self.replays = replays if replays is not None else new_replays()
        self.options = sc.solver_options(solver_name)
        self.failure: str | None = None  # the run cannot step: why (its solver or source failed)
        self.solver: Any = None  # a Solver once built
        self.rec: Recording | None = None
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
            self.rec = self.replays.recording(sc) if sc.replay else None
        except Exception as e:  # noqa: BLE001 -- a source that cannot run fails this run, not the sweep
            self.failure = f"replay failed: {type(e).__name__}: {e}".splitlines()[0]
            return
        self.n = self.rec.n_steps if self.rec else sc.n_steps
        self.Np = sc.spec.Np
        self.mode = "replay" if self.rec else "closed_loop"
        self.refs = sc.reference_trajectory(self.n + self.Np + 1)
        self.q = np.array(sc.q0, dtype=float)
        # the same plant and draws for every solver of the scenario: made up front from its seed
        self.plant = Plant(sc, self.n)
        self.warm: np.ndarray | None = None
        self.returned: list[np.ndarray] = []
        self.inputs: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
        self.run_status = RUN_DONE
        self.ended = False  # the plant state became non-finite or lost the track: no further step
        self.bounds = sc.track_bounds()  # on |state - reference| (inf: none)

    @property
    def steps_done(self) -> int:
        return len(self.done)

    def advance(self, stop: int) -> None:
        """Run the loop's steps up to (not including) ``stop``, each timed inline."""
        if self.failure is not None:
            return
        ocp, solver, rec = self.ocp, self.solver, self.rec
        for j in range(self.steps_done, min(stop, self.n)):
            if self.ended:
                break
            window = self.refs[j : j + self.Np + 1]
            warm = self.warm
            if rec is not None:
                q, meas, warm = rec.states[j], rec.meas[j], rec.warm(ocp, j)
            else:
                q = self.q
                meas = self.plant.measure(j, q)
            res, ns = timed_solve(solver, meas, window, warm, ocp.spec.n_u)
            # ---- outside the timed region: only what the next step needs; rows after the
            # loop, so that as little as possible runs between two timed solves ----
            ok = res.success
            plan = res.u if ok else (warm if warm is not None else np.zeros(ocp.spec.n_u))
            u_apply = plan[: ocp.nu] if rec is not None else self.plant.actuate(plan[: ocp.nu])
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
            if np.any(np.abs(q - window[0]) > self.bounds):
                self.run_status = LOST_TRACK
                self.ended = True
                break
            self.warm = ocp.shift(plan)
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow ends the run below
                self.q = self.plant.step(j, q, u_apply)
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
                pd.DataFrame(columns=model_step_columns(self.sc)),
                pd.DataFrame(columns=ITERATION_COLUMNS),
                self.build_time_s,
                self.failure,
                dict(self.options),
            )
        sc, ocp, solver = self.sc, self.ocp, self.solver
        key = [sc.name, self.settings, self.solver_name]
        timings = self.timings()
        steps, trace_rows = step_rows(self.done, self.refs, solver, sc, key, self.mode)
        if len(steps):
            steps["solve_time_s"] = np.fmin.reduce(timings, axis=1) * 1e-9
        measured = call_cost_too and self.run_status == RUN_DONE and not self.traced
        cost_s = call_cost(solver, ocp) if measured else math.nan
        returned = self.returned
        windows = [self.refs[j : j + self.Np + 1] for j in range(len(returned))]
        ref_cost = None
        if self.rec is not None and reference is not None:
            costs = self.replays.reference_costs(sc, self.rec, ocp, windows, reference)
            ref_cost = costs[: len(returned)]
        hard = ocp.spec.constraints == "hard"
        assess(steps, returned, windows, ocp, reference, hard, ref_cost)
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
