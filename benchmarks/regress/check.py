"""``nmpcbench check``: did a change make a solver slower, or RCPROP look faster?

The figures of a measurement folder (``nmpcbench measure``) or of one results folder are collected
(:func:`collect`) and compared with a baseline (:mod:`benchmarks.regress.baseline`): each step's time
is its best over the measurement's repeats (the solvers interleaved, so that a slow spell hits them
alike), then the median and 95th percentile over the steps, over RCPROP's. ``check`` exits 0 when
every figure is inside its band and 1 otherwise, printing one line per figure out of band (the
figure, baseline value, new value, allowed band). A figure of the baseline that the results lack
counts as out of band; figures the baseline lacks are ignored.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.regress.baseline import (
    DETERMINISTIC_BANDS,
    TIMING_FIGURES,
    Band,
    Figure,
    Measured,
    _num,
)
from benchmarks.store import ResultsFolder
from benchmarks.store.keys import base_settings
from benchmarks.store.meta import read_json
from benchmarks.store.schema import DETERMINISTIC_DIR, KEY_COLUMNS, MEASURE_JSON, RUN_JSON
from benchmarks.store.summary import RATIO_BASE
from solvers.errors import ResultsError


def best_step_times(steps: list[pd.DataFrame]) -> pd.Series:
    """Each step's best (lowest) solve time over the repeats, by (scenario, settings, solver, step).

    The closed loop is deterministic, so step ``j`` of every repeat solves the same problem; its
    lowest time is the one least disturbed by the machine (another job taking the core, an
    interrupt), and a preemption hits a 1 ms IPOPT solve far more often than a 25 us RCPROP one,
    which no ratio would cancel.
    """
    cols = [*KEY_COLUMNS, "step", "solve_time_s"]
    both = pd.concat([s[cols] for s in steps], ignore_index=True)
    return both.groupby([*KEY_COLUMNS, "step"], sort=False)["solve_time_s"].min()


def timing_ratios(best: pd.Series) -> dict[Figure, float]:
    """Each solver's :data:`TIMING_FIGURES` over RCPROP's, from :func:`best_step_times`."""
    out: dict[Figure, float] = {}
    stats = {"ratio_median": np.median, "ratio_p95": lambda t: np.percentile(t, 95)}
    for (scenario, settings, solver), t in best.groupby(level=[0, 1, 2], sort=False):
        base_key = (scenario, base_settings(settings), RATIO_BASE)
        if (scenario, settings, solver) == base_key:
            continue
        try:
            base = best.loc[base_key].to_numpy(float)
        except KeyError:
            base = np.full(1, np.nan)
        for name, stat in stats.items():
            out[(scenario, settings, solver, name)] = float(stat(t.to_numpy(float)) / stat(base))
    return out


def repeat_ratios(summary: pd.DataFrame) -> dict[Figure, float]:
    """Per-repeat ratios of the summary's medians (kept to show the spread within a run)."""
    out: dict[Figure, float] = {}
    base = summary[summary["solver"] == RATIO_BASE].set_index(["scenario", "settings"])
    for row in summary.itertuples(index=False):
        key = (row.scenario, base_settings(row.settings))
        if row.solver == RATIO_BASE and key[1] == row.settings:
            continue
        for name, col in TIMING_FIGURES.items():
            ref = base[col].get(key, math.nan)
            out[(row.scenario, row.settings, row.solver, name)] = float(getattr(row, col)) / ref
    return out


def deterministic_figures(summary: pd.DataFrame) -> dict[Figure, float]:
    """The figures of :data:`DETERMINISTIC_BANDS` of every row of ``summary``."""
    out: dict[Figure, float] = {}
    for row in summary.to_dict("records"):
        for name in DETERMINISTIC_BANDS:
            out[(row["scenario"], row["settings"], row["solver"], name)] = float(row[name])
    return out


def collect(path: str | Path) -> Measured:
    """The figures of a measurement folder (``nmpcbench measure``) or of one results folder.

    A results folder of ``nmpcbench run`` counts as a measurement of one repeat whose deterministic
    figures come from the same runs.
    """
    path = Path(path)
    if (path / MEASURE_JSON).is_file():
        meta = read_json(path / MEASURE_JSON)
        if not isinstance(meta, dict):
            raise ResultsError(f"{path / MEASURE_JSON}: not a measurement description")
        det = path / meta.get("deterministic", DETERMINISTIC_DIR)
        timing = [path / t for t in meta.get("timing", [])]
    elif (path / RUN_JSON).is_file():
        meta = ResultsFolder(path).read_meta().to_json()
        det, timing = path, [path]
    else:
        raise ResultsError(
            f"{path}: neither a measurement ({MEASURE_JSON}) nor a results folder ({RUN_JSON})"
        )
    if not timing:
        raise ResultsError(f"{path}: no timing repeats")
    read = {f: ResultsFolder(f).read() for f in dict.fromkeys([det, *timing])}
    values = deterministic_figures(read[det].summary)
    values.update(timing_ratios(best_step_times([read[f].steps for f in timing])))
    per_repeat: dict[Figure, list[float]] = {}
    for folder in timing:
        for key, v in repeat_ratios(read[folder].summary).items():
            per_repeat.setdefault(key, []).append(v)
    info = {
        k: meta.get(k)
        for k in (
            "machine",
            "packages",
            "git_commit",
            "started",
            "elapsed_s",
            "repeats",
            "duration_s",
            "scenarios",
            "solvers",
        )
    }
    return Measured(values, per_repeat, info)


@dataclass(frozen=True)
class OutOfBand:
    """A figure outside its band."""

    key: Figure
    value: float
    new: float | None
    band: Band

    def line(self) -> str:
        scenario, settings, solver, figure = self.key
        lo, hi = self.band.bounds(self.value)
        new = "missing" if self.new is None else f"{self.new:.6g}"
        return (
            f"{scenario} {settings} {solver} {figure}: baseline {self.value:.6g}, new {new}, "
            f"allowed {lo:.6g} .. {hi:.6g} ({self.band.describe()})"
        )


def compare(baseline: Mapping[str, Any], values: Mapping[Figure, float]) -> list[OutOfBand]:
    """Every figure of ``baseline`` that ``values`` misses or puts outside the figure's band."""
    bad = []
    for entry in baseline["figures"]:
        key = (entry["scenario"], entry["settings"], entry["solver"], entry["figure"])
        value = _num(entry["value"])
        band = Band.from_dict(entry["band"])
        new = values.get(key)
        if new is None or not band.contains(value, new):
            bad.append(OutOfBand(key, value, new, band))
    return bad


def machine_notes(baseline: Mapping[str, Any], measured: Measured) -> list[str]:
    """Differences of machine and versions between the baseline and the new results."""
    notes = []
    bm, nm = baseline.get("machine") or {}, measured.meta.get("machine") or {}
    for k in ("cpu", "cores", "python"):
        if bm.get(k) != nm.get(k):
            notes.append(f"{k}: baseline {bm.get(k)!r}, new {nm.get(k)!r}")
    bp, npk = baseline.get("packages") or {}, measured.meta.get("packages") or {}
    for k in sorted(set(bp) & set(npk)):
        if k != "nmpcbench" and bp[k] != npk[k]:
            notes.append(f"{k}: baseline {bp[k]}, new {npk[k]}")
    return notes
