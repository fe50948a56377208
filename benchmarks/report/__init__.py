"""``nmpcbench report DIR``: the report of one results folder, as Markdown, PDF and PNG figures.

The last stage of the pipeline: it reads the folder through :mod:`benchmarks.store` and the paper's
figures (:file:`paper_figures.toml`), and writes ``DIR/report.md``, ``DIR/report.pdf`` and
``DIR/figures/*.png``. It never imports a solver backend, CasADi or numba. One module per section:
:mod:`~benchmarks.report.header` (the run and its completeness), :mod:`~benchmarks.report.verdict`
(one line per claim of the paper), :mod:`~benchmarks.report.tables` (the paper's tables beside the
measured ones), :mod:`~benchmarks.report.settings`, :mod:`~benchmarks.report.figures` and
:mod:`~benchmarks.report.limitations`; :mod:`~benchmarks.report.document` puts them together
without drawing, :mod:`~benchmarks.report.draw` draws the figures (:mod:`~benchmarks.report.plots`)
and :mod:`~benchmarks.report.pdf` typesets the Markdown. The report is written aside and swapped in
whole (:mod:`~benchmarks.report.publish`). The same folder gives the same report, apart from the
line that dates the report itself.
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from pathlib import Path

REPORT_MD = "report.md"
REPORT_PDF = "report.pdf"
FIGURES_DIR = "figures"


def write_report(
    folder: Path, now: dt.datetime | None = None, jobs: int | None = None
) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.pdf`` and ``figures/`` into ``folder``; return both paths.

    Raises :class:`~solvers.errors.ResultsError` (one line) if ``folder`` is not a results folder.
    Until the new report is complete the previous one stays as it was.
    """
    from benchmarks.report import draw, publish
    from benchmarks.report.document import build
    from benchmarks.report.pdf import markdown_to_pdf
    from benchmarks.store import ResultsFolder
    from solvers.errors import ResultsError

    results = ResultsFolder(folder).read()
    now = now or dt.datetime.now().astimezone()
    doc = build(results, now.strftime("%Y-%m-%d %H:%M %Z").strip())
    try:
        with publish.aside(results.path) as tmp:
            draw.draw_figures(doc.figures, tmp, jobs)
            (tmp / REPORT_MD).write_text(doc.markdown, encoding="utf-8")
            title = f"nmpcbench report: {results.path.name}"
            markdown_to_pdf(doc.markdown, tmp, tmp / REPORT_PDF, title=title)
            publish.swap_in(tmp, results.path)
    except OSError as e:  # a read-only folder, a full disk: the previous report stays
        where = f" {e.filename}" if e.filename else ""
        raise ResultsError(f"{results.path}: writing{where} failed ({e.strerror or e})") from None
    return results.path / REPORT_MD, results.path / REPORT_PDF


def command(args: argparse.Namespace) -> int:
    """``nmpcbench report DIR``; Ctrl-C leaves the previous report and exits with status 130."""
    folder = Path(args.dir)
    if getattr(args, "print_markdown", False):
        from benchmarks.report.document import build
        from benchmarks.store import ResultsFolder

        now = dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z").strip()
        print(build(ResultsFolder(folder).read(), now).markdown, end="")
        return 0
    try:
        md_path, pdf_path = write_report(folder, jobs=getattr(args, "jobs", None))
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
