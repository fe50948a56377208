"""The report's drawing step: every figure of section 5 into PNG files, in worker processes, while
the PDF is typeset.

The figures are independent and drawing them is the slowest part of a report, so several are
drawn by a pool of worker processes (:func:`figure_pool`, which die with the command); a few are
drawn in this process. The pool is forked where the platform allows it, from this process's main
thread before any other thread starts, and as the report begins (:func:`prepare`): its workers
import matplotlib while this process reads the results. :func:`start` runs the drawing from a
thread, so that this process typesets the PDF meanwhile (one core would otherwise sit idle through
the typesetting), waiting for each figure only when the PDF reaches it (:meth:`Drawing.wait_for`).
Each figure is written aside and renamed into place, so a figure that exists is whole.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

from benchmarks.report.figures import Figure
from benchmarks.report.publish import FIGURES_DIR

#: Fewer figures than this are drawn in this process (a pool costs a second to start).
_POOL_FROM = 4


def pool_size(workers: int | None, n_figures: int) -> int:
    """How many worker processes draw ``n_figures`` figures when asked for ``workers`` (default:
    one per core); 0: they are drawn in this process."""
    n = min(workers or os.cpu_count() or 1, n_figures)
    return n if n > 1 and n_figures >= _POOL_FROM else 0


def draw_figures(
    figures: list[Figure],
    folder: Path,
    workers: int | ProcessPoolExecutor | None = None,
    stop: threading.Event | None = None,
) -> None:
    """Draw ``figures`` into ``folder`` (each to ``folder / figure.rel``), in order, in
    ``workers`` processes (a count, default one per core, 1: in this process; or a pool already
    started, which is left running); once ``stop`` is set, no further figure is started."""
    (folder / FIGURES_DIR).mkdir(parents=True, exist_ok=True)
    jobs = [(f, folder / f.rel) for f in figures]
    stopped = stop.is_set if stop is not None else lambda: False
    pool = workers if isinstance(workers, ProcessPoolExecutor) else None
    if pool is None and not (size := pool_size(workers, len(jobs))):
        for job in jobs:
            if stopped():
                return
            draw_one(job)
        return
    own = pool is None
    pool = pool or figure_pool(size)
    futures = [pool.submit(draw_one, job) for job in jobs]
    try:
        for f in futures:
            while not f.done():
                if stopped():
                    return
                time.sleep(0.01)
            f.result()
    finally:
        for f in futures:
            f.cancel()
        if own:
            pool.shutdown(wait=True)


def figure_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` drawing processes, started now (each imports the drawing modules first, while
    this process goes on): forked where the platform allows it, else spawned. Call it from the main
    thread before other threads start, so that nothing is forked halfway through another thread's
    work."""
    from benchmarks import workers as w

    if not w.can_fork():
        return w.spawn_pool(workers)
    pool = w.fork_pool(workers, prepare=_import_drawing)
    w.start_forked(pool)  # forks the workers now, in this thread, not in the drawing thread
    return pool


def _import_drawing() -> None:
    from benchmarks.report import plots, precision_plots  # noqa: F401 -- imported before drawing


def prepare(workers: int | None) -> ProcessPoolExecutor | None:
    """The drawing pool of a report started before its figures are known (:func:`start` takes
    it): its workers import matplotlib while this process reads the results. None where the
    figures will be drawn in this process (``workers`` = 1, or one core)."""
    size = pool_size(workers, _POOL_FROM)  # as for the fewest figures a pool draws
    return figure_pool(size) if size else None


def draw_one(job: tuple[Figure, Path]) -> None:
    """Draw one figure into its file (run in a worker process): written aside, then renamed."""
    from benchmarks.report import plots, precision_plots

    figure, path = job
    module = plots if hasattr(plots, figure.drawer) else precision_plots
    part = path.with_name(path.name + ".part")
    getattr(module, figure.drawer)(*figure.args, part, **figure.kwargs)
    os.replace(part, path)


class Drawing:
    """Figures being drawn by :func:`draw_figures` in a background thread (see :func:`start`)."""

    def __init__(
        self,
        figures: list[Figure],
        folder: Path,
        workers: int | None,
        pool: ProcessPoolExecutor | None = None,
    ) -> None:
        self._stop = threading.Event()
        if pool is None and (size := pool_size(workers, len(figures))):
            # started here, in the calling (main) thread, before the drawing thread
            pool = figure_pool(size)
        self._pool = pool  # shut down by finish() or stop()
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="nmpcbench-draw")
        # draw_figures is looked up when called, so that it can be replaced (tests do)
        self._future: Future = self._thread.submit(
            lambda: draw_figures(figures, folder, self._pool or 1, stop=self._stop)
        )

    def wait_for(self, path: Path) -> None:
        """Return once the figure ``path`` is drawn; raise what the drawing raised, if it failed
        first (or :class:`RuntimeError` if it ended without drawing ``path``)."""
        while not path.exists():
            if self._future.done():
                self._future.result()  # the drawing's own exception, if any
                if not path.exists():
                    raise RuntimeError(f"the drawing ended without {path.name}")
            time.sleep(0.005)

    def raised(self, error: BaseException) -> bool:
        """Whether ``error`` is the drawing's own failure (passed on by :meth:`wait_for`)."""
        return self._future.done() and self._future.exception() is error

    def finish(self) -> None:
        """Wait until every figure is drawn; raise what the drawing raised."""
        try:
            self._future.result()
        finally:
            self._thread.shutdown(wait=True)
            self._close_pool()

    def stop(self) -> None:
        """Start no further figure and wait for the drawing to end, whatever it raised."""
        self._stop.set()
        self._thread.shutdown(wait=True)
        self._close_pool()

    def _close_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def start(
    figures: list[Figure],
    folder: Path,
    workers: int | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> Drawing:
    """Start drawing ``figures`` into ``folder`` (as :func:`draw_figures`) and return at once; in
    ``pool`` (from :func:`prepare`, then shut down with the drawing) if given."""
    return Drawing(figures, folder, workers, pool)
