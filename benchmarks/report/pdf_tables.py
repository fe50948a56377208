"""The report's tables typeset in the PDF (:mod:`benchmarks.report.pdf`): each column as wide
as its widest unbreakable run at least, so that a cell's line breaks only between words and never
inside a value (:func:`keep_together`), the font smaller and then the table in parts, each with
the first column, where the page is too narrow for that; and the line count of a text, which the
PDF's keep-with-next rule measures blocks by.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from fpdf import FPDF
from fpdf.fonts import FontFace


class Cell(Protocol):
    """A table cell's text: as fpdf2 markup and as plain text (:class:`~benchmarks.report.pdf.Inline`)."""

    markup: str
    plain: str


@dataclass(frozen=True)
class TableLayout:
    """How :func:`table_layout` sets a table: the font ``size`` (pt) and the ``parts``, each
    ``(columns, widths in mm)``."""

    size: float
    parts: tuple[tuple[list[int], list[float]], ...]


def count_lines(pdf: FPDF, texts: tuple[str, str], width: float, size: float, bold: bool) -> int:
    """How many lines ``texts`` (markup, plain) takes set ``width`` wide (mm) in the font
    ``size``: its words filled onto lines as fpdf2 fills them, measured in bold when ``bold`` or
    when any of the text is bold (so that a mixed text errs towards one line more)."""
    markup, plain = texts
    pdf.set_font("Sans", "B" if bold or "**" in markup else "", size)
    space = pdf.get_string_width(" ")
    n, line = 1, 0.0
    for word in plain.split(" "):
        w = pdf.get_string_width(word)
        if line and line + space + w > width:
            n, line = n + 1, w
        else:
            line = line + space + w if line else w
    return n


#: The longest table cell typeset whole (about a third of a page in a narrow column).
_CELL_CHARS = 1200
#: A table column is this wide (mm) at least, and at most unless a run in it is wider.
_NARROWEST, _WIDEST = 12.0, 70.0
#: A cell's padding (mm): top and bottom, left and right.
_PAD_Y, _PAD_X = 0.8, 1.0
#: Room (mm) beside a cell's text: its padding and a margin for rounding.
_ROOM = 3.0
_NBSP = "\u00a0"
#: A run of words held together longer than this (characters) breaks at its spaces again.
_LONGEST_RUN = 20


def keep_together(text: str) -> str:
    """``text`` with a no-break space wherever a table cell's line must not break: next to a
    word with a digit (a number keeps its unit: "3.5e-10 %", "480 of 480"), next to a lone
    symbol ("P = 50 s", "time / step") and inside square brackets (an interval's two ends); a
    line may still break before an opening bracket or parenthesis. A run held together that is
    longer than ``_LONGEST_RUN`` characters is a list, not one value: it may break after its
    commas ("x 0.0702 m, / y 0.0506 m"), and an item still that long at any of its spaces."""
    words = text.split(" ")
    runs = [[words[0]]]
    depth = words[0].count("[") - words[0].count("]")
    for prev, word in itertools.pairwise(words):
        starts_group = word.startswith(("[", "("))
        if depth > 0 or (not starts_group and (_sticky(prev) or _sticky(word))):
            runs[-1].append(word)
        else:
            runs.append([word])
        depth += word.count("[") - word.count("]")
    return " ".join(_held(r) if len(" ".join(r)) <= _LONGEST_RUN else _items(r) for r in runs)


def _held(words: Sequence[str]) -> str:
    return _NBSP.join(words)


def _items(words: Sequence[str]) -> str:
    """A long run's words held together item by item, an item ending at a comma."""
    items: list[list[str]] = [[]]
    for w in words:
        items[-1].append(w)
        if w.endswith(","):
            items.append([])
    return " ".join(
        _held(i) if len(" ".join(i)) <= _LONGEST_RUN else " ".join(i) for i in items if i
    )


def _sticky(word: str) -> bool:
    """A word that holds on to its neighbours: one with a digit, or a symbol alone."""
    return any(c.isdigit() for c in word) or not any(c.isalnum() for c in word)


def _cell_texts(cell: Cell) -> tuple[str, str]:
    """A cell's ``(markup, plain)`` as set in a table: cut if huge, runs held together."""
    if len(cell.plain) > _CELL_CHARS:
        cut = cell.plain[:_CELL_CHARS] + " ..."
        return cut, cut
    return keep_together(cell.markup), keep_together(cell.plain)


#: The smallest font (pt) a table is set in before it is set in parts.
_SMALLEST_PT = 6.0


def _table_size(ncols: int) -> float:
    return 8.0 if ncols <= 6 else 7.0 if ncols <= 9 else _SMALLEST_PT


