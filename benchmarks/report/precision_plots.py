"""The work-precision figures, drawn with matplotlib's Agg backend: the work-precision diagram, the
closed-loop panel and the performance profile.

Each function takes a table of :mod:`benchmarks.report.precision` (one study's rows, or the profile's
ratios), writes one PNG and returns nothing; :mod:`benchmarks.report.precision_section` decides
names and captions. Colours, line styles and markers are each solver's
(:func:`benchmarks.report.style.solver_style`); a solver's second accuracy knob draws hollow
markers. Only :mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.patheffects
import matplotlib.pyplot as plt
import matplotlib.text
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.transforms import Bbox

from benchmarks.report.canvas import line_kw as _line_kw
from benchmarks.report.canvas import new_figure as _new
from benchmarks.report.canvas import save as _save
from benchmarks.report.model import as_number
from benchmarks.report.names import display_name
from benchmarks.report.precision import PRECISION_FLOOR, PROFILE_THRESHOLD, profile_curve
from benchmarks.report.style import solver_style

_BAND = {"color": "0.9", "zorder": 0}
#: Points of one line closer than this (decades, on both axes) share one value label.
_NEAR_DECADES = 0.08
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


@dataclass
class _Label:
    """A text to set beside the point ``(x, y)`` (data) by :func:`_place_labels`, at
    ``offset`` (points) if it fits there."""

    text: str
    x: float
    y: float
    color: str
    offset: tuple[float, float] = (3.0, 3.0)
    bold: bool = False


def _value_labels(
    xs: Sequence[float], ys: Sequence[float], values: Sequence[Any], color: str
) -> list[_Label]:
    """Each rung's knob value beside its point; points that coincide share one label."""
    groups: list[tuple[float, float, list[str]]] = []
    for x, y, v in zip(xs, ys, values, strict=True):
        if not (np.isfinite(x) and np.isfinite(y) and x > 0 and y > 0):
            continue
        for gx, gy, names in groups:
            if abs(math.log10(x / gx)) < _NEAR_DECADES and abs(math.log10(y / gy)) < _NEAR_DECADES:
                names.append(str(v))
                break
        else:
            groups.append((x, y, [str(v)]))
    return [_Label(", ".join(names), x, y, color) for x, y, names in groups]


#: Where a label may go beside its point (offsets in points; a label to the left of its point
#: ends there), tried in this order after its own offset: close beside the point first (the
#: last two clear a ringed default's marker), then further up or down, joined to it by a thin
#: line.
_BESIDE = [(3.0, 3.0), (3.0, -9.0), (-3.0, 3.0), (-3.0, -9.0), (7.0, -3.0), (-7.0, -3.0)]
_FURTHER = [(dx, dy) for k in range(1, 9) for dx in (3.0, -3.0) for dy in (3 + 7.0 * k, -9 - 7.0 * k)]


def _place_labels(
    fig: Any,
    groups: Sequence[tuple[Any, Sequence[_Label]]],
    points: Sequence[tuple[Any, float, float, float]],
    texts: Sequence[Any] = (),
) -> None:
    """Set each group's labels in its axes so that none overlaps another label, a text of
    ``texts`` or a marker of ``points`` (each ``(axes, x, y, radius in points)``), each inside
    its axes: at its own offset where it fits, else at the first place of ``_BESIDE`` and
    ``_FURTHER`` that does (where none does: the place it overlaps fewest).

    The figure is laid out first, as :func:`benchmarks.report.canvas.save` will draw it (the
    labels stay out of its layout), so that the places are measured where they will be drawn."""
    from benchmarks.report import canvas

    canvas.wide_log_axes_without_minor_ticks(fig)
    fig.set_dpi(canvas.DPI)
    fig.get_layout_engine().execute(fig)
    renderer = fig.canvas.get_renderer()
    taken = [t.get_window_extent(renderer) for t in texts]
    for ax, x, y, radius in points:
        if np.isfinite(x) and np.isfinite(y):
            cx, cy = ax.transData.transform((x, y))
            r = radius * fig.dpi / 72.0
            taken.append(Bbox.from_extents(cx - r, cy - r, cx + r, cy + r))
    for ax, labels in groups:
        inside = ax.get_window_extent(renderer)
        for lb in labels:
            best: tuple[int, tuple[float, float], Any] | None = None
            for off in dict.fromkeys([lb.offset, *_BESIDE, *_FURTHER]):
                box = _label_box(ax, lb, off, renderer)
                if not (inside.contains(box.x0, box.y0) and inside.contains(box.x1, box.y1)):
                    continue
                clashes = sum(box.overlaps(t) for t in taken)
                if best is None or clashes < best[0]:
                    best = (clashes, off, box)
                if clashes == 0:
                    break
            off = best[1] if best else lb.offset
            _annotate(ax, lb, off, leader=off not in (lb.offset, *_BESIDE))
            if best is not None:
                taken.append(best[2])


_HALO = [matplotlib.patheffects.withStroke(linewidth=2.0, foreground="white")]


