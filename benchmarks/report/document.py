"""The report's text: every section in order, as Markdown, and the figures it embeds (not drawn).

``build`` is all a test of the report's content needs: it reads no file beyond what it is given
and draws nothing, so it takes milliseconds, not the seconds of the figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from benchmarks.report.figures import Figure, section_figures
from benchmarks.report.header import section_run, section_title
from benchmarks.report.hosts import section_hosts
from benchmarks.report.limitations import section_limitations
from benchmarks.report.model import Run, load_paper
from benchmarks.report.precision_section import section_precision
from benchmarks.report.robust_section import section_robust
from benchmarks.report.settings import section_settings
from benchmarks.report.summary_section import section_summary
from benchmarks.report.tables import section_tables
from benchmarks.report.verdict import section_verdict
from benchmarks.store import Results


@dataclass
class Document:
    """The report's Markdown and the figures it links, in order (``figures/<name>.png``)."""

    markdown: str
    figures: list[Figure]


def build(
    results: Results,
    generated: str,
    paper: dict[str, Any] | None = None,
    precision: Results | None = None,
) -> Document:
    """The report of ``results``, dated ``generated``: the summary, the verdict, the paper's
    tables beside the measured ones, the settings, the figures, the known limitations, and the
    run's provenance and measurement."""
    run = Run(results, paper or load_paper(), precision)
    figure_lines, figures = section_figures(run)
    precision_lines, precision_figures = section_precision(run, len(figures) + 1)
    robust_lines, robust_figures = section_robust(run, len(figures) + len(precision_figures) + 1)
    lines = [
        *section_title(run),
        *section_summary(run),
        *section_verdict(run),
        *section_tables(run),
        *section_settings(run),
        *figure_lines,
        *precision_lines,
        *robust_lines,
        *section_limitations(run),
        *section_run(run, generated),
        *section_hosts(run),
    ]
    return Document("\n".join(lines).rstrip() + "\n", figures + precision_figures + robust_figures)
