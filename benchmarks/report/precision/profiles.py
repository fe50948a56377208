"""Performance profiles (Dolan and Moré, 2002) over the replayed steps of a precision sweep."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.names import solver_order
from benchmarks.report.precision.steps import REPLAY, STUDY_KEY, step_subopt

#: A performance profile counts a step as solved only at or below this suboptimality.
PROFILE_THRESHOLD = 1e-3


def profile_ratios(frame: pd.DataFrame, threshold: float = PROFILE_THRESHOLD) -> pd.DataFrame:
    """Performance ratios (Dolan and Moré 2002) over every replayed step, default setups only.

    One row per step, identified by (scenario, study, source, step); one column per solver (report
    order). A solver solves a step when it succeeded with suboptimality at most ``threshold``; its
    ratio is its time over the best time among the solvers that solved the step; a step it did not
    solve (failed, above the threshold, not measured, or not run) is inf.
    """
    d = frame[(frame["mode"] == REPLAY) & (frame["family"] == "")]
    key = [*STUDY_KEY, "step"]
    if d.empty:
        return pd.DataFrame(index=pd.MultiIndex.from_arrays([[]] * len(key), names=key))
    sub = step_subopt(d)
    solved = np.isfinite(sub) & (sub <= threshold)
    t = d["solve_time_s"].where(solved, math.inf)
    times = d.assign(_t=t.to_numpy()).pivot_table(
        index=key, columns="solver", values="_t", aggfunc="min"
    )
    times = times.reindex(columns=solver_order(set(d["solver"]))).fillna(math.inf)
    best = times.min(axis=1)
    ratios = times.div(best.where(np.isfinite(best), math.nan), axis=0)
    ratios.columns.name = None
    return ratios.fillna(math.inf).where(np.isfinite(times), math.inf)


def profile_curve(ratios: pd.Series | np.ndarray, taus: Any) -> np.ndarray:
    """rho(tau): the fraction of all steps (rows) whose ratio is at most each ``tau``."""
    r = np.asarray(ratios, dtype=float)
    taus = np.asarray(taus, dtype=float)
    if not r.size:
        return np.zeros_like(taus)
    # an unsolved step (ratio inf) is never within any tau, not even tau = inf ("solved at all")
    return (np.isfinite(r)[None, :] & (r[None, :] <= taus[:, None])).mean(axis=1)
