"""The statistics of a seed study: per solver over the seeds, and per pair of solvers.

The rules, stated once here and in the report (:mod:`benchmarks.report.robust_section`):

- A run's **scalar RMS** is the robot's RMS position error, ``sqrt(rms_x^2 + rms_y^2)`` (the RMS
  of the distance to the reference, eq. 22), and for any other model the RMS error of its first
  tracked state.
- A run **failed** when it has a failed step or its ``run_status`` is not ``done`` (``lost_track``
  and a run that stopped on an error both count). The failure rate is over the runs that finished.
- The **mean** over the seeds has a 95% bootstrap interval (``scipy.stats.bootstrap``, BCa, 9999
  resamples, generator seeded with :data:`BOOTSTRAP_SEED`, so a report is the same twice); all
  runs count, failed ones too (a failure that tracked badly is part of the distribution).
- Each **pair** of solvers is compared over the seeds both have a finite scalar RMS for, by the
  Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided, its default handling of zero
  differences); the p-values of a scenario's pairs are adjusted by Holm's step-down method. A
  difference within :data:`IDENTICAL_RTOL` of the larger RMS of its seed counts as zero (two
  solvers that reach one optimum differ by their tolerances, far below any tracking effect); zero
  differences on every common seed are :data:`IDENTICAL`, without a test. A pair with no common
  seed is untested. A pair differs where its adjusted p-value is below :data:`ALPHA`; the first
  solver of the pair tracks worse when the median of its differences (first minus second; their
  mean where the median is 0) is positive.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.stats

from benchmarks.store.schema import RUN_DONE

ALPHA = 0.05
#: Differences of RMS below this fraction of the seed's larger RMS are ties (zero).
IDENTICAL_RTOL = 1e-6
BOOTSTRAP_SEED = 0
BOOTSTRAP_RESAMPLES = 9999
IDENTICAL = "identical"
NO_DIFFERENCE = "no difference detected"
UNTESTED = "untested"
#: The robot's position states, whose RMS errors combine into its scalar RMS.
ROBOT_POSITIONS = ("x", "y")


def scalar_rms(row: dict, tracked: Sequence[str]) -> float:
    """A run's scalar RMS (the module's rules) from its summary row and its tracked states."""
    if all(s in tracked for s in ROBOT_POSITIONS):
        return math.sqrt(sum(float(row[f"rms_{s}"]) ** 2 for s in ROBOT_POSITIONS))
    return float(row[f"rms_{tracked[0]}"]) if tracked else math.nan


def failed(row: dict) -> bool:
    """Whether a run failed: a failed step, or a ``run_status`` other than ``done``."""
    return int(row["failures"]) > 0 or str(row["run_status"]) != RUN_DONE


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: the i-th smallest of m is
    multiplied by m - i (i from 0), capped at 1, and made non-decreasing in that order."""
    order = np.argsort(np.asarray(p, float), kind="stable")
    m = len(order)
    out = [0.0] * m
    running = 0.0
    for i, j in enumerate(order):
        running = max(running, min(1.0, (m - i) * float(p[j])))
        out[j] = running
    return out


def bootstrap_mean(values: Sequence[float]) -> tuple[float, float, float]:
    """The mean of ``values`` (finite ones) and its 95% bootstrap interval; the interval is the
    mean itself where every value is equal, NaN where there are fewer than two values."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    mean = float(np.mean(v))
    if len(v) < 2:
        return mean, math.nan, math.nan
    if np.ptp(v) == 0:
        return mean, mean, mean
    res = scipy.stats.bootstrap(
        (v,),
        np.mean,
        confidence_level=0.95,
        n_resamples=BOOTSTRAP_RESAMPLES,
        method="BCa",
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return mean, float(res.confidence_interval.low), float(res.confidence_interval.high)


@dataclass(frozen=True)
class SolverStats:
    """One solver over the seeds of a study."""

    solver: str
    runs: int
    failed: int
    mean: float
    low: float
    high: float
    median: float

    @property
    def failure_rate(self) -> float:
        return self.failed / self.runs if self.runs else math.nan


@dataclass(frozen=True)
class PairTest:
    """Two solvers compared over the seeds both have: ``p`` as scipy gives it, ``p_holm`` after
    Holm's correction over the study's pairs (NaN where untested or identical)."""

    first: str
    second: str
    n: int
    median_diff: float
    p: float
    p_holm: float
    outcome: str  # IDENTICAL, UNTESTED, NO_DIFFERENCE, "worse" or "better"
    note: str = ""  # scipy's warning, if it gave one


def solver_stats(table: pd.DataFrame, solvers: Sequence[str]) -> list[SolverStats]:
    """Per solver of ``solvers`` present in ``table`` (columns ``solver``, ``rms``, ``failed``:
    one row per seed), its runs, failures, mean RMS with its interval and median RMS."""
    out = []
    for s in solvers:
        d = table[table["solver"] == s]
        if d.empty:
            continue
        mean, low, high = bootstrap_mean(d["rms"])
        rms = d["rms"].to_numpy(float)
        rms = rms[np.isfinite(rms)]
        median = float(np.median(rms)) if len(rms) else math.nan
        out.append(SolverStats(s, len(d), int(d["failed"].sum()), mean, low, high, median))
    return out


def _wilcoxon(d: np.ndarray) -> tuple[float, str]:
    """The two-sided Wilcoxon p-value of the differences ``d`` and scipy's warning, if any."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = float(scipy.stats.wilcoxon(d).pvalue)
    note = str(caught[0].message).splitlines()[0] if caught else ""
    return p, note


def pair_tests(table: pd.DataFrame, solvers: Sequence[str]) -> list[PairTest]:
    """Every pair of ``solvers`` present in ``table`` (columns ``seed``, ``solver``, ``rms``), the
    earlier solver first, tested over their common seeds and Holm-adjusted together."""
    wide = table.pivot_table(index="seed", columns="solver", values="rms", aggfunc="first")
    present = [s for s in solvers if s in wide.columns]
    raw: list[tuple[str, str, int, float, float, str, str]] = []
    diffs: dict[int, np.ndarray] = {}
    for i, a in enumerate(present):
        for b in present[i + 1 :]:
            k = len(raw)
            both = wide[[a, b]].dropna()
            both = both[np.isfinite(both).all(axis=1)]
            d = (both[a] - both[b]).to_numpy(float, copy=True)
            scale = np.maximum(both[a].abs(), both[b].abs()).to_numpy(float)
            d[np.abs(d) <= IDENTICAL_RTOL * scale] = 0.0
            if len(d) == 0:
                raw.append((a, b, 0, math.nan, math.nan, UNTESTED, ""))
                continue
            med = float(np.median(d))
            if np.all(d == 0):
                raw.append((a, b, len(d), med, math.nan, IDENTICAL, ""))
                continue
            p, note = _wilcoxon(d)
            diffs[k] = d
            raw.append((a, b, len(d), med, p, "", note))
    tested = [k for k, r in enumerate(raw) if not r[5]]
    adjusted = dict(zip(tested, holm([raw[k][4] for k in tested])))
    out = []
    for k, (a, b, n, med, p, outcome, note) in enumerate(raw):
        p_holm = adjusted.get(k, math.nan)
        if not outcome:
            if not p_holm < ALPHA:
                outcome = NO_DIFFERENCE
            else:
                lean = med if med != 0 else float(diffs[k].mean())
                outcome = "worse" if lean > 0 else "better"
        out.append(PairTest(a, b, n, med, p, p_holm, outcome, note))
    return out
