"""The report's Markdown typeset as a PDF: parsed by markdown-it-py, laid out with fpdf2.

The PDF is made from the Markdown text itself, so the two documents say the same by construction.
markdown-it-py (CommonMark with tables, raw HTML off) parses it into block tokens; this module lays
out the blocks the report writes (headings, paragraphs, bullet lists, pipe tables, a paragraph that
is one image) with fpdf2, and refuses any other block rather than drop it. Inline bold, italics and
code become fpdf2's own markup. Text stays selectable: it is set in DejaVu Sans, the TrueType font
matplotlib ships, so Greek letters and symbols survive.
"""

from __future__ import annotations

import importlib.util
import re
from collections.abc import Callable, Sequence
from pathlib import Path

from fpdf import FPDF
from fpdf.enums import XPos, YPos
from fpdf.fonts import FontFace
from markdown_it import MarkdownIt
from markdown_it.token import Token


def _font_dir() -> Path:
    """matplotlib's copy of DejaVu Sans, found without importing matplotlib."""
    spec = importlib.util.find_spec("matplotlib")
    assert spec is not None and spec.origin is not None  # a dependency of nmpcbench
    return Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf"


_FONTS = {
    ("Sans", ""): "DejaVuSans.ttf",
    ("Sans", "B"): "DejaVuSans-Bold.ttf",
    ("Sans", "I"): "DejaVuSans-Oblique.ttf",
    ("Sans", "BI"): "DejaVuSans-BoldOblique.ttf",
}

_BODY_PT = 9.5
_HEADING_PT = {1: 16.0, 2: 13.0, 3: 11.0}
_MARKUP = {"strong_open": "**", "strong_close": "**", "em_open": "__", "em_close": "__"}


class Inline:
    """One run of inline text: as fpdf2 markup (``markup``) and as plain text (``plain``)."""

    def __init__(self, token: Token) -> None:
        markup, plain = [], []
        for child in token.children or []:
            if child.type in ("text", "code_inline"):
                markup.append(re.sub(r"(\*\*|__|--|~~)", r"\\\1", child.content))
                plain.append(child.content)
            elif child.type in _MARKUP:
                markup.append(_MARKUP[child.type])
            elif child.type in ("softbreak", "hardbreak"):
                markup.append(" ")
                plain.append(" ")
            else:
                raise ValueError(f"report.pdf: unexpected inline Markdown {child.type}")
        self.markup, self.plain = "".join(markup), "".join(plain)


def _image(token: Token) -> tuple[str, str] | None:
    """``(path, alt text)`` when an inline token is a single image, else None."""
    children = token.children or []
    if len(children) == 1 and children[0].type == "image":
        return str(children[0].attrs["src"]), children[0].content
    return None


class _ReportPDF(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="P", unit="mm", format="A4")
        self._title = title
        for (family, style), name in _FONTS.items():
            self.add_font(family, style, str(_font_dir() / name))
        self.set_margins(15, 15, 15)
        self.set_auto_page_break(True, margin=15)
        self.set_title(title)
        self.set_creator("nmpcbench report")

    def footer(self) -> None:
        self.set_y(-11)
        self.set_font("Sans", "", 7.5)
        self.set_text_color(110)
        self.cell(0, 5, f"{self._title}  ·  page {self.page_no()}", align="C")
        self.set_text_color(0)


def markdown_to_pdf(
    markdown: str,
    base_dir: Path,
    out_path: Path,
    title: str,
    wait: Callable[[Path], None] | None = None,
) -> None:
    """Typeset the report's ``markdown`` into ``out_path``; image paths are relative to
    ``base_dir``. ``wait(path)``, if given, is called before an image is read (the figures may
    still be being drawn)."""
    tokens = MarkdownIt("commonmark", {"html": False}).enable("table").parse(markdown)
    pdf = _ReportPDF(title)
    pdf.add_page()
    i = 0
    while i < len(tokens):
        t = tokens[i]
        if t.type == "heading_open":
            _heading(pdf, int(t.tag[1:]), Inline(tokens[i + 1]))
            i += 3
        elif t.type == "paragraph_open":
            image = _image(tokens[i + 1])
            if image:
                if wait is not None:
                    wait(base_dir / image[0])
                _picture(pdf, base_dir / image[0], image[1])
            else:
                _paragraph(pdf, Inline(tokens[i + 1]))
            i += 3
        elif t.type == "bullet_list_open":
            end = _closing(tokens, i)
            _bullets(pdf, [Inline(x) for x in tokens[i:end] if x.type == "inline"])
            i = end + 1
        elif t.type == "table_open":
            end = _closing(tokens, i)
            _table(pdf, _rows(tokens[i:end]))
            i = end + 1
        else:
            raise ValueError(f"report.pdf: unexpected Markdown block {t.type} (line {t.map})")
    pdf.output(str(out_path))


