"""The report's Markdown typeset as a PDF: parsed by markdown-it-py, laid out with fpdf2.

The PDF is made from the Markdown text itself, so the two documents say the same by construction.
markdown-it-py (CommonMark with tables, raw HTML off) parses it into block tokens; this module lays
out the blocks the report writes (headings, paragraphs, bullet lists, pipe tables, a paragraph that
is one image) with fpdf2, and refuses any other block rather than drop it. Inline bold, italics and
code become fpdf2's own markup. Text stays selectable: it is set in DejaVu Sans, the TrueType font
matplotlib ships, so Greek letters and symbols survive.

Two rules of typesetting hold throughout. A heading, a table's title and note, and a figure keep
with what follows them: each goes to a new page unless the start of the next block (a table's
header and first row, a paragraph's first lines, the figure's caption) fits below it on this one.
And a table's columns are at least as wide as their widest unbreakable run, so that a cell's line
breaks only between words; a table too wide for the page at that is set in parts, each with the
first column (:mod:`benchmarks.report.pdf_tables`).
"""

from __future__ import annotations

import importlib.util
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fpdf import FPDF
from fpdf.enums import XPos, YPos
from markdown_it import MarkdownIt
from markdown_it.token import Token

from benchmarks.report.pdf_tables import (
    TableLayout,
    count_lines,
    table,
    table_head_height,
    table_layout,
)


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
    blocks = _blocks(tokens, base_dir, pdf)
    for k, block in enumerate(blocks):
        if block.kind == "image" and wait is not None:
            wait(block.path)
        if _keeps_with_next(blocks, k) and pdf.get_y() > pdf.t_margin + 0.01:
            _keep_with_next(pdf, blocks, k, wait)
        _render(pdf, block)
    pdf.output(str(out_path))


@dataclass(frozen=True)
class _Block:
    """One block of the Markdown: a heading (``level``, ``text``), a paragraph (``text``), a
    bullet list (``items``), a table (``rows``, and its ``layout``, :func:`table_layout`) or an
    image (``path``, ``alt``)."""

    kind: str
    text: Inline | None = None
    level: int = 0
    items: tuple[Inline, ...] = ()
    rows: tuple[tuple[Inline, ...], ...] = ()
    layout: TableLayout | None = None
    path: Path = Path()
    alt: str = ""


def _blocks(tokens: Sequence[Token], base_dir: Path, pdf: FPDF) -> list[_Block]:
    """The Markdown's blocks in order, each table laid out for ``pdf``; a block the report never
    writes is refused."""
    out: list[_Block] = []
    i = 0
    while i < len(tokens):
        t = tokens[i]
        if t.type == "heading_open":
            out.append(_Block("heading", Inline(tokens[i + 1]), level=int(t.tag[1:])))
            i += 3
        elif t.type == "paragraph_open":
            image = _image(tokens[i + 1])
            if image:
                out.append(_Block("image", path=base_dir / image[0], alt=image[1]))
            else:
                out.append(_Block("paragraph", Inline(tokens[i + 1])))
            i += 3
        elif t.type == "bullet_list_open":
            end = _closing(tokens, i)
            items = tuple(Inline(x) for x in tokens[i:end] if x.type == "inline")
            out.append(_Block("bullets", items=items))
            i = end + 1
        elif t.type == "table_open":
            end = _closing(tokens, i)
            rows = _rows(tokens[i:end])
            layout = table_layout(pdf, rows)
            out.append(_Block("table", rows=tuple(map(tuple, rows)), layout=layout))
            i = end + 1
        else:
            raise ValueError(f"report.pdf: unexpected Markdown block {t.type} (line {t.map})")
    return out


def _render(pdf: FPDF, block: _Block) -> None:
    if block.kind == "heading":
        assert block.text is not None
        _heading(pdf, block.level, block.text)
    elif block.kind == "paragraph":
        assert block.text is not None
        _paragraph(pdf, block.text)
    elif block.kind == "bullets":
        _bullets(pdf, list(block.items))
    elif block.kind == "table":
        assert block.layout is not None
        table(pdf, block.rows, block.layout)
        pdf.set_font("Sans", "", _BODY_PT)
    else:
        _picture(pdf, block.path, block.alt)