def table_layout(pdf: FPDF, rows: Sequence[Sequence[Cell]]) -> TableLayout:
    """How a table is set: its font size and its parts, each ``(columns, widths in mm)``; the
    first column is in every part.

    A column is at least as wide as its widest unbreakable run (a word, or words held together by
    :func:`keep_together`; the header row in bold) plus its padding, so that no line breaks
    inside one, and at most as wide as its widest cell (between ``_NARROWEST`` and ``_WIDEST``).
    A part whose widest cells fit the text width gets them; else each column gets its least width
    and the rest of the text width in proportion to what its widest cell wants more. The font is
    the table's size for its number of columns, or smaller, down to ``_SMALLEST_PT`` in half
    points, until the least widths fit the text width; where they do not fit even then, columns
    go into one part while theirs fit."""
    size = _table_size(len(rows[0]))
    least, most = _column_widths(pdf, rows, size)
    while sum(least) > pdf.epw and size > _SMALLEST_PT:
        size -= 0.5
        least, most = _column_widths(pdf, rows, size)
    parts: list[list[int]] = [[0]]
    for j in range(1, len(rows[0])):
        if len(parts[-1]) > 1 and sum(least[c] for c in parts[-1]) + least[j] > pdf.epw:
            parts.append([0])
        parts[-1].append(j)
    out = []
    for cols in parts:
        lo, hi = [least[c] for c in cols], [most[c] for c in cols]
        if sum(hi) <= pdf.epw:
            widths = hi
        elif sum(lo) < pdf.epw:
            spare = (pdf.epw - sum(lo)) / sum(h - lo_ for h, lo_ in zip(hi, lo))
            widths = [lo_ + spare * (h - lo_) for h, lo_ in zip(hi, lo)]
        else:  # one column too wide for the page: its runs break (fpdf2 cuts the words)
            widths = lo
        out.append((cols, widths))
    return TableLayout(size, tuple(out))


def _column_widths(
    pdf: FPDF, rows: Sequence[Sequence[Cell]], size: float
) -> tuple[list[float], list[float]]:
    """Each column's least and widest width (mm) in the font ``size`` (:func:`table_layout`)."""
    ncols = len(rows[0])
    least = [_NARROWEST] * ncols
    most = [_NARROWEST] * ncols
    for bold in (False, True):
        pdf.set_font("Sans", "B" if bold else "", size)
        width = functools.cache(pdf.get_string_width)
        for i, r in enumerate(rows):
            for j, cell in enumerate(r):
                if (i == 0 or "**" in cell.markup) != bold:
                    continue
                plain = _cell_texts(cell)[1]
                runs = [w for w in plain.split(" ") if w]
                if runs:
                    least[j] = max(least[j], max(map(width, runs)) + _ROOM)
                most[j] = max(most[j], min(width(plain) + _ROOM, _WIDEST))
    return least, [max(m, le) for m, le in zip(most, least)]


def table_head_height(
    pdf: FPDF, rows: Sequence[Sequence[Cell]], layout: TableLayout
) -> float:
    """The height (mm) of a table's header row and first row, as :func:`_table` sets them."""
    size = layout.size
    cols, widths = layout.parts[0]
    scale = min(1.0, pdf.epw / sum(widths))
    height = 0.5
    for i, r in enumerate(rows[:2]):
        n = max(
            count_lines(pdf, _cell_texts(r[c]), w * scale - 2 * _PAD_X, size, bold=i == 0)
            for c, w in zip(cols, widths)
        )
        height += n * size * 0.48 + 2 * _PAD_Y
    return height


def table(pdf: FPDF, rows: Sequence[Sequence[Cell]], layout: TableLayout) -> None:
    """A table, in the font, parts and column widths of its ``layout`` (:func:`table_layout`)."""
    size = layout.size
    for cols, widths in layout.parts:
        pdf.set_font("Sans", "", size)
        pdf.ln(0.5)
        with pdf.table(
            col_widths=widths,
            width=min(sum(widths), pdf.epw),
            align="LEFT",
            text_align="LEFT",
            markdown=True,
            line_height=size * 0.48,
            padding=(_PAD_Y, _PAD_X),
            headings_style=FontFace(emphasis="BOLD", fill_color=(232, 236, 242)),
            borders_layout="HORIZONTAL_LINES",
        ) as table:
            for r in rows:
                row = table.row()
                for c in cols:
                    # a cell taller than a page cannot be typeset: such a cell is cut, never the PDF
                    row.cell(_cell_texts(r[c])[0])
        pdf.ln(3)
