"""Summaries: one row per (scenario, settings, solver) from its steps, and ratios across runs."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from operator import itemgetter
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store.keys import DEFAULT_SETTINGS, RunKey, SweepPoint
from benchmarks.store.schema import (
    KEY_COLUMNS,
    SUMMARY_COLUMNS,
    TIMING_COLUMNS,
    TRACKED,
    summary_columns,
)

SHGEOM_SHIFT_S = 1e-6  # shift of the shifted geometric mean of step times (1 microsecond)
RATIO_BASE = "rcprop"  # ratios are each solver's time over this solver's, within one run


def _rms(a: pd.Series, b: pd.Series) -> float:
    """The RMS of ``a - b``: inf (or NaN) without numpy's warning where a run's state diverged."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.sqrt(np.mean((a.to_numpy(float) - b.to_numpy(float)) ** 2)))


def summarize_run(
    d: pd.DataFrame,
    key: RunKey,
    build_time_s: float,
    run_status: str,
    call_cost_s: float = math.nan,
    timing: dict[str, Any] | None = None,
    tracked: Sequence[str] = TRACKED,
) -> dict[str, Any]:
    """The summary row of one run's steps (ratios are added across runs by :func:`add_ratios`).

    ``rms_<s>`` for each of ``tracked``, the states of its model whose tracking the row reports.

    Failed steps count in every time statistic and in ``failures``; ``subopt_*`` are over the
    successful steps. ``timing``: the measurement's figures of the run
    (:data:`~benchmarks.store.schema.TIMING_COLUMNS`, from its mark), NaN where not given.
    """
    row: dict[str, Any] = dict.fromkeys(summary_columns(tracked), math.nan)
    row.update(key.as_dict())
    row.update(
        build_time_s=float(build_time_s), call_cost_s=float(call_cost_s), run_status=run_status
    )
    given = {k: v for k, v in (timing or {}).items() if k in TIMING_COLUMNS or k == "time_cold_s"}
    if d.empty:  # a run that never stepped (its solver could not be built)
        row.update(steps=0, failures=0, converged_steps=0, budget_exhausted_steps=0)
        return row | given
    t = d["solve_time_s"].to_numpy(float)
    ok = d["success"].astype(bool).to_numpy()
    sub = d.loc[ok, "suboptimality"].to_numpy(float)
    sub = sub[np.isfinite(sub)]
    own = d["solver_time_s"].to_numpy(float)
    own = own[np.isfinite(own)]  # the steps the solver's own clock timed (a raised one has none)
    row.update(
        {
            "steps": len(d),
            "failures": int((~ok).sum()),
            "converged_steps": int(d["converged"].astype(bool).sum()),
            "budget_exhausted_steps": int((d["status"] == "budget_exhausted").sum()),
            "time_mean_s": float(t.mean()),
            "time_median_s": float(np.median(t)),
            "time_p95_s": float(np.percentile(t, 95)),
            "time_max_s": float(t.max()),
            "time_cold_s": float(t[0]),
            "time_shgeom_s": float(np.exp(np.mean(np.log(t + SHGEOM_SHIFT_S))) - SHGEOM_SHIFT_S),
            "solver_time_median_s": float(np.median(own)) if len(own) else math.nan,
            "iterations_mean": float(d["iterations"].mean()),
            **{f"rms_{s}": _rms(d[s], d[f"{s}_ref"]) for s in tracked},
            "subopt_median": float(np.median(sub)) if len(sub) else math.nan,
            "subopt_max": float(np.max(sub)) if len(sub) else math.nan,
            "max_violation": float(d["violation"].max()),
            "active_changes": int(d["active_changed"].astype(bool).sum()),
        }
    )
    row.update(given)  # the measurement's own figures; time_cold_s: the loop's first, cold solve
    return row


def add_ratios(
    rows: Iterable[dict[str, Any]], points: Mapping[str, SweepPoint] | None = None
) -> pd.DataFrame:
    """The summary table: ``ratio_*`` = time over RCPROP's of the same scenario and settings (its
    base run, without the solver's own options: :meth:`~benchmarks.store.keys.SweepPoint.base`).

    ``points``: the sweep point of every settings label of ``rows`` but ``default`` (the point
    without overrides). Built row by row and made a table once (a writer adds one row at a time: a
    table's index machinery for one or two rows took ten times as long).

    Raises:
        KeyError: a settings label of ``rows`` that ``points`` lacks.
    """
    out = [dict(r) for r in rows]
    if not out:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    points = {DEFAULT_SETTINGS: SweepPoint(), **(points or {})}
    # each run over RCPROP at the scenario's own RCPROP options in the same scenario and settings
    # (a sweep of one solver's options varies that solver alone: its base run has none of them)
    bases = {(r["scenario"], r["settings"]): r for r in out if r["solver"] == RATIO_BASE}
    base = [bases.get((r["scenario"], points[r["settings"]].base().label)) for r in out]

    def column(rs: list[dict[str, Any] | None], value: Callable[[dict[str, Any]], float]):
        return np.array([value(r) if r is not None else math.nan for r in rs], dtype=float)

    def own(r: dict[str, Any]) -> float:  # a backend without its own clock: the harness's
        t = r["solver_time_median_s"]
        return r["time_median_s"] if t is None or pd.isna(t) else t

    ratios = {}
    for stat, col in (("mean", "ratio_mean"), ("median", "ratio_median"), ("max", "ratio_max")):
        time_of = itemgetter(f"time_{stat}_s")
        ratios[col] = column(out, time_of) / column(base, time_of)
    ratios["ratio_solver_median"] = column(out, own) / column(base, own)  # on the solvers' clocks
    table = pd.DataFrame(out)
    for col, values in ratios.items():
        table[col] = values
    for c in KEY_COLUMNS:
        table[c] = table[c].astype(str)
    return table[summary_columns(tracked_in(table.columns))]


def tracked_in(columns: Iterable[str]) -> list[str]:
    """The tracked states of a summary's columns (``rms_<s>``), in order."""
    return [c[4:] for c in columns if c.startswith("rms_")]