def _annotate(ax: Any, lb: _Label, off: tuple[float, float], leader: bool = False) -> Any:
    kw: dict[str, Any] = {}
    if leader:
        kw["arrowprops"] = {"arrowstyle": "-", "color": lb.color, "linewidth": 0.5, "alpha": 0.6}
    ann = ax.annotate(
        lb.text,
        (lb.x, lb.y),
        xytext=off,
        textcoords="offset points",
        fontsize=6.5 if lb.bold else 6,
        fontweight="bold" if lb.bold else "normal",
        color=lb.color,
        ha="left" if off[0] >= 0 else "right",
        path_effects=_HALO,  # readable where it crosses a line or a whisker
        **kw,
    )
    ann.set_in_layout(False)
    return ann


def _label_box(ax: Any, lb: _Label, off: tuple[float, float], renderer: Any) -> Any:
    """The box (display units) ``lb`` takes at ``off``, measured on a text drawn nowhere."""
    ann = _annotate(ax, lb, off)
    ann.update_positions(renderer)  # the text's place from the point and the offset
    box = matplotlib.text.Text.get_window_extent(ann, renderer)
    ann.remove()
    return box


#: Tick labels of a log axis at least this many font sizes apart (centre to centre).
_LABEL_SPACING = 1.4


#: The minor ticks of a log axis labelled (their mantissas), the richest set whose labels clear
#: each other and the major ticks' first.
_MINOR_SETS = ((2, 3, 4, 5, 6, 7, 8, 9), (2, 3, 5, 7), (2, 5), (3,), ())


class _PlainLogLabels(matplotlib.ticker.Formatter):
    """Log-axis tick labels as plain numbers (0.06, not 6×10⁻²), none overlapping another.

    Every major tick is labelled. The minor ticks at 2..9 times a power of ten are labelled by
    the first set of ``_MINOR_SETS`` whose labels, with the major ticks', all lie
    ``_LABEL_SPACING`` font sizes apart along the axis, the same set in every decade (at 8 pt on
    the closed-loop panel: every one on a tenth of a decade, 2, 3, 5 and 7 on two decades); other
    minor ticks (matplotlib's on an axis narrower than a decade) from the lowest up, each where
    it clears the labels kept before it."""

    def __init__(self, minor: bool, fontsize: float) -> None:
        self.minor = minor
        self.fontsize = fontsize

    def __call__(self, x: float, pos: int | None = None) -> str:
        return f"{x:g}"

    def format_ticks(self, values: Any) -> list[str]:
        values = list(values)
        if not self.minor or not values:
            return [self(v) for v in values]
        axis = self.axis
        assert axis is not None
        lo, hi = sorted(axis.get_view_interval())
        shown = [k for k, v in enumerate(values) if lo <= v <= hi]
        where = dict(zip(shown, _points_along(axis, [values[k] for k in shown]), strict=True))
        majors = [v for v in axis.get_majorticklocs() if lo <= v <= hi]
        kept = list(_points_along(axis, majors))
        gap = _LABEL_SPACING * self.fontsize
        if axis.axis_name == "x":  # labels side by side: as wide as their text
            gap *= 0.6 * max(len(self(v)) for v in values)
        mantissas = {k: round(values[k] / 10.0 ** math.floor(math.log10(values[k])), 6) for k in shown}
        if all(m in range(2, 10) for m in mantissas.values()):
            for subset in _MINOR_SETS:
                chosen = {k for k, m in mantissas.items() if m in subset}
                points = sorted(kept + [where[k] for k in chosen])
                if all(b - a >= gap for a, b in itertools.pairwise(points)):
                    break
        else:
            chosen = set()
            for k in shown:
                if all(abs(where[k] - p) >= gap for p in kept):
                    kept.append(where[k])
                    chosen.add(k)
        return [self(v) if k in chosen else "" for k, v in enumerate(values)]


def _points_along(axis: Any, values: Sequence[float]) -> np.ndarray:
    """Where ``values`` sit along ``axis`` (points from its low end, as drawn now)."""
    scale = axis.get_transform()
    lo, hi = sorted(axis.get_view_interval())
    s = scale.transform(np.asarray(values, dtype=float))
    s_lo, s_hi = scale.transform(np.array([lo, hi]))
    bbox = axis.axes.bbox
    length = (bbox.width if axis.axis_name == "x" else bbox.height) * 72.0 / axis.figure.dpi
    return (s - s_lo) / (s_hi - s_lo) * length


def _plain_log_ticks(ax: Any, axis: str, fontsize: float = 8.0) -> None:
    """Log-axis tick labels as plain numbers, as many as fit without overlapping
    (:class:`_PlainLogLabels`)."""
    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_formatter(_PlainLogLabels(minor=False, fontsize=fontsize))
    target.set_minor_formatter(_PlainLogLabels(minor=True, fontsize=fontsize))
    ax.tick_params(axis=axis, which="minor", labelsize=fontsize)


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
    values: list[_Label] = []
    failures: list[_Label] = []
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
            values += _value_labels(x, y, list(g["value"]), color)
        for xm, ym, rate in zip(x, y, g["failure_rate"].to_numpy(float), strict=True):
            if rate > 0:
                failures.append(_Label(f"{rate:.0%} failed", xm, ym, color, (4, -9), bold=True))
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
    _place_labels(fig, [(ax, failures + values)], points, texts)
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
    values: list[list[_Label]] = [[] for _ in rms]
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
                values[j] += _value_labels(list(t), list(y), list(g["value"]), color)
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
        _plain_log_ticks(ax, "y")
    _legend_n(fig, handles, labels, 3)
    _place_labels(fig, [(axes[0, j], values[j]) for j in range(len(rms))], points)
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