def _is_title(block: _Block) -> bool:
    """A paragraph wholly in bold: the title of what follows it (a table, a list)."""
    if block.kind != "paragraph" or block.text is None:
        return False
    m = block.text.markup
    return len(m) > 4 and m.startswith("**") and m.endswith("**") and "**" not in m[2:-2]


def _keeps_with_next(blocks: Sequence[_Block], k: int) -> bool:
    """Whether block ``k`` must share its page with the start of the next block: a heading, a
    title, a paragraph just above a table (the table's note), a figure above its caption."""
    b = blocks[k]
    nxt = blocks[k + 1].kind if k + 1 < len(blocks) else None
    if b.kind == "heading" or _is_title(b):
        return True
    if b.kind == "paragraph":
        return nxt == "table"
    return b.kind == "image" and nxt == "paragraph"


def _keep_with_next(
    pdf: FPDF, blocks: Sequence[_Block], k: int, wait: Callable[[Path], None] | None
) -> None:
    """A new page unless blocks ``k`` on that keep with the next, and the start of the first
    that does not, fit on this one."""
    need = 0.0
    j = k
    while True:
        block = blocks[j]
        if block.kind == "image" and wait is not None:
            wait(block.path)  # its size is read from the file
        keep = _keeps_with_next(blocks, j)
        need += _height(pdf, block, whole=keep)
        j += 1
        if not keep or j == len(blocks):
            break
    pdf.set_font("Sans", "", _BODY_PT)  # as it was before the blocks were measured
    if pdf.will_page_break(need):
        pdf.add_page()


#: The lines of a paragraph or a list item that must follow a block kept with it.
_HEAD_LINES = 2


def _height(pdf: FPDF, block: _Block, whole: bool) -> float:
    """The height (mm) ``block`` takes on the page: whole, or only its start (a paragraph's or
    a list's first lines, a table's header and first row; a heading or a figure whole)."""
    if block.kind == "heading":
        assert block.text is not None
        size = _HEADING_PT.get(block.level, _BODY_PT)
        n = count_lines(pdf, _texts(block.text), _text_width(pdf), size, bold=True)
        return (2.5 if block.level > 1 else 0) + n * size * 0.5 + 1.5
    if block.kind == "paragraph":
        assert block.text is not None
        n = count_lines(pdf, _texts(block.text), _text_width(pdf), _BODY_PT, bold=False)
        return n * 4.6 + 1.8 if whole else min(n, _HEAD_LINES) * 4.6
    if block.kind == "bullets":
        width = _text_width(pdf) - 6
        items = block.items if whole else block.items[:1]
        heights = [count_lines(pdf, _texts(it), width, _BODY_PT, bold=False) for it in items]
        if not whole:
            return min(heights[0], _HEAD_LINES) * 4.6
        return sum(n * 4.6 + 0.8 for n in heights) + 1.2
    if block.kind == "table":
        assert block.layout is not None
        return table_head_height(pdf, block.rows, block.layout)
    return _picture_size(pdf, block.path)[1] + 3


def _texts(text: Inline) -> tuple[str, str]:
    return text.markup, text.plain


def _text_width(pdf: FPDF) -> float:
    """The width (mm) a paragraph's lines hold: the text width less a cell's margins."""
    return pdf.epw - 2 * pdf.c_margin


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


def _picture_size(pdf: FPDF, path: Path) -> tuple[float, float]:
    """A figure's width and height (mm) on the page: the text width, at most 42% of the page
    high (two figures and their captions to a page)."""
    from PIL import Image  # fpdf2 depends on Pillow; only the size is read here

    with Image.open(path) as im:
        w_px, h_px = im.size
    width = pdf.epw
    height = width * h_px / w_px
    max_height = pdf.eph * 0.42
    if height > max_height:
        width, height = width * max_height / height, max_height
    return width, height


def _picture(pdf: FPDF, path: Path, alt: str) -> None:
    """A figure (:func:`_picture_size`), centred, on a new page when it does not fit."""
    width, height = _picture_size(pdf, path)
    if pdf.will_page_break(height + 2):
        pdf.add_page()
    pdf.image(str(path), x=pdf.l_margin + (pdf.epw - width) / 2, w=width, h=height, alt_text=alt)
    pdf.set_xy(pdf.l_margin, pdf.get_y() + 1)
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.cell(0, 0, "", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
