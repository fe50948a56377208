"""The work-precision figures, drawn with matplotlib's Agg backend: the work-precision diagram, the
closed-loop panel and the performance profile.

Each function takes a table of :mod:`benchmarks.report.precision` (one study's rows, or the profile's
ratios), writes one PNG and returns nothing; :mod:`benchmarks.report.precision_section` decides
names and captions. Colours, line styles and markers are each solver's
(:func:`benchmarks.report.style.solver_style`); a solver's second accuracy knob draws hollow
markers. Only :mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
import pandas as pd

from benchmarks.report.canvas import line_kw as _line_kw
from benchmarks.report.canvas import new_figure as _new
from benchmarks.report.canvas import save as _save
from benchmarks.report.figure_text import Label, place_labels, plain_log_ticks, value_labels
from benchmarks.report.model import as_number
from benchmarks.report.names import display_name
from benchmarks.report.precision import PRECISION_FLOOR, PROFILE_THRESHOLD, profile_curve
from benchmarks.report.style import solver_style

_BAND = {"color": "0.9", "zorder": 0}
_FLOOR_LINE = {"color": "0.45", "linestyle": (0, (4, 2)), "linewidth": 0.9}


def _families(table: pd.DataFrame, order: Sequence[str]) -> list[tuple[str, str, pd.DataFrame]]:
    """(solver, family, rows sorted along the knob) in report order, rungs before the default."""
    out = []
    for solver in [s for s in order if s in set(table["solver"])]:
        d = table[table["solver"] == solver]
        fams = [f for f in dict.fromkeys(d["family"]) if f] + [""]
        for fam in fams:
            g = d[d["family"] == fam]
            if g.empty:
                continue
            g = g.assign(_v=[as_number(v) for v in g["value"]])
            numeric = all(isinstance(v, (int, float)) for v in g["_v"])
            g = g.sort_values("_v") if numeric else g
            out.append((solver, fam, g))
    return out


def _legend_n(fig: Any, handles: Sequence[Any], labels: Sequence[str], ncol: int) -> None:
    """The legend above the axes, in ``ncol`` columns (the labels here are long)."""
    fig.legend(
        handles,
        labels,
        loc="outside upper center",
        ncol=min(ncol, len(labels)),
        fontsize=8,
        frameon=False,
    )


def _marker_radius(kw: dict[str, Any]) -> float:
    """How far (points) from its centre a marker drawn with ``kw`` reaches."""
    return kw["markersize"] / 2 + kw.get("markeredgewidth", 0.0) / 2


def _marker_kw(solver: str, hollow: bool, default: bool) -> dict[str, Any]:
    s = solver_style(solver)
    kw: dict[str, Any] = {"marker": s["marker"], "markersize": 5, "color": s["color"]}
    if hollow:
        kw["markerfacecolor"] = "white"
    if default:
        kw.update(markersize=9, markeredgecolor="black", markeredgewidth=1.2)
    return kw


def work_precision_diagram(
    wp: pd.DataFrame, order: Sequence[str], path: Path, floor: float = PRECISION_FLOOR
) -> None:
    """Median time per step against median suboptimality, one line per (solver, knob) through its
    rungs, whiskers to the p95 of each, the default setup ringed in black, the failure rate
    printed where it is above zero; values at the floor sit on the floor line, infinite ones
    (failed steps) in a band at the right."""
    fig, axes = _new(1, 1, (8.0, 5.4))
    ax = axes[0, 0]
    subs = np.concatenate([wp["subopt_median"].to_numpy(float), wp["subopt_p95"].to_numpy(float)])
    finite = subs[np.isfinite(subs)]
    top = max(float(finite.max()) if finite.size else floor * 10, floor * 10)
    hi = 10 ** math.ceil(math.log10(top) + 0.3)
    has_inf = bool(np.isinf(subs).any())
    x_inf = hi * 30
    left = floor / 8

    def xpos(v: Any) -> float:
        v = float(v)
        if math.isnan(v):
            return math.nan
        return x_inf if math.isinf(v) else max(v, floor)

    ax.axvspan(left, floor, **_BAND)
    ax.axvline(floor, **_FLOOR_LINE)
    texts = [
        ax.text(
            floor,
        1.0,
            f" floor {floor:.0e}",
            transform=ax.get_xaxis_transform(),
            fontsize=7,
            color="0.35",
            va="top",
            ha="left",
        )
    ]
    if has_inf:
        ax.axvspan(hi * 6, x_inf * 5, **_BAND)
        texts.append(
            ax.text(
                x_inf,
                1.0,
                "∞ (failed)",
                transform=ax.get_xaxis_transform(),
                fontsize=7,
                color="0.35",
                va="top",
                ha="center",
            )
        )
    handles: list[Any] = []
    labels: list[str] = []
    values: list[Label] = []
    failures: list[Label] = []
    points: list[tuple[Any, float, float, float]] = []
    for solver, fam, g in _families(wp, order):
        fams = list(dict.fromkeys(f for f in wp.loc[wp["solver"] == solver, "family"] if f))
        hollow = bool(fam) and fams.index(fam) > 0
        default = not fam
        x = [xpos(v) for v in g["subopt_median"]]
        y = (g["time_median_s"].to_numpy(float) * 1e3).tolist()
        color = solver_style(solver)["color"]
        for xm, ym, xp, yp in zip(
            x, y, map(xpos, g["subopt_p95"]), g["time_p95_s"].to_numpy(float) * 1e3, strict=True
        ):
            ax.plot([xm, xp], [ym, ym], color=color, linewidth=0.8, alpha=0.55)
            ax.plot([xm, xm], [ym, yp], color=color, linewidth=0.8, alpha=0.55)
            ax.plot([xp], [ym], marker="|", color=color, markersize=6, alpha=0.8)
            ax.plot([xm], [yp], marker="_", color=color, markersize=6, alpha=0.8)
        line_kw = {**_line_kw(solver), **_marker_kw(solver, hollow, default)}
        if default:
            line_kw["linestyle"] = "none"
        points += [(ax, xm, ym, _marker_radius(line_kw)) for xm, ym in zip(x, y, strict=True)]
        h = ax.plot(*_with_gaps(x, y, g["subopt_median"].to_numpy(float), floor), **line_kw)[0]
        if fam or not fams:  # a solver without rungs is named by its default point
            handles.append(h)
            labels.append(f"{display_name(solver)}, {fam or 'default only'}")
        if not default:
            values += value_labels(x, y, list(g["value"]), color)
        for xm, ym, rate in zip(x, y, g["failure_rate"].to_numpy(float), strict=True):
            if rate > 0:
                failures.append(Label(f"{rate:.0%} failed", xm, ym, color, (4, -9), bold=True))
    if (wp["family"] == "").any():
        handles.append(_default_handle())
        labels.append("default setup (solver's colour)")
    handles.append(plt.Line2D([], [], color="0.4", linewidth=0.8, marker="|"))
    labels.append("whiskers: to the p95")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(left, x_inf * 5 if has_inf else hi)
    decades = range(math.floor(math.log10(floor)), round(math.log10(hi)) + 1)
    step = max(1, math.ceil(len(decades) / 9))
    ticks = [10.0**d for d in decades][::step]
    ax.set_xticks(
        ticks + ([x_inf] if has_inf else []),
        [f"1e{round(math.log10(t))}" for t in ticks] + (["∞"] if has_inf else []),
    )
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("suboptimality (J − J_ref) / J_ref (–, log scale)")
    ax.set_ylabel("time per step (ms, log scale)")
    _legend_n(fig, handles, labels, 3)
    place_labels(fig, [(ax, failures + values)], points, texts)
    _save(fig, path)


#: Consecutive rungs of one knob whose median suboptimalities are further apart than this many
#: decades are not joined by the line: nothing was measured between them (docs/precision.md).
_GAP_DECADES = 3.0


def _with_gaps(
    x: Sequence[float], y: Sequence[float], subopt: Sequence[float], floor: float
) -> tuple[list[float], list[float]]:
    """The points of a rung line, in knob order, with a break (NaN) between consecutive rungs
    that are not neighbours in accuracy: their median suboptimalities (at least ``floor``) more
    than ``_GAP_DECADES`` decades apart, or either one infinite (failed steps: the band at the
    right is off the accuracy scale)."""
    xs: list[float] = []
    ys: list[float] = []
    for k, (xk, yk) in enumerate(zip(x, y, strict=True)):
        if k and _apart(subopt[k - 1], subopt[k], floor):
            xs.append(math.nan)
            ys.append(math.nan)
        xs.append(xk)
        ys.append(yk)
    return xs, ys


def _apart(a: float, b: float, floor: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return True
    if math.isnan(a) or math.isnan(b):
        return False
    return abs(math.log10(max(a, floor) / max(b, floor))) > _GAP_DECADES


def _default_handle() -> Any:
    """The legend entry of a default setup: a black ring."""
    return plt.Line2D(
        [],
        [],
        linestyle="none",
        marker="o",
        markersize=9,
        markerfacecolor="white",
        markeredgecolor="black",
    )


#: The robot's RMS position errors Mx, My (m), the closed-loop panel's default.
_POSITION_RMS = (
    ("rms_x", "RMS position error Mx (m, log scale)"),
    ("rms_y", "RMS position error My (m, log scale)"),
)


def closed_loop_panel(
    cl: pd.DataFrame,
    order: Sequence[str],
    path: Path,
    rms: Sequence[tuple[str, str]] = _POSITION_RMS,
) -> None:
    """RMS errors (``rms``: each column of ``cl`` with its axis label, by default the robot's Mx
    left and My right) against median time per step, one point per setup of the closed-loop
    runs, one line per (solver, knob) through its rungs."""
    fig, axes = _new(1, len(rms), (4.5 * len(rms), 4.0))
    handles: list[Any] = []
    labels: list[str] = []
    values: list[list[Label]] = [[] for _ in rms]
    points: list[tuple[Any, float, float, float]] = []
    for solver, fam, g in _families(cl, order):
        fams = list(dict.fromkeys(f for f in cl.loc[cl["solver"] == solver, "family"] if f))
        hollow = bool(fam) and fams.index(fam) > 0
        default = not fam
        kw = {**_line_kw(solver), **_marker_kw(solver, hollow, default)}
        if default:
            kw["linestyle"] = "none"
        t = g["time_median_s"].to_numpy(float) * 1e3
        for j, (col, _) in enumerate(rms):
            y = g[col].to_numpy(float)
            h = axes[0, j].plot(t, y, **kw)[0]
            points += [(axes[0, j], a, b, _marker_radius(kw)) for a, b in zip(t, y, strict=True)]
            # values only where the rungs track differently: converged rungs sit on one point
            spread = np.nanmax(y) > 1.01 * np.nanmin(y) if np.isfinite(y).any() else False
            if not default and spread:
                color = solver_style(solver)["color"]
                values[j] += value_labels(list(t), list(y), list(g["value"]), color)
        if fam or not fams:  # a solver without rungs is named by its default point
            handles.append(h)
            labels.append(f"{display_name(solver)}, {fam or 'default only'}")
    if (cl["family"] == "").any():
        handles.append(_default_handle())
        labels.append("default setup")
    for j, (_, label) in enumerate(rms):
        ax = axes[0, j]
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median time per step (ms, log scale)")
        ax.set_ylabel(label)
        plain_log_ticks(ax, "y")
    _legend_n(fig, handles, labels, 3)
    place_labels(fig, [(axes[0, j], values[j]) for j in range(len(rms))], points)
    _save(fig, path)


def performance_profile(
    ratios: pd.DataFrame, path: Path, threshold: float = PROFILE_THRESHOLD
) -> None:
    """rho_s(tau), the fraction of steps each solver solves within tau times the best solver's
    time on that step, as a step function of tau on a log axis (one column of ``ratios`` per
    solver, :func:`benchmarks.report.precision.profile_ratios`)."""
    fig, axes = _new(1, 1, (7.5, 4.2))
    ax = axes[0, 0]
    r = ratios.to_numpy(float)
    finite = r[np.isfinite(r)]
    tmax = max(float(finite.max()) if finite.size else 2.0, 2.0) * 1.5
    handles: list[Any] = []
    labels: list[str] = []
    for solver in ratios.columns:
        v = ratios[solver].to_numpy(float)
        taus = np.unique(np.concatenate([[1.0], v[np.isfinite(v)], [tmax]]))
        rho = profile_curve(v, taus)
        h = ax.step(taus, rho, where="post", **_line_kw(solver))[0]
        handles.append(h)
        labels.append(f"{display_name(solver)} ({rho[-1]:.0%} solved)")
    ax.set_xscale("log")
    ax.set_xlim(1.0, tmax)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("τ: time within τ × the best solver's on the step (–, log scale)")
    ax.set_ylabel(f"fraction of steps solved to ≤ {threshold:.0e} (–)")
    if handles:
        _legend_n(fig, handles, labels, 3)
    _save(fig, path)
