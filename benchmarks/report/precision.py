"""Work-precision, the verdict at equal accuracy and performance profiles, computed from the steps.

A precision sweep (issue 10) runs every solver on the states recorded from one closed loop
(*replay*: step k is the same problem for every solver) at each rung of its own accuracy knob, and
in closed loop for tracking. This module reads those rows as :func:`precision_steps` lays them out
and computes, with pandas and scipy's isotonic regression (no matplotlib, no solver):

- :func:`work_precision`: per setup, median and p95 time per step against median and p95
  suboptimality, and the failure rate;
- :func:`closed_loop_points`: per setup, RMS position tracking against median time;
- :func:`monotone_fit`, :func:`equal_accuracy` and :func:`fastest_at`: a solver's time fitted
  monotone in accuracy over its setups, a peer's fitted time over RCPROP's at RCPROP's own median
  suboptimality, and the fastest setup at an accuracy level by the same fit;
- :func:`profile_ratios` and :func:`profile_curve`: performance profiles (Dolan and Moré, 2002).

The rules, stated once here and in the report: a failed step counts as infinitely suboptimal
(:data:`FAILED_SUBOPT`), so a p95 shows failures; a suboptimality below :data:`PRECISION_FLOOR`,
or negative (the reference itself is only that accurate), counts and is drawn as that floor. Time
statistics take every step, failed ones included, with the time they took; where summary.csv has
a run's median time and its interval (the repeated timing), they are taken from there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.fmt import Interval
from benchmarks.report.model import as_number
from benchmarks.report.names import solver_order
from benchmarks.store.keys import DEFAULT_SETTINGS, SweepPoint, value_text

#: ``mode`` of a steps.csv row: the solver's own closed loop, or the recorded states of another's.
CLOSED_LOOP = "closed_loop"
REPLAY = "replay"
#: The override naming the source of a replay (``replay = "ipopt"``), and the one that turns the
#: reference off for a closed-loop rung (``suboptimality = false``): neither defines a study.
REPLAY_KEY = "replay"
SUBOPT_KEY = "suboptimality"
#: The setup label of a solver run with no rung part (its own default options).
DEFAULT_SETUP = "default"
#: The solver the equal-accuracy ratios are taken against (the paper's method).
BASE_SOLVER = "rcprop"

#: A suboptimality (a fraction) below this, or negative, counts and is drawn as this floor. It is
#: not style.SUBOPT_FLOOR (1e-9, the along-run figure's): the tight rungs of IPOPT and the SQPs
#: reach below 1e-9 against a reference solved to ~1e-12, and the diagram must tell them apart.
PRECISION_FLOOR = 1e-12
#: What a failed step counts as in the suboptimality statistics.
FAILED_SUBOPT = math.inf
#: The accuracy levels at which the report names the fastest setup.
ACCURACY_LEVELS = (1e-2, 1e-4, 1e-6)
#: A performance profile counts a step as solved only at or below this suboptimality.
PROFILE_THRESHOLD = 1e-3

#: The columns of :func:`precision_steps`, beyond which the state columns the RMS needs follow.
PRECISION_COLUMNS = [
    "scenario",
    "study",
    "solver",
    "family",
    "value",
    "setup",
    "source",
    "reference",
    "mode",
    "step",
    "solve_time_s",
    "suboptimality",
    "success",
    "settings",
]
_STATE = ["x", "y", "x_ref", "y_ref"]
#: What one setup is keyed by (the study, then the setup within it).
STUDY_KEY = ["scenario", "study", "source"]
SETUP_KEY = ["solver", "family", "value", "setup"]


@dataclass(frozen=True)
class Label:
    """What a run's sweep point says in a precision sweep (see :func:`label_of`)."""

    study: str  # the label of the scenario-level overrides ("" if none)
    family: str  # the accuracy knob of the rung ("" for the solver's default setup)
    value: str  # the knob's value as the settings label spells it ("" for the default setup)
    source: str  # the solver whose closed loop is replayed ("" in closed loop)
    reference: bool  # whether the suboptimality reference ran (``suboptimality=false``: no)

    @property
    def setup(self) -> str:
        return DEFAULT_SETUP if not self.family else f"{self.family}={self.value}"


def label_of(point: SweepPoint, solver: str) -> Label:
    """The study, rung and replay source of one run of ``solver`` at sweep point ``point``.

    ``replay`` names the replay's source, ``suboptimality = false`` a run without reference,
    ``<solver>.<knob>`` (the row's own solver's options) the rung; every other override is
    scenario-level and makes the study (its label). Several rung knobs (not made by the harness
    today) join with ``+``, their values with ``,``.
    """
    study: dict[str, Any] = {}
    knobs, values = [], []
    source, reference = "", True
    for key, value in point.items():
        if key == REPLAY_KEY:
            source = str(value)
        elif key == SUBOPT_KEY:
            reference = value is not False
        elif key.startswith(solver + "."):
            knobs.append(key[len(solver) + 1 :])
            values.append(value_text(value))
        else:
            study[key] = value
    text = SweepPoint(study).label if study else ""
    return Label(text, "+".join(knobs), ",".join(values), source, reference)


