"""Confidence intervals of step-time medians and of their ratios, and a run's own noise.

A step's time is the fastest of its timed solves (:mod:`benchmarks.harness.timing`); a run's time is
the median over its steps of those, and a ratio is one run's median over another's (RCPROP's, in
the same scenario and settings). Two things make that figure uncertain: which rounds of solves the
machine disturbed, and which steps the loop happened to hold. The interval takes both from the
run itself, by a **two-level bootstrap**: each resample draws the rounds with replacement (a step's
time becomes the fastest of the drawn rounds) and the steps in consecutive blocks of
:data:`BOOT_BLOCK` with replacement (steps of one closed loop are correlated: neighbouring states
are alike, and so is the machine's speed within a few milliseconds). :data:`RESAMPLES` resamples
from a fixed seed, so that the same times give the same interval; a ratio draws the same rounds and
blocks for both runs (paired: round ``r`` and block ``b`` of each were timed at about the same
moments). The interval is the spread of the resampled medians or ratios, centred on the run's
own figure (:func:`ratio_interval`), and a ratio's is widened by what one run cannot see of the
next (:data:`RUN_TO_RUN`). The resampling is done here rather than by ``scipy.stats.bootstrap`` because one draw serves every run
of a group: each run's medians are computed once, and every ratio of two runs is paired by
construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Steps per bootstrap block.
BOOT_BLOCK = 10
#: Bootstrap resamples per interval.
RESAMPLES = 2000
#: The interval's confidence level.
LEVEL = 0.95
#: The bootstrap's random seed (an interval is a function of the times alone).
SEED = 20250627
#: What a ratio's interval adds, as a factor ``1 + RUN_TO_RUN`` on each side, for what one run cannot
#: see: between two runs minutes apart the machine's undisturbed speed moves, and not by the same
#: factor for every solver (a compiled kernel that lives in the L1 cache and a CasADi call that
#: walks memory scale differently with the clock and the neighbours' load). Chosen so that 95% of
#: within-run intervals hold the median of repeated measurements on this project's machine:
#: ``python -m benchmarks.micro.reproduce`` measures it (docs/timing.md).
RUN_TO_RUN = 0.03


def noise(times: np.ndarray) -> float:
    """A run's machine noise from its steps' repeated identical solves: the median over steps of
    ``1.4826 * MAD / median`` of each step's repeats (a robust relative standard deviation; 0.05 is
    5%). ``times``: ``(steps, rounds)``; NaN with fewer than two rounds."""
    t = np.asarray(times, dtype=float)
    if t.ndim == 2:
        t = t[:, np.isfinite(t).all(axis=0)]  # the rounds that solved every step
    if t.ndim != 2 or t.shape[1] < 2 or t.shape[0] == 0:
        return math.nan
    med = np.median(t, axis=1)
    mad = np.median(np.abs(t - med[:, None]), axis=1)
    ok = med > 0
    return float(np.median(1.4826 * mad[ok] / med[ok])) if ok.any() else math.nan


def resampled_medians(
    series: Sequence[np.ndarray], resamples: int = RESAMPLES, batch: int = 200
) -> np.ndarray:
    """The bootstrap distribution of each series' median step time: ``(len(series), resamples)``.

    ``series``: per run, its timed solves ``(steps, rounds)`` (or one time per step), the runs timed
    side by side (step ``j`` and round ``r`` of each at about the same moment); a NaN is a round
    that did not solve that step again. A step's time is the fastest of its solves, and a run's
    figure the median over its steps. Each resample draws the rounds that solved every step with
    replacement (a step's time is then the fastest of the drawn rounds and of its solves in the
    other rounds, which ran only where a block had no undisturbed solve: how lucky the rounds were
    is part of the uncertainty) and the blocks of :data:`BOOT_BLOCK` steps with replacement. One
    draw serves every series, so that a ratio of two rows is paired. A resample that holds no
    finite value of a series gives NaN there.
    """
    arrays, extras = [], []
    for s in series:
        a = np.asarray(s, dtype=float)
        a = a[:, None] if a.ndim == 1 else a
        full = np.isfinite(a).all(axis=0) if len(a) else np.ones(a.shape[1], dtype=bool)
        rest = a[:, ~full]
        arrays.append(a[:, full] if full.any() else a[:, :1])
        extra = np.fmin.reduce(rest, axis=1) if rest.shape[1] else np.full(len(a), np.inf)
        extras.append(np.where(np.isnan(extra), np.inf, extra))
    n_blocks = max(((len(a) + BOOT_BLOCK - 1) // BOOT_BLOCK for a in arrays), default=0)
    n_rounds = max((a.shape[1] for a in arrays), default=1)
    out = np.full((len(arrays), resamples), np.nan)
    if n_blocks < 2:
        return out
    rng = np.random.default_rng(SEED)
    block_ids = rng.integers(0, n_blocks, size=(resamples, n_blocks))
    round_ids = rng.integers(0, n_rounds, size=(resamples, n_rounds))
    counts = np.zeros((resamples, n_blocks))
    np.add.at(counts, (np.arange(resamples)[:, None], block_ids), 1.0)
    for k, a in enumerate(arrays):
        if not len(a):
            continue
        blocks = np.arange(len(a)) // BOOT_BLOCK
        for lo in range(0, resamples, batch):
            hi = min(lo + batch, resamples)
            rid = round_ids[lo:hi] % a.shape[1]
            fastest = np.minimum(np.min(a[:, rid], axis=2), extras[k][:, None]).T  # (resamples, n)
            w = counts[lo:hi][:, blocks]
            w = np.where(np.isfinite(fastest), w, 0.0)
            order = np.argsort(np.where(np.isfinite(fastest), fastest, np.inf), axis=1)
            v = np.take_along_axis(fastest, order, axis=1)
            med = _weighted_median(v, np.take_along_axis(w, order, axis=1))
            out[k, lo:hi] = np.where(w.sum(axis=1) > 0, med, np.nan)
    return out


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per row (each row's values sorted): the weighted median, the mean of the two middle values
    where the weights split evenly (``np.median`` for group weights, so that an interval and its
    point figure are the same statistic)."""
    c = np.cumsum(weights, axis=1)
    half = c[:, -1:] / 2.0
    rows = np.arange(len(values))
    lower = values[rows, np.argmax(c >= half, axis=1)]
    upper = values[rows, np.argmax(c > half, axis=1)]
    return (lower + upper) / 2.0


def ratio_interval(
    theta: float, draws: np.ndarray, allowance: float = RUN_TO_RUN, level: float = LEVEL
) -> tuple[float, float]:
    """The interval of a ratio (or a time) ``theta`` from its bootstrap ``draws``: the draws'
    percentile interval scaled so that their median falls on ``theta`` (a resample's rounds are a
    subset of the run's, so its fastest times can only be slower: the draws sit above ``theta``,
    and only their spread is kept), widened by ``1 + allowance`` on each side (:data:`RUN_TO_RUN`
    for a ratio, 0 for a time of this run alone). NaN bounds without enough finite draws."""
    d = np.asarray(draws, dtype=float)
    d = d[np.isfinite(d)]
    if not math.isfinite(theta) or len(d) < max(1, np.size(draws) // 2):
        return (math.nan, math.nan)
    a = (1.0 - level) / 2.0
    lo, mid, hi = np.quantile(d, [a, 0.5, 1.0 - a])
    if not mid > 0:
        return (math.nan, math.nan)
    return (float(theta * lo / mid / (1 + allowance)), float(theta * hi / mid * (1 + allowance)))
