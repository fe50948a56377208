"""What every figure looks like, without matplotlib: one colour and line style per solver, the
reference and limit lines, and the floor the suboptimality figure draws small values at.

The Markdown names these (the colour key of the figures section, the floor in a caption) and
:mod:`benchmarks.report.plots` draws with them, so both read the same values from here.
"""

from __future__ import annotations

import zlib
from typing import Any

#: The paper's three methods and nmpcbench's own peers keep these colours and styles in every figure.
FIXED_STYLES: dict[str, dict[str, Any]] = {
    "rcprop": {"color": "#d62728", "linestyle": "-", "marker": "o"},
    "ipopt": {"color": "#1f77b4", "linestyle": "--", "marker": "s"},
    "active_set": {"color": "#2ca02c", "linestyle": "-.", "marker": "^"},
    # nmpcbench's own peers: one colour each, so that no two of them share one in a figure
    "gauss_newton": {"color": "#ff7f0e", "linestyle": (0, (5, 1, 1, 1)), "marker": "P"},
    "rti": {"color": "#9467bd", "linestyle": ":", "marker": "X"},
    "fatrop": {"color": "#8c564b", "linestyle": (0, (3, 1, 1, 1, 1, 1)), "marker": "D"},
    "sqp": {"color": "#bcbd22", "linestyle": "-.", "marker": "v"},
    "gd": {"color": "#17becf", "linestyle": (0, (1, 1)), "marker": "*"},
    "nesterov": {"color": "#e377c2", "linestyle": (0, (5, 1, 1, 1)), "marker": "*"},
    "rprop": {"color": "#7f7f7f", "linestyle": ":", "marker": "o"},
    "irprop": {"color": "#393b79", "linestyle": (0, (1, 1)), "marker": "o"},
    "alpaqa": {"color": "#637939", "linestyle": (0, (3, 1, 1, 1, 1, 1)), "marker": "v"},
}
_OTHER_COLORS = ["#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"]
_OTHER_LINESTYLES = [":", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 1))]
_OTHER_MARKERS = ["D", "v", "P", "X", "*"]

REFERENCE_STYLE = {"color": "black", "linestyle": (0, (2, 2)), "linewidth": 1.0}
LIMIT_STYLE = {"color": "0.35", "linestyle": (0, (6, 3)), "linewidth": 0.9}

#: Suboptimality (a fraction) at or below this is drawn at this floor: a log axis has no zero.
#: The figure's caption states it. (step_table.REF_COST_FLOOR is another quantity: the floor of
#: the suboptimality's denominator.)
SUBOPT_FLOOR = 1e-9


def solver_style(solver: str) -> dict[str, Any]:
    """Colour, line style and marker of ``solver``: fixed for the paper's three and the built-in
    peers, else from its name.

    A hash of the name (not its position in the run) picks the style, so one solver looks the same
    in every report whatever else ran beside it.
    """
    if solver in FIXED_STYLES:
        return dict(FIXED_STYLES[solver])
    h = zlib.crc32(solver.encode())
    return {
        "color": _OTHER_COLORS[h % len(_OTHER_COLORS)],
        "linestyle": _OTHER_LINESTYLES[(h // 7) % len(_OTHER_LINESTYLES)],
        "marker": _OTHER_MARKERS[(h // 31) % len(_OTHER_MARKERS)],
    }
