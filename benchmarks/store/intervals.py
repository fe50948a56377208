"""Confidence intervals of step-time medians and of their ratios, and a run's own noise.

A step's time is the median of its timed repeats (:mod:`benchmarks.harness.timing`); a run's time is
the median over its steps of those, and a ratio is one run's median over another's (RCPROP's, in
the same scenario and settings). Steps of one closed loop are correlated (neighbouring states are
alike, and so is the machine's speed within a few milliseconds), so the intervals come from a
**block bootstrap**: the steps are cut into consecutive blocks of :data:`BOOT_BLOCK`, the blocks are
resampled with replacement (:data:`RESAMPLES` resamples from a fixed seed, so that the same times
give the same interval), and a ratio resamples the same blocks of both runs (paired: block ``b`` of
each was timed at about the same moments). The interval is the percentile interval of the
resampled medians or ratios. The resampling is done here rather than by ``scipy.stats.bootstrap``
because one set of resampled blocks serves every run of a unit: each run's medians are computed
once, and every ratio of two runs is then paired by construction.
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
#: Above this relative spread of a step's repeats (:func:`noise`), a run's ratios are not to be
#: trusted (pyperf warns when the standard deviation passes 10% of the mean).
NOISE_WARN = 0.10


def noise(times: np.ndarray) -> float:
    """A run's machine noise from its steps' repeated identical solves: the median over steps of
    ``1.4826 * MAD / median`` of each step's repeats (a robust relative standard deviation; 0.05 is
    5%). ``times``: ``(steps, rounds)``; NaN with fewer than two rounds."""
    t = np.asarray(times, dtype=float)
    if t.ndim != 2 or t.shape[1] < 2 or t.shape[0] == 0:
        return math.nan
    med = np.median(t, axis=1)
    mad = np.median(np.abs(t - med[:, None]), axis=1)
    ok = med > 0
    return float(np.median(1.4826 * mad[ok] / med[ok])) if ok.any() else math.nan


def _weighted_median(sorted_values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per row of ``weights`` (resamples x values, the values sorted): the weighted median, the
    mean of the two middle values where the weights split evenly (``np.median`` for unit
    weights, so that an interval and its point figure are the same statistic)."""
    c = np.cumsum(weights, axis=-1)
    half = c[..., -1:] / 2.0
    lower = sorted_values[np.argmax(c >= half, axis=-1)]
    upper = sorted_values[np.argmax(c > half, axis=-1)]
    return (lower + upper) / 2.0


def _blocks(n: int) -> np.ndarray:
    return np.arange(n) // BOOT_BLOCK


def _prepared(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The finite values sorted, and each one's bootstrap block."""
    v = np.asarray(values, dtype=float)
    blocks = _blocks(len(v))
    ok = np.isfinite(v)
    v, blocks = v[ok], blocks[ok]
    order = np.argsort(v, kind="stable")
    return v[order], blocks[order]


def resampled_medians(series: Sequence[np.ndarray], resamples: int = RESAMPLES) -> np.ndarray:
    """The bootstrap distribution of each series' median: ``(len(series), resamples)``.

    ``series``: per-step times of runs timed side by side (step ``j`` of each at about the same
    moment). One set of resampled blocks serves every series, so that a ratio of two rows is paired.
    A resample that holds no finite value of a series gives NaN there.
    """
    prepared = [_prepared(s) for s in series]
    n_blocks = max(((len(s) + BOOT_BLOCK - 1) // BOOT_BLOCK for s in series), default=0)
    out = np.full((len(series), resamples), np.nan)
    if n_blocks < 2:
        return out
    rng = np.random.default_rng(SEED)
    ids = rng.integers(0, n_blocks, size=(resamples, n_blocks))
    counts = np.zeros((resamples, n_blocks))
    np.add.at(counts, (np.arange(resamples)[:, None], ids), 1.0)
    for k, (values, blocks) in enumerate(prepared):
        if len(values):
            w = counts[:, blocks]
            out[k] = np.where(w.sum(axis=1) > 0, _weighted_median(values, w), np.nan)
    return out


def percentile_interval(draws: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """The percentile interval of a bootstrap distribution (NaN draws left out; NaN bounds when
    fewer than half the draws are finite)."""
    d = np.asarray(draws, dtype=float)
    d = d[np.isfinite(d)]
    if len(d) < max(1, np.size(draws) // 2):
        return (math.nan, math.nan)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(d, [a, 1.0 - a])
    return (float(lo), float(hi))
