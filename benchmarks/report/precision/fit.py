"""A solver's time fitted monotone in accuracy, and what the report reads off the fit.

:func:`monotone_fit` fits a solver's times (or ratios) non-increasing in suboptimality over its
setups; :func:`at_accuracy` reads the fit at an accuracy level, :func:`equal_accuracy` gives a
peer's fitted time over RCPROP's at RCPROP's own median suboptimality, and :func:`fastest_at` the
fastest solver at a level by the same fit. The rows are those of
:func:`~benchmarks.report.precision.setups.work_precision`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.fmt import Interval
from benchmarks.report.precision.setups import finite
from benchmarks.report.precision.steps import STUDY_KEY

#: The solver the equal-accuracy ratios are taken against (the paper's method).
BASE_SOLVER = "rcprop"
#: The accuracy levels at which the report names the fastest setup.
ACCURACY_LEVELS = (1e-2, 1e-4, 1e-6)


def monotone_fit(subopt: Any, values: Any, times: Any = None) -> np.ndarray:
    """``values`` (times or ratios, > 0) of one solver's setups fitted non-increasing as their
    median suboptimality ``subopt`` grows: isotonic regression of log value on the setups from the
    most accurate to the least. Setups of equal suboptimality (the floor) go slower first by
    ``times`` (default: ``values``): the measure cannot tell them apart, and the slower is taken
    as the more accurate, so no setup is charged for accuracy nobody can see. A setup whose
    suboptimality is not finite (more than half its steps failed, or no reference) or whose value
    is not positive and finite is left out and fitted NaN.

    More accuracy never costs less: a setup timed lucky-low is averaged with its less accurate
    neighbours rather than taken at its own time, so a minimum over noisy timings cannot win.
    """
    sub = np.asarray(subopt, dtype=float)
    y = np.asarray(values, dtype=float)
    t = y if times is None else np.asarray(times, dtype=float)
    out = np.full(y.shape, math.nan)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(sub) & np.isfinite(y) & (y > 0) & np.isfinite(t)
    if not ok.any():
        return out
    from scipy.optimize import isotonic_regression  # here: a report without replay never needs it

    order = _most_accurate_first(sub, t, ok)
    out[order] = np.exp(isotonic_regression(np.log(y[order]), increasing=False).x)
    return out


def _most_accurate_first(sub: np.ndarray, times: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The indices of ``mask`` by median suboptimality, ties slower first."""
    idx = np.flatnonzero(mask)
    return idx[np.lexsort((-times[idx], sub[idx]))]


@dataclass(frozen=True)
class AtAccuracy:
    """One solver's fitted figures at an accuracy level: its least accurate setup that still
    reaches the level, and the :func:`monotone_fit` there of its time and ratio with their
    intervals (None where a setup of the fit has none)."""

    setup: str
    subopt: float
    time_s: float
    time_ci: Interval
    ratio: float | None
    ratio_ci: Interval
    measured_s: float  # the setup's own median time, before the fit


def at_accuracy(p: pd.DataFrame, level: float) -> AtAccuracy | None:
    """``p`` (one solver's rows of one study's :func:`work_precision`) at accuracy ``level``: the
    fitted figures at its least accurate setup whose median suboptimality is at most ``level``;
    None when no setup reaches it."""
    sub = p["subopt_median"].to_numpy(float)
    times = p["time_median_s"].to_numpy(float)
    fit = monotone_fit(sub, times)
    used = np.isfinite(fit)  # the setups of the fit: finite suboptimality and time
    reach = used & (sub <= level)
    if not reach.any():
        return None
    i = int(_most_accurate_first(sub, times, reach)[-1])

    def fitted(col: str) -> float | None:
        """The same fit of column ``col`` at setup ``i``; None unless every setup of the fit has
        a value (a fit over fewer setups would be another curve)."""
        v = p[col].to_numpy(float) if col in p else np.full(len(p), math.nan)
        if not (np.isfinite(v[used]).all() and (v[used] > 0).all()):
            return None
        return float(monotone_fit(np.where(used, sub, math.nan), v, times)[i])

    def interval(lo: str, hi: str) -> Interval:
        ends = fitted(lo), fitted(hi)
        return None if ends[0] is None or ends[1] is None else (ends[0], ends[1])

    ratio = fitted("ratio_median")
    return AtAccuracy(
        setup=str(p["setup"].iloc[i]),
        subopt=float(sub[i]),
        time_s=float(fit[i]),
        time_ci=interval("time_median_lo_s", "time_median_hi_s"),
        ratio=ratio,
        ratio_ci=None if ratio is None else interval("ratio_median_lo", "ratio_median_hi"),
        measured_s=float(times[i]),
    )


