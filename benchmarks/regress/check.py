"""``nmpcbench check``: did a change make a solver slower, or RCPROP look faster?

The figures of a measurement folder (``nmpcbench measure``) or of one results folder are collected
(:func:`collect`) and compared with a baseline (:mod:`benchmarks.regress.baseline`): each step's time
is the fastest of its timed solves (the solvers interleaved in blocks, :mod:`benchmarks.harness.timing`),
then the median and 95th percentile over the steps, over RCPROP's. ``check`` exits 0 when
every figure is inside its band and 1 otherwise, printing one line per figure out of band (the
figure, baseline value, new value, allowed band; :func:`evaluate` makes the lines). A figure of
the baseline that the results lack counts as out of band; figures the baseline lacks are ignored.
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
    Band,
    Figure,
    Measured,
    _num,
)
from benchmarks.store import ResultsFolder
from benchmarks.store.keys import SweepPoint
from benchmarks.store.meta import read_json
from benchmarks.store.schema import KEY_COLUMNS, MEASURE_JSON, RUN_JSON
from benchmarks.store.summary import RATIO_BASE
from solvers.errors import ResultsError


def step_times(steps: pd.DataFrame) -> pd.Series:
    """Each step's time by (scenario, settings, solver, step): its ``solve_time_s``, already the
    fastest of the step's timed solves (:mod:`benchmarks.harness.timing`)."""
    return steps.set_index([*KEY_COLUMNS, "step"])["solve_time_s"].sort_index()


def timing_ratios(best: pd.Series, points: Mapping[str, SweepPoint]) -> dict[Figure, float]:
    """Each solver's :data:`TIMING_FIGURES` over RCPROP's at the base of its sweep point (``points``:
    by settings label, :meth:`~benchmarks.store.keys.SweepPoint.base`), from :func:`step_times`."""
    out: dict[Figure, float] = {}
    stats = {"ratio_median": np.median, "ratio_p95": lambda t: np.percentile(t, 95)}
    for (scenario, settings, solver), t in best.groupby(level=[0, 1, 2], sort=False):
        base_key = (scenario, points[settings].base().label, RATIO_BASE)
        if (scenario, settings, solver) == base_key:
            continue
        try:
            base = best.loc[base_key].to_numpy(float)
        except KeyError:
            base = np.full(1, np.nan)
        for name, stat in stats.items():
            out[(scenario, settings, solver, name)] = float(stat(t.to_numpy(float)) / stat(base))
    return out


def deterministic_figures(summary: pd.DataFrame) -> dict[Figure, float]:
    """The figures of :data:`DETERMINISTIC_BANDS` of every row of ``summary``."""
    out: dict[Figure, float] = {}
    for row in summary.to_dict("records"):
        for name in DETERMINISTIC_BANDS:
            out[(row["scenario"], row["settings"], row["solver"], name)] = float(row[name])
    return out


def collect(path: str | Path) -> Measured:
    """The figures of a measurement folder (``nmpcbench measure``) or of any results folder: the
    deterministic figures of its summary and the timing ratios of its steps' times."""
    path = Path(path)
    if (path / MEASURE_JSON).is_file():
        meta = read_json(path / MEASURE_JSON)
        if not isinstance(meta, dict):
            raise ResultsError(f"{path / MEASURE_JSON}: not a measurement description")
    elif (path / RUN_JSON).is_file():
        meta = ResultsFolder(path).read_meta().to_json()
    else:
        raise ResultsError(
            f"{path}: neither a measurement ({MEASURE_JSON}) nor a results folder ({RUN_JSON})"
        )
    read = ResultsFolder(path).read()
    values = deterministic_figures(read.summary)
    values.update(timing_ratios(step_times(read.steps), read.points))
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
    return Measured(values, info)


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


@dataclass(frozen=True)
class Outcome:
    """What ``nmpcbench check`` found: the figures out of band, and the lines it prints."""

    out_of_band: list[OutOfBand]
    lines: list[str]

    @property
    def exit_status(self) -> int:
        """1 when a figure is out of band, else 0."""
        return 1 if self.out_of_band else 0


def evaluate(
    baseline: Mapping[str, Any], measured: Measured, source: str, *, show_all: bool = False
) -> Outcome:
    """Compare ``measured`` with ``baseline`` (read from ``source``, named in the last line): the
    machine notes, with ``show_all`` each figure within its band, one line per figure out of
    band, then the count."""
    bad = compare(baseline, measured.values)
    lines = [f"note: {note}" for note in machine_notes(baseline, measured)]
    if show_all:
        flagged = {b.key for b in bad}
        for entry in baseline["figures"]:
            key = (entry["scenario"], entry["settings"], entry["solver"], entry["figure"])
            if key not in flagged:
                new = measured.values.get(key, math.nan)
                lines.append(
                    f"ok: {' '.join(key)}: baseline {_num(entry['value']):.6g}, new {new:.6g}"
                )
    lines += [f"REGRESSED {b.line()}" for b in bad]
    n = len(baseline["figures"])
    if bad:
        lines.append(
            f"check: {len(bad)} of {n} figures out of band (baseline {source}); "
            "see docs/timing-check.md"
        )
    else:
        lines.append(f"check: all {n} figures within their bands (baseline {source})")
    return Outcome(bad, lines)
