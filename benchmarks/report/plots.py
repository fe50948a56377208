"""The report's figures, drawn with matplotlib's Agg backend from the tables of a results folder.

Every function takes the rows of one scenario (and one settings key) of ``steps.csv`` or
``iterations.csv``, writes one PNG and returns nothing; the report decides names and captions. One
colour and one line style per solver, the same in every figure
(:func:`benchmarks.report.style.solver_style`); legends sit above the axes, off the data; every axis
is labelled with its unit. Only :mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator, NullLocator
from PIL import Image

from benchmarks.report.names import display_name
from benchmarks.report.style import LIMIT_STYLE, REFERENCE_STYLE, SUBOPT_FLOOR, solver_style

_DPI = 150
#: A log axis spanning more decades than this has no minor ticks: ticks at 2..9 x 10^k of every
#: decade would crowd it (matplotlib itself drops them above ten decades), and creating and
#: laying out those tick objects was a fifth of the drawing time of a report.
_MINOR_TICKS_UP_TO_DECADES = 3
#: zlib level of the PNG files: 3 writes them about as fast as 1 and 8% larger than the default 6,
#: which took a tenth of the drawing time (fpdf2 re-compresses the pixels for the PDF anyway).
_PNG_COMPRESS_LEVEL = 3
#: One mathtext parser for every figure drawn by this process (the first renderer's). Each Agg
#: renderer makes its own, and a parser caches what it parsed: log-axis labels such as 10^-5 were
#: parsed anew for every figure (pyparsing, about a tenth of the drawing time). Same pixels.
_MATHTEXT: list[Any] = []


#: Wider lines underneath: where solvers' curves coincide (IPOPT and the active-set SQP solve the
#: same problem to the same optimum) each one still shows around the next.
_WIDTHS = {"rcprop": 2.4, "ipopt": 1.7}


def _line_kw(solver: str) -> dict[str, Any]:
    s = solver_style(solver)
    return {"color": s["color"], "linestyle": s["linestyle"], "linewidth": _WIDTHS.get(solver, 1.2)}


def _new(nrows: int, ncols: int, size: tuple[float, float], **kw: Any) -> tuple[Any, Any]:
    fig, axes = plt.subplots(nrows, ncols, figsize=size, layout="constrained", squeeze=False, **kw)
    for ax in axes.flat:
        ax.grid(True, color="0.88", linewidth=0.6)
        ax.tick_params(labelsize=8)
    return fig, axes


def _legend_columns(fig: Any, labels: Sequence[str], fontsize: float, most: int = 5) -> int:
    """The most legend columns (up to ``most``) that fit across ``fig``. matplotlib fills the
    columns top to bottom, each as wide as its widest entry: about 4.8 font sizes of handle and
    gaps, and half a font size a character."""
    width_pt = 0.95 * fig.get_figwidth() * 72.0
    for ncol in range(min(most, len(labels)), 1, -1):
        columns = np.array_split(np.array([len(s) for s in labels]), ncol)
        if fontsize * sum(4.8 + 0.5 * c.max() for c in columns) <= width_pt:
            return ncol
    return 1


def _legend(fig: Any, handles: Sequence[Any], labels: Sequence[str]) -> None:
    fig.legend(
        handles,
        labels,
        loc="outside upper center",
        ncol=_legend_columns(fig, labels, 8.5),
        fontsize=8.5,
        frameon=False,
    )


def _wide_log_axes_without_minor_ticks(fig: Any) -> None:
    """No minor ticks on a log axis of more than ``_MINOR_TICKS_UP_TO_DECADES`` decades."""
    for ax in fig.axes:
        for axis, lims in ((ax.xaxis, ax.get_xlim), (ax.yaxis, ax.get_ylim)):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(lims())
            if lo > 0 and np.log10(hi / lo) > _MINOR_TICKS_UP_TO_DECADES:
                axis.set_minor_locator(NullLocator())


def _save(fig: Any, path: Path) -> None:
    """Draw ``fig`` once and write its pixels as an RGB PNG.

    The same pixels as ``fig.savefig(path, dpi=_DPI)``, for less work: with a layout engine,
    savefig draws the figure twice (a dry run for the layout, then the drawing), where one drawing
    lays it out and draws it; and the figure is opaque, so its alpha channel is dropped (a smaller
    file, and less for the PDF to re-encode). Wide log axes lose their minor ticks first
    (:func:`_wide_log_axes_without_minor_ticks`); mathtext is parsed by ``_MATHTEXT``."""
    _wide_log_axes_without_minor_ticks(fig)
    fig.set_dpi(_DPI)
    renderer = fig.canvas.get_renderer()  # the one draw() will use, at this dpi
    _MATHTEXT[:] = _MATHTEXT or [renderer.mathtext_parser]
    renderer.mathtext_parser = _MATHTEXT[0]
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    if not (rgba[..., 3] == 255).all():  # never with the white figures drawn here
        raise ValueError(f"{path.name}: the figure is not opaque")
    Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(
        path, format="png", compress_level=_PNG_COMPRESS_LEVEL
    )


def _solvers(steps: pd.DataFrame, order: Sequence[str]) -> list[str]:
    present = set(steps["solver"])
    return [s for s in order if s in present]


def _reference(steps: pd.DataFrame, order: Sequence[str]) -> pd.DataFrame:
    """The reference rows of the first solver (every solver tracks the same reference)."""
    first = _solvers(steps, order)[0]
    return steps[steps["solver"] == first].sort_values("step")


def path_plane(steps: pd.DataFrame, order: Sequence[str], path: Path) -> None:
    """Reference and closed-loop paths in the x-y plane, one line per solver."""
    fig, axes = _new(1, 1, (6.4, 5.0))
    ax = axes[0, 0]
    ref = _reference(steps, order)
    handles = [ax.plot(ref["x_ref"], ref["y_ref"], **REFERENCE_STYLE)[0]]
    labels = ["reference"]
    for solver in _solvers(steps, order):
        d = steps[steps["solver"] == solver].sort_values("step")
        handles.append(ax.plot(d["x"], d["y"], **_line_kw(solver))[0])
        labels.append(display_name(solver))
        ax.plot(
            d["x"].iloc[0],
            d["y"].iloc[0],
            marker="o",
            color=solver_style(solver)["color"],
            markersize=4,
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    _legend(fig, handles, labels)
    _save(fig, path)


_STATE_UNITS = {"x": "m", "y": "m", "theta": "rad", "vx": "m/s", "vy": "m/s", "omega": "rad/s"}
_STATE_LABELS = {"x": "x", "y": "y", "theta": "θ", "vx": "vx", "vy": "vy", "omega": "ω"}


def states_time(
    steps: pd.DataFrame, order: Sequence[str], path: Path, limits: dict[str, float] | None = None
) -> None:
    """Positions (left) and robot-frame velocities (right) against time, with the reference.

    ``limits`` maps a velocity column to its bound, drawn at plus and minus the bound.
    """
    fig, axes = _new(3, 2, (8.0, 6.6), sharex=True)
    ref = _reference(steps, order)
    handles = []
    labels = []
    for k, col in enumerate(["x", "y", "theta", "vx", "vy", "omega"]):
        ax = axes[k % 3, k // 3]
        h = ax.plot(ref["t"], ref[col + "_ref"], **REFERENCE_STYLE)[0]
        if k == 0:
            handles.append(h)
            labels.append("reference")
        for solver in _solvers(steps, order):
            d = steps[steps["solver"] == solver].sort_values("step")
            h = ax.plot(d["t"], d[col], **_line_kw(solver))[0]
            if k == 0:
                handles.append(h)
                labels.append(display_name(solver))
        _draw_limits(ax, limits, col, handles, labels)
        ax.set_ylabel(f"{_STATE_LABELS[col]} ({_STATE_UNITS[col]})")
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    _legend(fig, handles, labels)
    _save(fig, path)


_INPUT_UNITS = {"ax": "m/s²", "ay": "m/s²", "atheta": "rad/s²"}
_INPUT_LABELS = {"ax": "ax", "ay": "ay", "atheta": "aθ"}


def _draw_limits(
    ax: Any, limits: dict[str, float] | None, col: str, handles: list[Any], labels: list[str]
) -> None:
    """The symmetric limits of ``col`` as dashed lines, with one "limit" legend entry."""
    if not limits or col not in limits:
        return
    for sign in (1, -1):
        h = ax.axhline(sign * limits[col], **LIMIT_STYLE)
    if "limit" not in labels:
        handles.append(h)
        labels.append("limit")


def inputs_time(
    steps: pd.DataFrame, order: Sequence[str], path: Path, limits: dict[str, float] | None = None
) -> None:
    """Applied inputs against time (held over each sampling interval), with the limits drawn."""
    fig, axes = _new(3, 1, (8.0, 6.0), sharex=True)
    handles: list[Any] = []
    labels: list[str] = []
    for k, col in enumerate(["ax", "ay", "atheta"]):
        ax = axes[k, 0]
        for solver in _solvers(steps, order):
            d = steps[steps["solver"] == solver].sort_values("step")
            h = ax.step(d["t"], d[col], where="post", **_line_kw(solver))[0]
            if k == 0:
                handles.append(h)
                labels.append(display_name(solver))
        _draw_limits(ax, limits, col, handles, labels)
        ax.set_ylabel(f"{_INPUT_LABELS[col]} ({_INPUT_UNITS[col]})")
    axes[-1, 0].set_xlabel("time t (s)")
    _legend(fig, handles, labels)
    _save(fig, path)


def errors_time(steps: pd.DataFrame, order: Sequence[str], path: Path) -> None:
    """Tracking errors (system minus reference) in x, y and theta against time."""
    fig, axes = _new(3, 1, (8.0, 6.0), sharex=True)
    handles: list[Any] = []
    labels: list[str] = []
    for k, col in enumerate(["x", "y", "theta"]):
        ax = axes[k, 0]
        ax.axhline(0.0, color="0.6", linewidth=0.7)
        for solver in _solvers(steps, order):
            d = steps[steps["solver"] == solver].sort_values("step")
            h = ax.plot(d["t"], d[col] - d[col + "_ref"], **_line_kw(solver))[0]
            if k == 0:
                handles.append(h)
                labels.append(display_name(solver))
        ax.set_ylabel(f"e{_STATE_LABELS[col]} ({_STATE_UNITS[col]})")
    axes[-1, 0].set_xlabel("time t (s)")
    _legend(fig, handles, labels)
    _save(fig, path)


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
        for solver in _solvers(steps, order):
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
    for solver in _solvers(steps, order):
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
    for solver in _solvers(steps, order):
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
        for solver in _solvers(d_step, order):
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


def sweep(
    summary: pd.DataFrame, order: Sequence[str], param: str, values: dict[str, Any], path: Path
) -> None:
    """Median time per step and RMS position errors against a swept parameter, per solver.

    ``values`` maps each settings key of ``summary`` to the parameter's value there.
    """
    fig, axes = _new(1, 3, (10.0, 3.6))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values.values())
    categories = sorted({str(v) for v in values.values()}) if not numeric else []
    handles: list[Any] = []
    labels: list[str] = []
    for solver in _solvers(summary, order):
        d = summary[(summary["solver"] == solver) & summary["settings"].isin(list(values))].copy()
        if d.empty:
            continue
        d["_v"] = [values[s] for s in d["settings"]]
        d["_x"] = d["_v"] if numeric else [categories.index(str(v)) for v in d["_v"]]
        d = d.sort_values("_x")
        kw = {**_line_kw(solver), "marker": solver_style(solver)["marker"], "markersize": 4}
        h = axes[0, 0].plot(d["_x"], d["time_median_s"] * 1e3, **kw)[0]
        axes[0, 1].plot(d["_x"], d["rms_x"], **kw)
        axes[0, 2].plot(d["_x"], d["rms_y"], **kw)
        handles.append(h)
        labels.append(display_name(solver))
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("median time per step (ms, log)")
    axes[0, 1].set_ylabel("Mx (m)")
    axes[0, 2].set_ylabel("My (m)")
    for ax in axes[0]:
        ax.set_xlabel(param)
        if numeric and all(isinstance(v, int) for v in values.values()):
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if not numeric:
            ax.set_xticks(range(len(categories)), categories, rotation=30)
    if handles:
        _legend(fig, handles, labels)
    _save(fig, path)
