"""What every figure of the report shares: the Agg backend, a figure with its axes, the legend
above them, the solvers a table has, and the one drawing that writes the PNG (:func:`save`). Only
the drawing modules (:mod:`benchmarks.report.plots`, :mod:`benchmarks.report.trajectory_plots`,
:mod:`benchmarks.report.precision_plots` and the text they set, :mod:`benchmarks.report.figure_text`)
import it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullLocator
from PIL import Image

from benchmarks.report.style import solver_style

#: Pixels per inch of every PNG (a test may lower it: the same drawing, fewer pixels).
DPI = 150
#: A log axis spanning more decades than this has no minor ticks: ticks at 2..9 x 10^k of every
#: decade would crowd it (matplotlib itself drops them above ten decades), and creating and
#: laying out those tick objects is a large share of drawing such a figure.
_MINOR_TICKS_UP_TO_DECADES = 3
#: zlib level of the PNG files: faster to write than Pillow's default 6, for files barely larger.
_PNG_COMPRESS_LEVEL = 5


#: Wider lines underneath: where solvers' curves coincide (IPOPT and the active-set SQP solve the
#: same problem to the same optimum) each one still shows around the next.
_WIDTHS = {"rcprop": 2.4, "ipopt": 1.7}


def line_kw(solver: str) -> dict[str, Any]:
    s = solver_style(solver)
    return {"color": s["color"], "linestyle": s["linestyle"], "linewidth": _WIDTHS.get(solver, 1.2)}


def present(rows: Any, order: Sequence[str]) -> list[str]:
    """The solvers of ``order`` that have rows in ``rows`` (a table with a ``solver`` column), in
    that order."""
    have = set(rows["solver"])
    return [s for s in order if s in have]


def new_figure(nrows: int, ncols: int, size: tuple[float, float], **kw: Any) -> tuple[Any, Any]:
    fig, axes = plt.subplots(nrows, ncols, figsize=size, layout="constrained", squeeze=False, **kw)
    for ax in axes.flat:
        ax.grid(True, color="0.88", linewidth=0.6)
        ax.tick_params(labelsize=8)
    return fig, axes


def legend_columns(fig: Any, labels: Sequence[str], fontsize: float, most: int = 5) -> int:
    """The most legend columns (up to ``most``) that fit across ``fig``. matplotlib fills the
    columns top to bottom, each as wide as its widest entry: about 4.8 font sizes of handle and
    gaps, and half a font size a character."""
    width_pt = 0.95 * fig.get_figwidth() * 72.0
    for ncol in range(min(most, len(labels)), 1, -1):
        columns = np.array_split(np.array([len(s) for s in labels]), ncol)
        if fontsize * sum(4.8 + 0.5 * c.max() for c in columns) <= width_pt:
            return ncol
    return 1


def legend(fig: Any, handles: Sequence[Any], labels: Sequence[str]) -> None:
    fig.legend(
        handles,
        labels,
        loc="outside upper center",
        ncol=legend_columns(fig, labels, 8.5),
        fontsize=8.5,
        frameon=False,
    )


def wide_log_axes_without_minor_ticks(fig: Any) -> None:
    """No minor ticks on a log axis of more than ``_MINOR_TICKS_UP_TO_DECADES`` decades."""
    for ax in fig.axes:
        for axis, lims in ((ax.xaxis, ax.get_xlim), (ax.yaxis, ax.get_ylim)):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(lims())
            if lo > 0 and np.log10(hi / lo) > _MINOR_TICKS_UP_TO_DECADES:
                axis.set_minor_locator(NullLocator())


def save(fig: Any, path: Path) -> None:
    """Draw ``fig`` once and write its pixels as an RGB PNG.

    The same pixels as ``fig.savefig(path, dpi=DPI)``, for less work: with a layout engine,
    savefig draws the figure twice (a dry run for the layout, then the drawing), where one drawing
    lays it out and draws it; and the figure is opaque, so its alpha channel is dropped (a smaller
    file, and no alpha mask in the PDF). Wide log axes lose their minor ticks first
    (:func:`wide_log_axes_without_minor_ticks`)."""
    wide_log_axes_without_minor_ticks(fig)
    fig.set_dpi(DPI)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    if not (rgba[..., 3] == 255).all():  # never with the white figures drawn here
        raise ValueError(f"{path.name}: the figure is not opaque")
    Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(
        path, format="png", compress_level=_PNG_COMPRESS_LEVEL
    )
