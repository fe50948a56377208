"""The work-precision tables: one row per solver setup of a study, from its steps.

:func:`work_precision` gives per setup of the replayed steps the median and p95 time per step
against the median and p95 suboptimality, and the failure rate; :func:`closed_loop_points` per
setup of the closed-loop steps the RMS position tracking against the median time, with how its
run ended and its largest breach of each group of limits. Where
summary.csv has a run's median time and its interval (the repeated timing), they are taken from
there (:data:`SUMMARY_TIMES`), else from the steps.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.model import as_number
from benchmarks.report.names import solver_order
from benchmarks.report.precision.steps import (
    CLOSED_LOOP,
    REF_SUFFIX,
    REPLAY,
    SETUP_KEY,
    STUDY_KEY,
    quantile,
    state_columns,
    step_subopt,
)
from benchmarks.store.schema import MAX_VIOLATION_PREFIX, RUN_DONE


def _value_order(values: pd.Series) -> list[Any]:
    """Sort keys for knob values: numbers by size, before any text."""
    return [(0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v)) for v in values]


def _ordered(table: pd.DataFrame) -> pd.DataFrame:
    """Rows in report order: study, solver (report order), default setup first, then the rungs."""
    if table.empty:
        return table
    order = solver_order(set(table["solver"]))
    t = table.assign(
        _s=[order.index(s) for s in table["solver"]],
        _v=_value_order(table["value"].map(as_number)),
    )
    t = t.sort_values([*STUDY_KEY, "_s", "family", "_v"], key=None)
    return t.drop(columns=["_s", "_v"]).reset_index(drop=True)


#: The per-run figures taken from summary.csv where it has them: the median time and its interval,
#: and the paired ratio to the base run with its interval.
SUMMARY_TIMES = [
    "time_median_s",
    "time_median_lo_s",
    "time_median_hi_s",
    "ratio_median",
    "ratio_median_lo",
    "ratio_median_hi",
]


def _summary_times(summary: pd.DataFrame | None) -> dict[tuple[str, str, str], dict[str, float]]:
    """(scenario, settings, solver) -> the :data:`SUMMARY_TIMES` of that run (NaN where summary.csv
    has no such column or no value)."""
    if summary is None or summary.empty:
        return {}
    cols = {
        c: summary[c] if c in summary else pd.Series(math.nan, index=summary.index)
        for c in SUMMARY_TIMES
    }
    keys = zip(summary["scenario"], summary["settings"], summary["solver"], strict=True)
    out = {}
    for i, key in zip(summary.index, keys, strict=True):
        out[tuple(map(str, key))] = {c: finite(cols[c].loc[i]) for c in SUMMARY_TIMES}
    return out


def finite(value: Any) -> float:
    """``value`` as a float; NaN unless it is a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def _outcomes(summary: pd.DataFrame | None) -> dict[tuple[str, str, str], dict[str, Any]]:
    """(scenario, settings, solver) -> the run's ``run_status`` and its ``max_violation_<group>``
    columns (summary.csv's)."""
    if summary is None or summary.empty:
        return {}
    cols = ["run_status", *(c for c in summary.columns if c.startswith(MAX_VIOLATION_PREFIX))]
    keys = zip(summary["scenario"], summary["settings"], summary["solver"], strict=True)
    rows = summary[cols].to_dict("records")
    return {tuple(map(str, k)): r for k, r in zip(keys, rows, strict=True)}


def _outcome(g: pd.DataFrame, runs: dict[tuple[str, str, str], dict[str, Any]]) -> dict[str, Any]:
    """How the runs of one setup's steps ``g`` ended: the first status that is not ``done`` (else
    ``done``), and each group's largest breach over them (NaN where summary.csv has none)."""
    scenario, solver = str(g["scenario"].iloc[0]), str(g["solver"].iloc[0])
    found = [runs.get((scenario, str(s), solver)) for s in dict.fromkeys(g["settings"])]
    rows = [r for r in found if r is not None]
    failed = [r["run_status"] for r in rows if r["run_status"] != RUN_DONE]
    out: dict[str, Any] = {"run_status": failed[0] if failed else RUN_DONE}
    for c in dict.fromkeys(c for r in rows for c in r if c.startswith(MAX_VIOLATION_PREFIX)):
        values = [finite(r.get(c)) for r in rows]
        out[c] = max((v for v in values if not math.isnan(v)), default=math.nan)
    return out


def _times(g: pd.DataFrame, runs: dict[tuple[str, str, str], dict[str, float]]) -> dict[str, float]:
    """The median time of one setup's steps ``g`` and its interval and ratio: summary.csv's where
    it has the run's median, else the steps' median, without interval or ratio."""
    settings = list(dict.fromkeys(g["settings"]))
    row = runs.get((str(g["scenario"].iloc[0]), str(settings[0]), str(g["solver"].iloc[0])))
    if len(settings) == 1 and row is not None and not math.isnan(row["time_median_s"]):
        return dict(row)
    out = dict.fromkeys(SUMMARY_TIMES, math.nan)
    out["time_median_s"] = quantile(g["solve_time_s"], 0.5)
    return out