def _closing(tokens: Sequence[Token], start: int) -> int:
    """The index of the token closing the block opened at ``start``."""
    close = tokens[start].type.replace("_open", "_close")
    return next(
        j
        for j in range(start, len(tokens))
        if tokens[j].type == close and tokens[j].level == tokens[start].level
    )


def _rows(tokens: Sequence[Token]) -> list[list[Inline]]:
    rows: list[list[Inline]] = []
    for t in tokens:
        if t.type == "tr_open":
            rows.append([])
        elif t.type == "inline":
            rows[-1].append(Inline(t))
    return rows


def _heading(pdf: FPDF, level: int, text: Inline) -> None:
    size = _HEADING_PT.get(level, _BODY_PT)
    if pdf.will_page_break(size * 2.2):
        pdf.add_page()
    pdf.ln(2.5 if level > 1 else 0)
    pdf.set_font("Sans", "B", size)
    pdf.multi_cell(0, size * 0.5, text.markup, markdown=True, align="L")
    pdf.ln(1.5)
    pdf.set_font("Sans", "", _BODY_PT)


def _paragraph(pdf: FPDF, text: Inline) -> None:
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.multi_cell(0, 4.6, text.markup, markdown=True, align="L")
    pdf.ln(1.8)


def _bullets(pdf: FPDF, items: list[Inline]) -> None:
    pdf.set_font("Sans", "", _BODY_PT)
    for item in items:
        x = pdf.l_margin
        pdf.set_x(x + 2)
        pdf.cell(4, 4.6, "•")
        pdf.set_left_margin(x + 6)
        pdf.multi_cell(0, 4.6, item.markup, markdown=True, align="L")
        pdf.set_left_margin(x)
        pdf.ln(0.8)
    pdf.ln(1.2)


#: The longest table cell typeset whole (about a third of a page in a narrow column).
_CELL_CHARS = 1200


def _table(pdf: FPDF, rows: list[list[Inline]]) -> None:
    ncols = len(rows[0])
    size = 8.0 if ncols <= 6 else 7.0 if ncols <= 9 else 6.0
    pdf.set_font("Sans", "", size)
    widths = [
        min(max(max(pdf.get_string_width(r[j].plain) for r in rows) + 3.0, 12.0), 70.0)
        for j in range(ncols)
    ]
    pdf.ln(0.5)
    with pdf.table(
        col_widths=widths,
        width=min(sum(widths), pdf.epw),
        align="LEFT",
        text_align="LEFT",
        markdown=True,
        line_height=size * 0.48,
        padding=(0.8, 1.0),
        headings_style=FontFace(emphasis="BOLD", fill_color=(232, 236, 242)),
        borders_layout="HORIZONTAL_LINES",
    ) as table:
        for r in rows:
            row = table.row()
            for cell in r:
                # a cell taller than a page cannot be typeset: such a cell is cut, never the PDF
                long = len(cell.plain) > _CELL_CHARS
                row.cell(cell.plain[:_CELL_CHARS] + " ..." if long else cell.markup)
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.ln(3)


def _picture(pdf: FPDF, path: Path, alt: str) -> None:
    """A figure at the text width, at most 42% of the page high (two figures and their captions
    to a page), on a new page when it does not fit."""
    from PIL import Image  # fpdf2 depends on Pillow; only the size is read here

    with Image.open(path) as im:
        w_px, h_px = im.size
    width = pdf.epw
    height = width * h_px / w_px
    max_height = pdf.eph * 0.42
    if height > max_height:
        width, height = width * max_height / height, max_height
    if pdf.will_page_break(height + 2):
        pdf.add_page()
    pdf.image(str(path), x=pdf.l_margin + (pdf.epw - width) / 2, w=width, h=height, alt_text=alt)
    pdf.set_xy(pdf.l_margin, pdf.get_y() + 1)
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.cell(0, 0, "", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
