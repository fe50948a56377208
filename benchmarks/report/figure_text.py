"""Text set on the work-precision figures (:mod:`benchmarks.report.precision_plots`) so that
nothing overlaps: each rung's value beside its point, clear of the other values, of the figure's
own texts and of the markers (:func:`place_labels`, after a layout pass, so that the places are
measured where they are drawn), and log-axis tick labels as plain numbers, as many as fit
(:class:`PlainLogLabels`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib.patheffects
import matplotlib.text
import matplotlib.ticker
import numpy as np
from matplotlib.transforms import Bbox

from benchmarks.report import canvas

#: Points of one line closer than this (decades, on both axes) share one value label.
_NEAR_DECADES = 0.08


@dataclass
class Label:
    """A text to set beside the point ``(x, y)`` (data) by :func:`place_labels`, at
    ``offset`` (points) if it fits there."""

    text: str
    x: float
    y: float
    color: str
    offset: tuple[float, float] = (3.0, 3.0)
    bold: bool = False


def value_labels(
    xs: Sequence[float], ys: Sequence[float], values: Sequence[Any], color: str
) -> list[Label]:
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
    return [Label(", ".join(names), x, y, color) for x, y, names in groups]


#: Where a label may go beside its point (offsets in points; a label to the left of its point
#: ends there), tried in this order after its own offset: close beside the point first (the
#: last two clear a ringed default's marker), then further up or down, joined to it by a thin
#: line.
_BESIDE = [(3.0, 3.0), (3.0, -9.0), (-3.0, 3.0), (-3.0, -9.0), (7.0, -3.0), (-7.0, -3.0)]
_FURTHER = [(dx, dy) for k in range(1, 9) for dx in (3.0, -3.0) for dy in (3 + 7.0 * k, -9 - 7.0 * k)]


def place_labels(
    fig: Any,
    groups: Sequence[tuple[Any, Sequence[Label]]],
    points: Sequence[tuple[Any, float, float, float]],
    texts: Sequence[Any] = (),
) -> None:
    """Set each group's labels in its axes so that none overlaps another label, a text of
    ``texts`` or a marker of ``points`` (each ``(axes, x, y, radius in points)``), each inside
    its axes: at its own offset where it fits, else at the first place of ``_BESIDE`` and
    ``_FURTHER`` that does (where none does: the place it overlaps fewest).

    The figure is laid out first, as :func:`benchmarks.report.canvas.save` will draw it (the
    labels stay out of its layout), so that the places are measured where they will be drawn."""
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


def _annotate(ax: Any, lb: Label, off: tuple[float, float], leader: bool = False) -> Any:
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


def _label_box(ax: Any, lb: Label, off: tuple[float, float], renderer: Any) -> Any:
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


class PlainLogLabels(matplotlib.ticker.Formatter):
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


def plain_log_ticks(ax: Any, axis: str, fontsize: float = 8.0) -> None:
    """Log-axis tick labels as plain numbers, as many as fit without overlapping
    (:class:`PlainLogLabels`)."""
    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_formatter(PlainLogLabels(minor=False, fontsize=fontsize))
    target.set_minor_formatter(PlainLogLabels(minor=True, fontsize=fontsize))
    ax.tick_params(axis=axis, which="minor", labelsize=fontsize)
