"""The seed-study figure, drawn with matplotlib's Agg backend: the RMS distribution per solver.

Each function takes a table of :func:`benchmarks.report.robust.seeds.study_table` (one row per
run), writes one PNG and returns nothing; :mod:`benchmarks.report.robust_section` decides names and
captions. Colours are each solver's (:func:`benchmarks.report.style.solver_style`). Only
:mod:`benchmarks.report.draw` imports this module (and matplotlib).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.report.canvas import new_figure as _new
from benchmarks.report.canvas import save as _save
from benchmarks.report.names import display_name
from benchmarks.report.style import solver_style

#: The drawers of this module (:func:`benchmarks.report.draw.draw_one` looks a figure's up here).
DRAWERS = ("rms_distribution",)
#: Horizontal spread of a box's points (a fraction of the box spacing), fixed per seed so a
#: figure is the same twice.
_JITTER = 0.18


def rms_distribution(
    table: pd.DataFrame, order: Sequence[str], path: Path, ylabel: str = "RMS error"
) -> None:
    """One box per solver of ``order`` in ``table`` (quartiles, median line, whiskers to 1.5
    IQR) with every run a point over it (a failed run a cross), the mean a white diamond; a log
    axis where the values span more than a decade."""
    solvers = [s for s in order if (table["solver"] == s).any()]
    fig, axes = _new(1, 1, (1.6 + 1.1 * max(len(solvers), 1), 3.4))
    ax = axes[0, 0]
    values = [table.loc[table["solver"] == s, "rms"].to_numpy(float) for s in solvers]
    values = [v[np.isfinite(v)] for v in values]
    positions = np.arange(1, len(solvers) + 1)
    boxes = ax.boxplot(
        values,
        positions=positions,
        widths=0.55,
        showfliers=False,
        patch_artist=True,
        medianprops={"color": "black", "linewidth": 1.4},
    )
    for patch, s in zip(boxes["boxes"], solvers):
        patch.set_facecolor(solver_style(s)["color"])
        patch.set_alpha(0.35)
    for x, s in zip(positions, solvers):
        d = table[(table["solver"] == s) & np.isfinite(table["rms"].astype(float))]
        seeds = d["seed"].to_numpy(int)
        dx = _JITTER * (((seeds * 0.6180339887) % 1.0) - 0.5) * 2
        color = solver_style(s)["color"]
        ok = ~d["failed"].to_numpy(bool)
        ax.scatter(x + dx[ok], d["rms"].to_numpy(float)[ok], s=10, color=color, zorder=3)
        bad = d["rms"].to_numpy(float)[~ok]
        ax.scatter(x + dx[~ok], bad, s=22, color=color, marker="x", zorder=3)
        if len(d):
            mean = [d["rms"].astype(float).mean()]
            ax.scatter([x], mean, s=30, marker="D", color="white", edgecolors="black", zorder=4)
    finite = np.concatenate(values) if values else np.array([])
    if len(finite) and finite.min() > 0 and finite.max() / finite.min() > 10:
        ax.set_yscale("log")
    ax.set_xticks(positions, [display_name(s) for s in solvers], fontsize=8)
    ax.set_ylabel(ylabel, fontsize=9)
    _save(fig, path)
