"""A finished closed loop's tables: the step table, its iteration rows and each step's assessment.

Built after the loop's last timed solve from what each step kept (:class:`~benchmarks.harness.
closed_loop.Loop`), so that nothing heavy runs between two timed steps: the rows column by column,
then the quality figures (the shared problem's cost and gradient at each returned input, one mapped
call; the tight reference's cost) and the suboptimality.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from benchmarks.store.schema import (
    ITERATION_COLUMNS,
    KEY_COLUMNS,
    VIOLATION_PREFIX,
    step_columns,
)

if TYPE_CHECKING:
    from benchmarks.harness.optimum import Optima
    from scenarios import Scenario
    from solvers.base import Solver
    from solvers.problem.ocp import OCP

#: The smallest reference cost a suboptimality is divided by: suboptimality = (J - J_ref) /
#: max(J_ref, REF_COST_FLOOR), so that a step whose optimum costs nothing stays finite.
REF_COST_FLOOR = 1e-12


def violations(states: np.ndarray, u: np.ndarray, sc: Scenario) -> dict[str, np.ndarray]:
    """Per group of the model's limits (eq. 13 for the robot: ``vmax`` .. ``anmax``) and per row:
    the largest breach of a limit of the group by a state (a row of ``states``, ``n x nx``) and the
    input applied with it (the same row of ``u``), in the group's unit, 0 when within."""
    return sc.spec.system.breaches(states, u)


#: A limit is active at a plan when its value is within this of its bound (relative to the bound
#: above 1), or beyond it.
ACTIVE_TOL = 1e-6


def active_limits(ocp: OCP, w: np.ndarray, state: np.ndarray) -> frozenset[tuple[int, str]]:
    """The limits active at the plan ``w`` from ``state``: ``(stage, name)`` of every free input's
    box limit, and every predicted state's box limit and path constraint at stages ``1..Np``,
    at or beyond its bound (:data:`ACTIVE_TOL`). The names are ``<signal>_lo``/``_hi`` and the path
    constraints' own."""
    b, info = ocp.bounds, ocp.model.info
    out = set()

    def mark(k: int, names: tuple[str, ...], v: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        for i in np.flatnonzero(np.isfinite(hi)):
            if v[i] >= hi[i] - ACTIVE_TOL * max(1.0, abs(hi[i])):
                out.add((k, names[i] + "_hi"))
        for i in np.flatnonzero(np.isfinite(lo)):
            if v[i] <= lo[i] + ACTIVE_TOL * max(1.0, abs(lo[i])):
                out.add((k, names[i] + "_lo"))

    free = np.asarray(w, float).reshape(ocp.spec.Nc, ocp.nu)
    for k, u in enumerate(free):
        mark(k, info.input_names, u, b.u_lo, b.u_hi)
    x = ocp.predict(w, state)
    inputs = ocp.expand(w)
    path = tuple(p.name for p in info.path)
    for k in range(1, ocp.spec.Np + 1):
        mark(k, info.state_names, x[k], b.x_lo, b.x_hi)
        if path:
            h = np.asarray(ocp.model.path(x[k], inputs[min(k, ocp.spec.Np - 1)]), float)
            for i in np.flatnonzero(h >= -ACTIVE_TOL):
                out.add((k, path[i]))
    return frozenset(out)


def active_changes(sets: list[frozenset[tuple[int, str]] | None], Np: int) -> np.ndarray:
    """Per step: whether its plan's active limits differ from the previous step's shifted one
    stage (the previous plan's stage ``k + 1`` is this plan's stage ``k``), over the stages both
    plans cover (``0 .. Np - 1``); False at the first step and next to a step without a plan."""
    out = np.zeros(len(sets), bool)
    for j in range(1, len(sets)):
        prev, now = sets[j - 1], sets[j]
        if prev is None or now is None:
            continue
        shifted = {(k - 1, n) for k, n in prev if k >= 1}
        out[j] = {a for a in now if a[0] < Np} != shifted
    return out


def model_step_columns(sc: Scenario) -> list[str]:
    """The step table's columns for ``sc``'s model."""
    return step_columns(sc.model.state_names, sc.model.input_names, _groups(sc))


def _groups(sc: Scenario) -> list[str]:
    """The groups of ``sc``'s model's limits."""
    return list(sc.spec.system.limit_groups())


def step_rows(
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
    info = sc.model
    states, inputs = info.state_names, info.input_names
    n = len(done)
    cols = model_step_columns(sc)
    if not n:
        return pd.DataFrame(columns=cols), trace_rows
    q = np.array([d[0] for d in done], dtype=float)
    u = np.array([d[2] for d in done], dtype=float)
    results = [d[4] for d in done]
    steps = np.arange(n)
    columns: dict[str, Any] = dict(zip(KEY_COLUMNS, key, strict=True))
    columns["step"] = steps
    columns["t"] = steps * sc.spec.T
    for block, values in (
        (states, q),
        ([c + "_ref" for c in states], refs[:n]),
        (inputs, u),
        ([c + "_meas" for c in states], np.array([d[1] for d in done], dtype=float)),
    ):
        columns.update(zip(block, values.T, strict=True))
    columns["solve_time_s"] = np.array([d[3] for d in done], dtype=np.int64) * 1e-9
    columns["solver_time_s"] = np.array([r.solver_time_s for r in results], dtype=float)
    columns["iterations"] = np.array([r.iterations for r in results], dtype=np.int64)
    for c in ("cost", "reference_cost", "suboptimality", "grad_inf"):
        columns[c] = np.full(n, np.nan)
    columns["kkt"] = kkts
    breaches = violations(q, u, sc)
    columns["violation"] = (
        np.max(np.array(list(breaches.values())), axis=0) if breaches else np.zeros(n)
    )
    columns.update({VIOLATION_PREFIX + g: v for g, v in breaches.items()})
    columns["active"] = np.zeros(n, dtype=np.int64)  # set by assess, after the loop
    columns["active_changed"] = np.zeros(n, dtype=bool)
    columns["success"] = np.array([r.success for r in results], dtype=bool)
    columns["converged"] = np.array([r.converged for r in results], dtype=bool)
    columns["status"] = [r.status.value for r in results]
    columns["mode"] = mode
    return pd.DataFrame(columns, index=pd.RangeIndex(n))[cols], trace_rows


def assess(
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
    meas = [c + "_meas" for c in ocp.model.info.state_names]
    states = steps[meas].to_numpy(float)  # the states the solver solved from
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
    usable = set(finite)
    sets = [
        active_limits(ocp, u, states[j]) if j in usable else None for j, u in enumerate(returned)
    ]
    steps["active"] = [len(a) if a is not None else 0 for a in sets]
    steps["active_changed"] = active_changes(sets, ocp.spec.Np)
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
