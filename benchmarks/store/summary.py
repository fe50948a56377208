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
    CATEGORY_COLUMNS,
    KEY_COLUMNS,
    MAX_VIOLATION_PREFIX,
    RMS_PREFIX,
    SETTLED_PREFIX,
    STEP_CATEGORIES,
    SUMMARY_COLUMNS,
    TIMING_COLUMNS,
    TRACKED,
    VIOLATION_PREFIX,
    summary_columns,
)
from solvers.errors import ResultsError

SHGEOM_SHIFT_S = 1e-6  # shift of the shifted geometric mean of step times (1 microsecond)
RATIO_BASE = "rcprop"  # ratios are each solver's time over this solver's, within one run


def _rms(a: pd.Series, b: pd.Series) -> float:
    """The RMS of ``a - b`` (NaN for no rows): inf (or NaN) without numpy's warning where a run's
    state diverged."""
    if not len(a):
        return math.nan
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.sqrt(np.mean((a.to_numpy(float) - b.to_numpy(float)) ** 2)))


def limits_of(columns: Iterable[str]) -> list[str]:
    """The groups of limits of a step table's columns (``violation_<group>``), in order."""
    return [c[len(VIOLATION_PREFIX) :] for c in columns if c.startswith(VIOLATION_PREFIX)]


def categories(d: pd.DataFrame, key: RunKey) -> dict[str, int]:
    """The count of each category of :data:`~benchmarks.store.schema.STEP_CATEGORIES` among the
    steps ``d``, by summary column.

    Raises:
        ResultsError: a step in no category (a status the categories do not name), or a failed
            step that is a success or the other way round: a bug of the harness or an edited file.
    """
    status = d["status"].astype(str)
    counts = {
        CATEGORY_COLUMNS[c]: int(status.isin(statuses).sum())
        for c, statuses in STEP_CATEGORIES.items()
    }
    named = {s for statuses in STEP_CATEGORIES.values() for s in statuses}
    if sum(counts.values()) != len(d):
        odd = sorted(set(status) - named)
        raise ResultsError(
            f"run {'/'.join(key)}: {len(d) - sum(counts.values())} of its {len(d)} steps are in "
            f"no category (status {', '.join(odd)}; the categories: schema.STEP_CATEGORIES)"
        )
    unusable = int((~d["success"].astype(bool)).sum())
    if unusable != counts[CATEGORY_COLUMNS["failed"]]:
        raise ResultsError(
            f"run {'/'.join(key)}: {unusable} steps without a usable input, but "
            f"{counts[CATEGORY_COLUMNS['failed']]} of a failed status"
        )
    return counts


def summarize_run(
    d: pd.DataFrame,
    key: RunKey,
    build_time_s: float,
    run_status: str,
    call_cost_s: float = math.nan,
    timing: dict[str, Any] | None = None,
    tracked: Sequence[str] = TRACKED,
    settle_s: float = 0.0,
) -> dict[str, Any]:
    """The summary row of one run's steps (ratios are added across runs by :func:`add_ratios`).

    ``rms_<s>`` (eq. 22) and ``rms_settled_<s>`` (from ``settle_s`` seconds on) for each of
    ``tracked``, the states of its model whose tracking the row reports; ``max_violation_<g>`` for
    each group of limits of the step table (its ``violation_<g>`` columns).

    Every step is counted in exactly one category (:func:`categories`, which raises otherwise).
    Failed steps count in every time statistic and in ``failures``; ``subopt_*`` are over the
    successful steps. ``timing``: the measurement's figures of the run
    (:data:`~benchmarks.store.schema.TIMING_COLUMNS`, from its mark), NaN where not given.
    """
    limits = limits_of(d.columns)
    row: dict[str, Any] = dict.fromkeys(summary_columns(tracked, limits), math.nan)
    row.update(key.as_dict())
    row.update(
        build_time_s=float(build_time_s), call_cost_s=float(call_cost_s), run_status=run_status
    )
    given = {k: v for k, v in (timing or {}).items() if k in TIMING_COLUMNS or k == "time_cold_s"}
    counts = categories(d, key)
    if d.empty:  # a run that never stepped (its solver could not be built)
        row.update(steps=0, **counts)
        return row | given
    t = d["solve_time_s"].to_numpy(float)
    ok = d["success"].astype(bool).to_numpy()
    sub = d.loc[ok, "suboptimality"].to_numpy(float)
    sub = sub[np.isfinite(sub)]
    own = d["solver_time_s"].to_numpy(float)
    own = own[np.isfinite(own)]  # the steps the solver's own clock timed (a raised one has none)
    settled = d["t"].to_numpy(float) >= settle_s
    row.update(
        {
            "steps": len(d),
            **counts,
            "time_mean_s": float(t.mean()),
            "time_median_s": float(np.median(t)),
            "time_p95_s": float(np.percentile(t, 95)),
            "time_max_s": float(t.max()),
            "time_cold_s": float(t[0]),
            "time_shgeom_s": float(np.exp(np.mean(np.log(t + SHGEOM_SHIFT_S))) - SHGEOM_SHIFT_S),
            "solver_time_median_s": float(np.median(own)) if len(own) else math.nan,
            "iterations_mean": float(d["iterations"].mean()),
            **{RMS_PREFIX + s: _rms(d[s], d[f"{s}_ref"]) for s in tracked},
            **{
                SETTLED_PREFIX + s: _rms(d.loc[settled, s], d.loc[settled, f"{s}_ref"])
                for s in tracked
            },
            "subopt_median": float(np.median(sub)) if len(sub) else math.nan,
            "subopt_max": float(np.max(sub)) if len(sub) else math.nan,
            "max_violation": float(d["violation"].max()),
            **{
                MAX_VIOLATION_PREFIX + g: float(d[VIOLATION_PREFIX + g].max()) for g in limits
            },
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
    return table[summary_columns(tracked_in(table.columns), limits_in(table.columns))]


def tracked_in(columns: Iterable[str]) -> list[str]:
    """The tracked states of a summary's columns (``rms_<s>``), in order."""
    return [
        c[len(RMS_PREFIX) :]
        for c in columns
        if c.startswith(RMS_PREFIX) and not c.startswith(SETTLED_PREFIX)
    ]


def limits_in(columns: Iterable[str]) -> list[str]:
    """The groups of limits of a summary's columns (``max_violation_<g>``), in order."""
    return [c[len(MAX_VIOLATION_PREFIX) :] for c in columns if c.startswith(MAX_VIOLATION_PREFIX)]
