"""The report's trajectory figures, drawn with matplotlib's Agg backend from the rows of one
scenario (and one settings key) of ``steps.csv``: the robot's path in the plane (every solver,
then each alone beside the reference), its states, inputs and tracking errors against time, and
any model's signals against time. As :mod:`benchmarks.report.plots`: one PNG each, one colour and
line style per solver, the legend above the axes, every axis labelled with its unit; only
:mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.canvas import legend as _legend
from benchmarks.report.canvas import line_kw as _line_kw
from benchmarks.report.canvas import new_figure as _new
from benchmarks.report.canvas import present as _present
from benchmarks.report.canvas import save as _save
from benchmarks.report.names import display_name
from benchmarks.report.style import LIMIT_STYLE, REFERENCE_STYLE, solver_style


def _reference(steps: pd.DataFrame, order: Sequence[str]) -> pd.DataFrame:
    """The reference rows of the first solver (every solver tracks the same reference)."""
    first = _present(steps, order)[0]
    return steps[steps["solver"] == first].sort_values("step")


def path_plane(steps: pd.DataFrame, order: Sequence[str], path: Path) -> None:
    """Reference and closed-loop paths in the x-y plane: every solver in the first panel, then
    one panel per solver with the reference alone beside it (solvers that reach the same optimum
    draw the same path, which one panel would show as one line), on the same axes throughout."""
    solvers = _present(steps, order)
    ref = _reference(steps, order)
    n = len(solvers) + (len(solvers) > 1)
    rows, cols, size = (1, 1, (6.4, 5.0)) if n == 1 else _grid(n, _plane_aspect(steps, ref))
    fig, axes = _new(rows, cols, size, sharex=True, sharey=True)
    panels = [(axes.flat[0], solvers)]
    if n > 1:
        panels += [(ax, [s]) for ax, s in zip(axes.flat[1:], solvers, strict=False)]
    handles: list[Any] = []
    labels: list[str] = []
    for ax, drawn in panels:
        h = ax.plot(ref["x_ref"], ref["y_ref"], **REFERENCE_STYLE)[0]
        if not handles:
            handles.append(h)
            labels.append("reference")
        for solver in drawn:
            d = steps[steps["solver"] == solver].sort_values("step")
            h = ax.plot(d["x"], d["y"], **_line_kw(solver))[0]
            if display_name(solver) not in labels:
                handles.append(h)
                labels.append(display_name(solver))
            ax.plot(
                d["x"].iloc[0],
                d["y"].iloc[0],
                marker="o",
                color=solver_style(solver)["color"],
                markersize=4,
            )
        if n > 1:
            title = "every solver" if len(drawn) > 1 else display_name(drawn[0])
            ax.set_title(title, fontsize=8.5)
        # one panel fits its limits to the plane; shared panels keep the limits, fit the boxes
        ax.set_aspect("equal", adjustable="datalim" if n == 1 else "box")
    for j in range(cols):  # the lowest panel of each column carries the x axis
        last = (n - 1 - j) // cols * cols + j
        axes.flat[last].set_xlabel("x (m)")
        axes.flat[last].xaxis.set_tick_params(labelbottom=True)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)")
    _legend(fig, handles, labels)
    _save(fig, path)


#: The small multiples of :func:`path_plane`: the figure's width (in), the width over height it
#: is given as near as the grid allows (that of the PDF's room for a figure), and the height (in)
#: of a panel's title and axis labels.
_PATHS_WIDTH, _PATHS_ASPECT, _PANEL_TEXT = 9.6, 1.6, 0.55


def _plane_aspect(steps: pd.DataFrame, ref: pd.DataFrame) -> float:
    """Height over width of the part of the plane the paths and the reference cover."""
    xs = pd.concat([steps["x"], ref["x_ref"]]).to_numpy(dtype=float)
    ys = pd.concat([steps["y"], ref["y_ref"]]).to_numpy(dtype=float)
    dx, dy = np.nanmax(xs) - np.nanmin(xs), np.nanmax(ys) - np.nanmin(ys)
    return float(np.clip(dy / dx, 0.2, 5.0)) if dx > 0 and dy > 0 else 1.0


def _grid(n: int, aspect: float) -> tuple[int, int, tuple[float, float]]:
    """Rows, columns and size (in) of ``n`` panels of a plane ``aspect`` high over wide: of the
    grids whose last row is at least half full, the one that brings the figure nearest
    ``_PATHS_ASPECT``."""

    def shape(cols: int) -> tuple[int, int, tuple[float, float]]:
        rows = -(-n // cols)
        height = rows * (_PATHS_WIDTH / cols * aspect + _PANEL_TEXT) + 0.6  # and the legend
        return rows, cols, (_PATHS_WIDTH, height)

    return min(
        (shape(c) for c in range(1, n + 1) if 2 * (-(-n // c) * c - n) <= c),
        key=lambda g: abs(math.log(g[2][0] / g[2][1] / _PATHS_ASPECT)),
    )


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
        for solver in _present(steps, order):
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
        for solver in _present(steps, order):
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
        for solver in _present(steps, order):
            d = steps[steps["solver"] == solver].sort_values("step")
            h = ax.plot(d["t"], d[col] - d[col + "_ref"], **_line_kw(solver))[0]
            if k == 0:
                handles.append(h)
                labels.append(display_name(solver))
        ax.set_ylabel(f"e{_STATE_LABELS[col]} ({_STATE_UNITS[col]})")
    axes[-1, 0].set_xlabel("time t (s)")
    _legend(fig, handles, labels)
    _save(fig, path)


#: At most this many panels one above the other in :func:`time_panels`; more take more columns.
_PANEL_ROWS = 6


def time_panels(
    steps: pd.DataFrame,
    order: Sequence[str],
    path: Path,
    panels: Sequence[tuple[str, str, str]] = (),
) -> None:
    """Signals of any model against time, one panel each, in columns of at most
    :data:`_PANEL_ROWS`: ``panels`` lists ``(column, axis label, kind)``, ``kind`` ``state`` (with
    its reference ``<column>_ref``), ``input`` (held over each sampling interval) or ``error``
    (the state minus its reference)."""
    n = max(len(panels), 1)
    cols = -(-n // _PANEL_ROWS)
    rows = -(-n // cols)
    width = 4.6 if cols <= 2 else 3.2  # a large model's many columns, narrower
    fig, axes = _new(rows, cols, (width * cols + 1.2, 1.7 * rows + 1.0), sharex=True)
    ref = _reference(steps, order)
    handles: list[Any] = []
    labels: list[str] = []
    for k, (col, label, kind) in enumerate(panels):
        ax = axes[k % rows, k // rows]
        if kind == "state" and col + "_ref" in ref:
            h = ax.plot(ref["t"], ref[col + "_ref"], **REFERENCE_STYLE)[0]
            if "reference" not in labels:
                handles.append(h)
                labels.append("reference")
        if kind == "error":
            ax.axhline(0.0, color="0.6", linewidth=0.7)
        for solver in _present(steps, order):
            d = steps[steps["solver"] == solver].sort_values("step")
            if kind == "input":
                h = ax.step(d["t"], d[col], where="post", **_line_kw(solver))[0]
            elif kind == "error":
                h = ax.plot(d["t"], d[col] - d[col + "_ref"], **_line_kw(solver))[0]
            else:
                h = ax.plot(d["t"], d[col], **_line_kw(solver))[0]
            if display_name(solver) not in labels:
                handles.append(h)
                labels.append(display_name(solver))
        ax.set_ylabel(label)
    for j in range(cols):  # the lowest panel of each column carries the time axis
        last = min(rows, n - j * rows) - 1
        axes[last, j].set_xlabel("time t (s)")
        axes[last, j].xaxis.set_tick_params(labelbottom=True)
        for i in range(last + 1, rows):
            axes[i, j].set_visible(False)
    _legend(fig, handles, labels)
    _save(fig, path)
