"""``nmpcbench report DIR``: the report of one results folder, as Markdown, PDF and PNG figures.

The last stage of the pipeline: it reads the folder through :mod:`benchmarks.store` and the paper's
figures (:file:`paper_figures.toml`), and writes ``DIR/report.md``, ``DIR/report.pdf`` and
``DIR/figures/*.png``. It never imports a solver backend, CasADi or numba. One module per section:
:mod:`~benchmarks.report.header` (the run and its completeness), :mod:`~benchmarks.report.verdict`
(one line per claim of the paper), :mod:`~benchmarks.report.tables` (the paper's tables beside the
measured ones), :mod:`~benchmarks.report.settings`, :mod:`~benchmarks.report.figures` and
:mod:`~benchmarks.report.limitations`; :mod:`~benchmarks.report.document` puts them together
without drawing, :mod:`~benchmarks.report.draw` draws the figures (:mod:`~benchmarks.report.plots`)
in worker processes while :mod:`~benchmarks.report.pdf` typesets the Markdown. The report is written aside and swapped in
whole (:mod:`~benchmarks.report.publish`). The same folder gives the same report, apart from the
line that dates the report itself.
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from pathlib import Path

from benchmarks.report.publish import FIGURES_DIR, REPORT_MD, REPORT_PDF

__all__ = ["FIGURES_DIR", "REPORT_MD", "REPORT_PDF", "command", "read_precision", "write_report"]


def write_report(
    folder: Path,
    now: dt.datetime | None = None,
    jobs: int | None = None,
    precision_from: Path | None = None,
) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.pdf`` and ``figures/`` into ``folder``; return both paths.
    ``precision_from``: a work-precision study whose equal-accuracy lines the verdict carries.

    Raises :class:`~solvers.errors.ResultsError` (one line) if ``folder`` is not a results folder,
    or ``precision_from`` not a study of the same commit and machine. Until the new report is
    complete the previous one stays as it was.
    """
    from benchmarks.report import draw
    from benchmarks.store import ResultsFolder

    store = ResultsFolder(folder)
    store.read_meta()  # what is not a results folder is one line, before any worker starts
    pool = draw.prepare(jobs)  # its workers import matplotlib while this process reads
    try:
        return _write(store, now, jobs, precision_from, pool)
    finally:
        if pool is not None:  # shut down by the drawing already, unless the report failed first
            pool.shutdown(wait=False, cancel_futures=True)


def _write(store, now: dt.datetime | None, jobs: int | None, precision_from: Path | None, pool):
    """:func:`write_report` of the results folder ``store``, its figures drawn in ``pool`` (or as
    ``jobs`` says, without one)."""
    from benchmarks.report import draw, publish
    from benchmarks.report.document import build
    from benchmarks.report.pdf import markdown_to_pdf
    from solvers.errors import ResultsError

    results = store.read()
    precision = read_precision(results, precision_from)
    now = now or dt.datetime.now().astimezone()
    doc = build(results, now.strftime("%Y-%m-%d %H:%M %Z").strip(), precision=precision)
    try:
        with publish.aside(results.path) as tmp:
            # the figures are drawn in worker processes while this process typesets the PDF,
            # which waits for each figure where it comes
            drawing = draw.start(doc.figures, tmp, jobs, pool)
            try:
                (tmp / REPORT_MD).write_text(doc.markdown, encoding="utf-8")
                title = f"nmpcbench report: {results.path.name}"
                try:
                    markdown_to_pdf(
                        doc.markdown, tmp, tmp / REPORT_PDF, title=title, wait=drawing.wait_for
                    )
                except (ValueError, RuntimeError) as e:  # fpdf2 refusing a layout: one line
                    if drawing.raised(e):  # the drawing failed: its own error, as it is
                        raise
                    raise ResultsError(
                        f"{results.path}: typesetting {REPORT_PDF} failed "
                        f"({type(e).__name__}: {e}); the previous report is unchanged"
                    ) from None
                drawing.finish()
            except BaseException:
                drawing.stop()
                raise
            publish.swap_in(tmp, results.path)
    except OSError as e:  # a read-only folder, a full disk: the previous report stays
        where = f" {e.filename}" if e.filename else ""
        raise ResultsError(f"{results.path}: writing{where} failed ({e.strerror or e})") from None
    return results.path / REPORT_MD, results.path / REPORT_PDF


def read_precision(results, path: Path | None):
    """The work-precision study at ``path`` for the report of ``results`` (None without a path).

    Raises :class:`~solvers.errors.ResultsError`: not a results folder, no replayed steps, or
    another commit or CPU than ``results`` (its ratios would not be this run's).
    """
    if path is None:
        return None
    from benchmarks.store import ResultsFolder
    from solvers.errors import ResultsError

    study = ResultsFolder(path).read()
    if "mode" not in study.steps or not (study.steps["mode"] == "replay").any():
        raise ResultsError(
            f"--precision-from {path}: no replayed steps (make it with run --precision)"
        )
    for what, ours, theirs in (
        ("git commit", results.meta.git_commit, study.meta.git_commit),
        ("CPU", results.meta.machine.get("cpu"), study.meta.machine.get("cpu")),
    ):
        if ours != theirs:
            raise ResultsError(
                f"--precision-from {path}: its {what} is {theirs}, this run's {ours}: the "
                "equal-accuracy lines must come from the same commit and machine"
            )
    return study


def command(args: argparse.Namespace) -> int:
    """``nmpcbench report DIR``; Ctrl-C leaves the previous report and exits with status 130."""
    folder = Path(args.dir)
    if getattr(args, "print_markdown", False):
        from benchmarks.report.document import build
        from benchmarks.store import ResultsFolder

        now = dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z").strip()
        results = ResultsFolder(folder).read()
        precision = read_precision(results, _precision_path(args))
        print(build(results, now, precision=precision).markdown, end="")
        return 0
    try:
        md_path, pdf_path = write_report(
            folder, jobs=getattr(args, "jobs", None), precision_from=_precision_path(args)
        )
    except KeyboardInterrupt:
        if (folder / REPORT_MD).exists():
            print(
                f"nmpcbench: interrupted; the previous report in {folder} is unchanged",
                file=sys.stderr,
            )
        else:
            print(f"nmpcbench: interrupted; no report written in {folder}", file=sys.stderr)
        return 130
    n_fig = len(list((md_path.parent / FIGURES_DIR).glob("*.png")))
    print(f"report: {md_path}")
    print(f"report: {pdf_path} ({n_fig} figures in {md_path.parent / FIGURES_DIR})")
    return 0


def _precision_path(args: argparse.Namespace) -> Path | None:
    given = getattr(args, "precision_from", None)
    return Path(given) if given else None
