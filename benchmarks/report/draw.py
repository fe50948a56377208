"""The report's drawing step: every figure of section 5 into PNG files, in worker processes.

The figures are independent and drawing them is the slowest part of a report, so several are
drawn by a pool of spawned workers (:func:`benchmarks.workers.spawn_pool`, which die with the
command); a few are drawn in this process.
"""

from __future__ import annotations

import os
from pathlib import Path

from benchmarks.report import FIGURES_DIR
from benchmarks.report.figures import Figure

#: Fewer figures than this are drawn in this process (a pool costs a second to start).
_POOL_FROM = 4


def draw_figures(figures: list[Figure], folder: Path, workers: int | None = None) -> None:
    """Draw ``figures`` into ``folder`` (each to ``folder / figure.rel``), in ``workers`` processes
    (default: one per core; 1: in this process)."""
    (folder / FIGURES_DIR).mkdir(parents=True, exist_ok=True)
    jobs = [(f, folder / f.rel) for f in figures]
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    if workers <= 1 or len(jobs) < _POOL_FROM:
        for job in jobs:
            draw_one(job)
        return
    from benchmarks.workers import spawn_pool

    with spawn_pool(workers) as pool:
        list(pool.map(draw_one, jobs))


def draw_one(job: tuple[Figure, Path]) -> None:
    """Draw one figure into its file (run in a worker process)."""
    from benchmarks.report import plots, precision_plots

    figure, path = job
    module = plots if hasattr(plots, figure.drawer) else precision_plots
    getattr(module, figure.drawer)(*figure.args, path, **figure.kwargs)
