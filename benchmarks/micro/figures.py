"""Where a report's drawing time goes: every figure of a results folder drawn in this process.

``python -m benchmarks.micro.figures RESULTS_DIR`` builds the folder's report (nothing written but
the PNGs, into a temporary folder), draws each figure ``--repeats`` times after one warm-up figure,
and prints per kind of figure (its drawing function) how many there are and their CPU seconds
(the median over the repeats of the kind's total), then the total. CPU time, not wall time: the
report draws in several processes, and what a figure costs is its CPU.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.report import draw
from benchmarks.report.document import build
from benchmarks.store import ResultsFolder


def figure_seconds(folder: Path, repeats: int) -> dict[str, tuple[int, float]]:
    """Per drawing function: ``(figures, median CPU seconds of drawing them all)``."""
    doc = build(ResultsFolder(folder).read(), "now")
    per: dict[str, list[list[float]]] = defaultdict(lambda: [[] for _ in range(repeats)])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        draw.draw_figures(doc.figures[:1], out, 1)  # imports and first-figure costs
        for r in range(repeats):
            for f in doc.figures:
                t0 = time.process_time()
                draw.draw_one((f, out / f.rel))
                per[f.drawer][r].append(time.process_time() - t0)
    return {k: (len(v[0]), float(np.median([sum(x) for x in v]))) for k, v in per.items()}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.micro.figures")
    parser.add_argument("folder", type=Path, help="a results folder (of nmpcbench run)")
    parser.add_argument("--repeats", type=int, default=3)
    a = parser.parse_args()
    rows = sorted(figure_seconds(a.folder, a.repeats).items(), key=lambda kv: -kv[1][1])
    print(f"{'drawing function':26s} {'figures':>7s} {'CPU s':>7s}")
    for name, (n, s) in rows:
        print(f"{name:26s} {n:7d} {s:7.2f}")
    print(f"{'total':26s} {sum(n for _, (n, _) in rows):7d} {sum(s for _, (_, s) in rows):7.2f}")


if __name__ == "__main__":
    main()