@dataclass(frozen=True)
class EqualAccuracy:
    """A peer's fitted median time over RCPROP's at RCPROP's own median suboptimality, in one
    study.

    ``s_star``: the base solver's default setup's median suboptimality (None: that setup has no
    replayed steps or no finite median); ``base_time_s``/``base_ci`` its median time and interval.
    ``setup``/``time_s``/``subopt``: the peer's least accurate setup whose median suboptimality is
    at most ``s_star`` and the peer's :func:`monotone_fit` time there (None: no setup of the peer
    reaches it; then ``best_subopt`` is the peer's most accurate median); ``time_ci`` the same fit
    of the setups' interval ends; ``measured_s`` that setup's own median. ``ratio``/``ratio_ci``:
    the fit of the setups' ``ratio_median`` and its interval ends where summary.csv has them, else
    ``time_s`` over ``base_time_s`` without interval.
    """

    peer: str
    s_star: float | None
    base_time_s: float | None
    setup: str | None = None
    time_s: float | None = None
    subopt: float | None = None
    ratio: float | None = None
    best_subopt: float | None = None
    peer_ran: bool = True
    time_ci: Interval = None
    ratio_ci: Interval = None
    base_ci: Interval = None
    measured_s: float | None = None

    @property
    def reached(self) -> bool:
        return self.ratio is not None


def _ci(row: pd.Series, lo: str, hi: str) -> Interval:
    ends = (finite(row.get(lo)), finite(row.get(hi)))
    return None if math.isnan(ends[0]) or math.isnan(ends[1]) else ends


def equal_accuracy(wp: pd.DataFrame, peer: str, base: str = BASE_SOLVER) -> EqualAccuracy:
    """The equal-accuracy ratio of ``peer`` to ``base`` in one study's :func:`work_precision` rows.

    ``s*`` is ``base``'s default setup's median suboptimality. The peer's time at ``s*`` is its
    :func:`monotone_fit` time at its least accurate setup that still reaches ``s*`` (median
    suboptimality at most ``s*``); the ratio is the same fit of its setups' ratios to ``base``'s
    default (``ratio_median``, with the fit of their interval ends), or without them the fitted
    time over ``base``'s default's median time.
    """
    b = wp[(wp["solver"] == base) & (wp["family"] == "")]
    if b.empty or not math.isfinite(float(b["subopt_median"].iloc[0])):
        return EqualAccuracy(peer, None, None, peer_ran=bool((wp["solver"] == peer).any()))
    brow = b.iloc[0]
    s_star = float(brow["subopt_median"])
    base_time = float(brow["time_median_s"])
    base_ci = _ci(brow, "time_median_lo_s", "time_median_hi_s")
    p = wp[wp["solver"] == peer]
    if p.empty:
        return EqualAccuracy(peer, s_star, base_time, peer_ran=False, base_ci=base_ci)
    at = at_accuracy(p, s_star)
    if at is None:
        best = float(p["subopt_median"].min())
        return EqualAccuracy(peer, s_star, base_time, best_subopt=best, base_ci=base_ci)
    ratio, ratio_ci = at.ratio, at.ratio_ci
    if ratio is None:
        ratio = at.time_s / base_time if base_time > 0 else None
    return EqualAccuracy(
        peer,
        s_star,
        base_time,
        setup=at.setup,
        time_s=at.time_s,
        subopt=at.subopt,
        ratio=ratio,
        time_ci=at.time_ci,
        ratio_ci=ratio_ci,
        base_ci=base_ci,
        measured_s=at.measured_s,
    )


def with_fit(wp: pd.DataFrame) -> pd.DataFrame:
    """``wp`` (:func:`work_precision`) with ``time_fit_s``: each setup's :func:`monotone_fit` time
    among the setups of its solver in its study (NaN for a setup left out of the fit)."""
    fit = pd.Series(math.nan, index=wp.index, dtype=float)
    for _, g in wp.groupby([*STUDY_KEY, "solver"], sort=False):
        fit.loc[g.index] = monotone_fit(g["subopt_median"], g["time_median_s"])
    return wp.assign(time_fit_s=fit)


def fastest_at(wp: pd.DataFrame, level: float) -> tuple[str, AtAccuracy] | None:
    """The solver of one study's :func:`work_precision` rows with the lowest fitted time at
    accuracy ``level`` (:func:`at_accuracy`, the fit :func:`equal_accuracy` uses), and its figures
    there; None when no setup reaches it."""
    best: tuple[str, AtAccuracy] | None = None
    for solver in dict.fromkeys(wp["solver"]):
        at = at_accuracy(wp[wp["solver"] == solver], level)
        if at is not None and (best is None or at.time_s < best[1].time_s):
            best = (str(solver), at)
    return best