def work_precision(frame: pd.DataFrame, summary: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per setup of the replayed steps of ``frame`` (of :func:`precision_steps`).

    Columns: :data:`STUDY_KEY`, :data:`SETUP_KEY`, ``steps``, ``time_median_s`` (and
    :data:`SUMMARY_TIMES`: from ``summary``, the run's summary.csv rows, where it has the run's
    median; else the median of the steps, every one, failed ones with their time, and NaN),
    ``time_p95_s``, ``subopt_median``, ``subopt_p95`` (the rules of :func:`step_subopt`: a failed
    step is inf, small values the floor), ``failure_rate``.
    """
    d = frame[frame["mode"] == REPLAY]
    cols = [*STUDY_KEY, *SETUP_KEY, "steps", *SUMMARY_TIMES, "time_p95_s"]
    cols += ["subopt_median", "subopt_p95", "failure_rate"]
    if d.empty:
        return pd.DataFrame(columns=cols)
    runs = _summary_times(summary)
    d = d.assign(_sub=step_subopt(d))
    rows = []
    for key, g in d.groupby([*STUDY_KEY, *SETUP_KEY], sort=False):
        t = g["solve_time_s"].to_numpy(dtype=float)
        rows.append(
            {
                **dict(zip([*STUDY_KEY, *SETUP_KEY], key, strict=True)),
                "steps": len(g),
                **_times(g, runs),
                "time_p95_s": quantile(t, 0.95),
                "subopt_median": quantile(g["_sub"], 0.5),
                "subopt_p95": quantile(g["_sub"], 0.95),
                "failure_rate": float((~g["success"]).mean()),
            }
        )
    return _ordered(pd.DataFrame(rows, columns=cols))


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    # as benchmarks.store.summary computes rms_<state>
    return float(np.sqrt(np.mean((a - b) ** 2)))


def closed_loop_points(frame: pd.DataFrame, summary: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per setup of the closed-loop steps of ``frame``: ``time_median_s`` and
    :data:`SUMMARY_TIMES` (as :func:`work_precision` takes them), the RMS error ``rms_<state>``
    of every state of ``frame`` (as summary.csv computes them: the robot's ``rms_x``, ``rms_y`` in
    m, ...; NaN for a state of another model than the setup's), ``failure_rate``, ``steps``, and
    from ``summary`` how its run ended (``run_status``: ``done``, ``lost_track``, ...; ``done``
    where summary.csv lacks the run) and its largest breach of each group of limits
    (``max_violation_<group>``, in the group's unit). A setup run both with and without the
    reference counts once, without it."""
    d = frame[frame["mode"] == CLOSED_LOOP]
    states = state_columns(frame)
    rms = [f"rms_{c}" for c in states]
    cols = [*STUDY_KEY, *SETUP_KEY, "steps", *SUMMARY_TIMES, *rms, "failure_rate", "run_status"]
    if summary is not None:
        cols += [c for c in summary.columns if c.startswith(MAX_VIOLATION_PREFIX)]
    if d.empty:
        return pd.DataFrame(columns=cols)
    # A precision sweep runs each default setup twice in closed loop: with the reference (for the
    # report's tables) and without it (timed as the rungs are). Where both exist, the panel takes
    # the one without, so a setup is one closed loop and its steps are not counted twice.
    keys = [*STUDY_KEY, *SETUP_KEY]
    rows = list(d[keys].itertuples(index=False, name=None))
    without = {k for k, ref in zip(rows, d["reference"], strict=True) if not ref}
    d = d[[not (ref and k in without) for k, ref in zip(rows, d["reference"], strict=True)]]
    runs = _summary_times(summary)
    ends = _outcomes(summary)
    rows = []
    for key, g in d.groupby([*STUDY_KEY, *SETUP_KEY], sort=False):
        rows.append(
            {
                **dict(zip([*STUDY_KEY, *SETUP_KEY], key, strict=True)),
                "steps": len(g),
                **_times(g, runs),
                **{
                    f"rms_{c}": _rms(g[c].to_numpy(float), g[c + REF_SUFFIX].to_numpy(float))
                    for c in states
                },
                "failure_rate": float((~g["success"]).mean()),
                **_outcome(g, ends),
            }
        )
    return _ordered(pd.DataFrame(rows, columns=cols))


def studies(table: pd.DataFrame) -> list[tuple[str, str, str]]:
    """The (scenario, study, source) keys of a :func:`work_precision` or
    :func:`closed_loop_points` table, in order of appearance."""
    return list(dict.fromkeys(table[STUDY_KEY].itertuples(index=False, name=None)))


def one_study(table: pd.DataFrame, key: tuple[str, str, str]) -> pd.DataFrame:
    """The rows of ``table`` of one (scenario, study, source)."""
    m = np.ones(len(table), dtype=bool)
    for col, v in zip(STUDY_KEY, key, strict=True):
        m &= (table[col] == v).to_numpy()
    return table[m]
