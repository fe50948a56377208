"""The report's figures of time, suboptimality, convergence and sweeps, drawn with matplotlib's
Agg backend from the tables of a results folder, and the trajectory figures of
:mod:`benchmarks.report.trajectory_plots` under their own names (the drawing step looks a
figure's drawer up here).

Every function takes the rows of one scenario (and one settings key) of ``steps.csv`` or
``iterations.csv``, ``summary.csv``'s rows for a sweep, writes one PNG and returns nothing; the
report decides names and captions. One colour and one line style per solver, the same in every figure
(:func:`benchmarks.report.style.solver_style`); legends sit above the axes, off the data; every axis
is labelled with its unit (:mod:`benchmarks.report.canvas` has what the figures share). Only
:mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from benchmarks.report.canvas import legend as _legend
from benchmarks.report.canvas import line_kw as _line_kw
from benchmarks.report.canvas import new_figure as _new
from benchmarks.report.canvas import present as _present
from benchmarks.report.canvas import save as _save
from benchmarks.report.names import display_name
from benchmarks.report.style import SUBOPT_FLOOR, solver_style

# draw.py finds a figure's drawer here: the trajectory figures are this module's too
from benchmarks.report.trajectory_plots import (  # noqa: F401
    errors_time,
    inputs_time,
    path_plane,
    states_time,
    time_panels,
)


def _positive(values: pd.Series) -> np.ndarray:
    v = values.to_numpy(dtype=float)
    return v[np.isfinite(v) & (v > 0)]


def step_time_distribution(steps: pd.DataFrame, order: Sequence[str], path: Path) -> None:
    """Histogram of the time per step of each solver, on log-spaced bins (failed steps included)."""
    fig, axes = _new(1, 1, (7.0, 3.8))
    ax = axes[0, 0]
    all_t = _positive(steps["solve_time_s"]) * 1e3
    handles: list[Any] = []
    labels: list[str] = []
    if all_t.size:
        lo, hi = np.log10(all_t.min()), np.log10(all_t.max())
        bins = np.logspace(lo - 0.05, hi + 0.05, 60)
        for solver in _present(steps, order):
            t = _positive(steps.loc[steps["solver"] == solver, "solve_time_s"]) * 1e3
            if not t.size:
                continue
            s = solver_style(solver)
            ax.hist(t, bins=bins, histtype="stepfilled", alpha=0.18, color=s["color"])
            ax.hist(
                t,
                bins=bins,
                histtype="step",
                linewidth=1.4,
                color=s["color"],
                linestyle=s["linestyle"],
            )
            handles.append(plt.Line2D([], [], **_line_kw(solver)))
            labels.append(f"{display_name(solver)} (median {np.median(t):.3g} ms)")
    ax.set_xscale("log")
    ax.set_xlabel("time per NMPC step (ms, log scale)")
    ax.set_ylabel("steps")
    if handles:
        _legend(fig, handles, labels)
    _save(fig, path)


def step_time_along_run(steps: pd.DataFrame, order: Sequence[str], path: Path) -> None:
    """Time per step against closed-loop time (log axis); failed steps marked with a cross."""
    fig, axes = _new(1, 1, (8.0, 3.8))
    ax = axes[0, 0]
    handles: list[Any] = []
    labels: list[str] = []
    failed_any = False
    for solver in _present(steps, order):
        d = steps[steps["solver"] == solver].sort_values("step")
        t_ms = d["solve_time_s"].to_numpy(dtype=float) * 1e3
        h = ax.plot(d["t"], t_ms, **{**_line_kw(solver), "linewidth": 0.9})[0]
        handles.append(h)
        labels.append(display_name(solver))
        bad = ~d["success"].to_numpy(dtype=bool)
        if bad.any():
            failed_any = True
            ax.plot(
                d["t"].to_numpy()[bad],
                t_ms[bad],
                linestyle="none",
                marker="x",
                markersize=7,
                markeredgewidth=1.6,
                color=solver_style(solver)["color"],
            )
    if failed_any:
        handles.append(
            plt.Line2D(
                [], [], linestyle="none", marker="x", color="0.2", markersize=7, markeredgewidth=1.6
            )
        )
        labels.append("failed step")
    ax.set_yscale("log")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("time per step (ms, log scale)")
    _legend(fig, handles, labels)
    _save(fig, path)


def suboptimality_along_run(
    steps: pd.DataFrame, order: Sequence[str], path: Path, floor: float = SUBOPT_FLOOR
) -> None:
    """Relative suboptimality against the tight reference along the run, log axis, in %;
    values at or below ``floor`` (a fraction) are drawn at it."""
    fig, axes = _new(1, 1, (8.0, 3.8))
    ax = axes[0, 0]
    handles: list[Any] = []
    labels: list[str] = []
    for solver in _present(steps, order):
        d = steps[steps["solver"] == solver].sort_values("step")
        s = d["suboptimality"].to_numpy(dtype=float)
        if not np.isfinite(s).any():
            continue
        s = np.where(np.isfinite(s), np.maximum(s, floor), np.nan) * 100.0
        h = ax.plot(d["t"], s, **{**_line_kw(solver), "linewidth": 0.9})[0]
        handles.append(h)
        labels.append(display_name(solver))
    ax.set_yscale("log")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("suboptimality (%, log scale)")
    if handles:
        _legend(fig, handles, labels)
    _save(fig, path)


def convergence_traces(
    iterations: pd.DataFrame, order: Sequence[str], chosen: Sequence[tuple[int, str]], path: Path
) -> None:
    """Per chosen step (columns): relative cost above the step's best (top), optimality (bottom).

    ``chosen`` lists ``(step, label)`` pairs. The measure is each solver's own (max|g| for the
    gradient methods, max(inf_pr, inf_du) for IPOPT and SQP), so levels compare only loosely.
    """
    n = max(len(chosen), 1)
    fig, axes = _new(2, n, (3.1 * n + 1.0, 5.2), sharex="col")
    handles: dict[str, Any] = {}
    for j, (step, label) in enumerate(chosen):
        d_step = iterations[iterations["step"] == step]
        best = d_step["cost"].min()
        for solver in _present(d_step, order):
            d = d_step[d_step["solver"] == solver].sort_values("iteration")
            kw = {**_line_kw(solver), "marker": solver_style(solver)["marker"], "markersize": 3}
            gap = (d["cost"].to_numpy(dtype=float) - best) / max(abs(best), 1e-12)
            gap = np.where(gap > 0, gap, np.nan)  # the best point itself has no place on a log axis
            handles[solver] = axes[0, j].plot(d["iteration"], gap, **kw)[0]
            meas = d["measure"].to_numpy(dtype=float)
            meas = np.where(meas > 0, meas, np.nan)
            axes[1, j].plot(d["iteration"], meas, **kw)
        axes[0, j].set_title(label, fontsize=9)
        axes[0, j].set_yscale("log")
        axes[1, j].set_yscale("log")
        axes[1, j].set_xlabel("solver iteration")
    axes[0, 0].set_ylabel("(J − J_best) / |J_best| (–)")
    axes[1, 0].set_ylabel("optimality measure (–)")
    labels = [display_name(s) for s in handles]
    if handles:
        _legend(fig, list(handles.values()), labels)
    _save(fig, path)


#: The RMS errors a sweep figure plots by default: the robot's positions (eq. 22).
_POSITION_RMS = (("rms_x", "Mx (m)"), ("rms_y", "My (m)"))


def sweep(
    summary: pd.DataFrame,
    order: Sequence[str],
    param: str,
    values: dict[str, Any],
    path: Path,
    rms: Sequence[tuple[str, str]] = _POSITION_RMS,
) -> None:
    """Median time per step and RMS errors against a swept parameter, per solver.

    ``values`` maps each settings key of ``summary`` to the parameter's value there; ``rms`` lists
    the summary's RMS columns to plot, each with its axis label (the robot's Mx, My by default).
    """
    fig, axes = _new(1, 1 + len(rms), (10.0 * (1 + len(rms)) / 3, 3.6))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values.values())
    categories = sorted({str(v) for v in values.values()}) if not numeric else []
    handles: list[Any] = []
    labels: list[str] = []
    for solver in _present(summary, order):
        d = summary[(summary["solver"] == solver) & summary["settings"].isin(list(values))].copy()
        if d.empty:
            continue
        d["_v"] = [values[s] for s in d["settings"]]
        d["_x"] = d["_v"] if numeric else [categories.index(str(v)) for v in d["_v"]]
        d = d.sort_values("_x")
        kw = {**_line_kw(solver), "marker": solver_style(solver)["marker"], "markersize": 4}
        h = axes[0, 0].plot(d["_x"], d["time_median_s"] * 1e3, **kw)[0]
        for j, (col, _) in enumerate(rms, start=1):
            axes[0, j].plot(d["_x"], d[col], **kw)
        handles.append(h)
        labels.append(display_name(solver))
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("median time per step (ms, log)")
    for j, (_, label) in enumerate(rms, start=1):
        axes[0, j].set_ylabel(label)
    for ax in axes[0]:
        ax.set_xlabel(param)
        if numeric and all(isinstance(v, int) for v in values.values()):
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if not numeric:
            ax.set_xticks(range(len(categories)), categories, rotation=30)
    if handles:
        _legend(fig, handles, labels)
    _save(fig, path)