def precision_steps(results: Any, points: Mapping[str, SweepPoint] | None = None) -> pd.DataFrame:
    """One row per step of a results folder, as the precision analysis reads it.

    ``results`` is a :class:`~benchmarks.store.Results` or a :class:`~benchmarks.report.model.Run`
    (anything with a ``steps`` table and the ``points`` of its settings labels), or the steps
    table itself with ``points``. The columns are :data:`PRECISION_COLUMNS` (study, family,
    value, setup, source and reference from :func:`label_of`), then x, y, x_ref, y_ref. A table
    without ``mode`` (a folder written before replay existed) is all closed loop.
    """
    if isinstance(results, pd.DataFrame):
        steps, points = results, points or {}
    else:
        steps, points = results.steps, results.points if points is None else points
    if steps.empty:
        return pd.DataFrame(columns=PRECISION_COLUMNS + _STATE)
    points = {DEFAULT_SETTINGS: SweepPoint(), **points}
    labels = {
        (settings, solver): label_of(points[settings], solver)
        for settings, solver in steps[["settings", "solver"]].drop_duplicates().itertuples(False)
    }
    lab = [labels[k] for k in zip(steps["settings"], steps["solver"], strict=True)]
    out = pd.DataFrame(
        {
            "scenario": steps["scenario"].to_numpy(),
            "study": [x.study for x in lab],
            "solver": steps["solver"].to_numpy(),
            "family": [x.family for x in lab],
            "value": [x.value for x in lab],
            "setup": [x.setup for x in lab],
            "source": [x.source for x in lab],
            "reference": [x.reference for x in lab],
            "mode": steps["mode"].fillna(CLOSED_LOOP).to_numpy()
            if "mode" in steps
            else CLOSED_LOOP,
            "step": steps["step"].to_numpy(),
            "solve_time_s": steps["solve_time_s"].to_numpy(dtype=float),
            "suboptimality": steps["suboptimality"].to_numpy(dtype=float),
            "success": steps["success"].astype(bool).to_numpy(),
            "settings": steps["settings"].to_numpy(),
        }
    )
    for c in _STATE:
        out[c] = steps[c].to_numpy(dtype=float)
    return out


def has_replay(frame: pd.DataFrame) -> bool:
    """Whether ``frame`` (of :func:`precision_steps`) has any replayed step."""
    return bool((frame["mode"] == REPLAY).any())


def step_subopt(frame: pd.DataFrame) -> np.ndarray:
    """Each step's suboptimality under the rules: failed -> inf, below the floor -> the floor,
    not measured (no reference) -> NaN."""
    s = frame["suboptimality"].to_numpy(dtype=float)
    s = np.where(np.isnan(s), np.nan, np.maximum(s, PRECISION_FLOOR))
    return np.where(frame["success"].to_numpy(dtype=bool), s, FAILED_SUBOPT)


def quantile(values: Any, q: float) -> float:
    """The ``q`` quantile (linear interpolation, as numpy's default) of ``values`` ignoring NaN,
    where infinities are allowed: it is infinite once it reaches into them. NaN if empty."""
    v = np.sort(np.asarray(values, dtype=float))
    v = v[~np.isnan(v)]
    if not v.size:
        return math.nan
    pos = q * (v.size - 1)
    lo, hi = math.floor(pos), math.ceil(pos)
    w = pos - lo
    if w == 0 or v[lo] == v[hi]:
        return float(v[lo])
    if math.isinf(v[hi]):
        return math.inf
    return float(v[lo] + (v[hi] - v[lo]) * w)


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
        out[tuple(map(str, key))] = {c: _finite(cols[c].loc[i]) for c in SUMMARY_TIMES}
    return out


def _finite(value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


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
    # as benchmarks.store.summary computes rms_x, rms_y
    return float(np.sqrt(np.mean((a - b) ** 2)))


def closed_loop_points(frame: pd.DataFrame, summary: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per setup of the closed-loop steps of ``frame``: ``time_median_s`` and
    :data:`SUMMARY_TIMES` (as :func:`work_precision` takes them), the RMS position errors
    ``rms_x``, ``rms_y`` (m, as summary.csv computes them), ``failure_rate``, ``steps``.
    A setup run both with and without the reference counts once, without it."""
    d = frame[frame["mode"] == CLOSED_LOOP]
    cols = [*STUDY_KEY, *SETUP_KEY, "steps", *SUMMARY_TIMES, "rms_x", "rms_y", "failure_rate"]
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
    rows = []
    for key, g in d.groupby([*STUDY_KEY, *SETUP_KEY], sort=False):
        rows.append(
            {
                **dict(zip([*STUDY_KEY, *SETUP_KEY], key, strict=True)),
                "steps": len(g),
                **_times(g, runs),
                "rms_x": _rms(g["x"].to_numpy(float), g["x_ref"].to_numpy(float)),
                "rms_y": _rms(g["y"].to_numpy(float), g["y_ref"].to_numpy(float)),
                "failure_rate": float((~g["success"]).mean()),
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
    ends = (_finite(row.get(lo)), _finite(row.get(hi)))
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
