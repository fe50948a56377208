"""The report's Markdown, typeset as a PDF with fpdf2 (no LaTeX, no system packages).

Only the subset of Markdown that :mod:`benchmarks.report` writes is understood: ``#``/``##``/``###``
headings, paragraphs, ``- `` bullets (continuation lines indented by two spaces), pipe tables, a
standalone ``![alt](path.png)`` image line, and inline ``**bold**``, ``*italic*`` and ```code```.
Feeding the PDF from the Markdown text itself, rather than from a second description of the
report, keeps the two documents' content the same by construction. Text stays selectable: it is
set in DejaVu Sans, the TrueType font matplotlib ships, so Greek letters and symbols survive.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
from fpdf import FPDF
from fpdf.enums import XPos, YPos
from fpdf.fonts import FontFace

_FONT_DIR = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
_FONTS = {
    ("Sans", ""): "DejaVuSans.ttf",
    ("Sans", "B"): "DejaVuSans-Bold.ttf",
    ("Sans", "I"): "DejaVuSans-Oblique.ttf",
    ("Sans", "BI"): "DejaVuSans-BoldOblique.ttf",
    ("Mono", ""): "DejaVuSansMono.ttf",
}

_BODY_PT = 9.5
_HEADING_PT = {1: 16.0, 2: 13.0, 3: 11.0}


@dataclass
class Block:
    """One block of the Markdown subset: ``kind`` is heading, paragraph, bullets, table or image."""

    kind: str
    text: str = ""
    level: int = 0
    items: list[str] = field(default_factory=list)
    rows: list[list[str]] = field(default_factory=list)


_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<path>[^)]+)\)\s*$")
_HEADING = re.compile(r"^(?P<hashes>#{1,3})\s+(?P<text>.*)$")


def parse_markdown(text: str) -> list[Block]:
    """Split the report's Markdown into blocks (the subset described in the module docstring)."""
    blocks: list[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            i += 1
            continue
        if m := _HEADING.match(line):
            blocks.append(Block("heading", m["text"].strip(), level=len(m["hashes"])))
            i += 1
        elif m := _IMAGE.match(line):
            blocks.append(Block("image", m["path"], items=[m["alt"]]))
            i += 1
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = _split_row(lines[i])
                if not all(re.fullmatch(r":?-{3,}:?", c.strip()) for c in cells):
                    rows.append(cells)
                i += 1
            blocks.append(Block("table", rows=rows))
        elif line.startswith("- "):
            items: list[str] = []
            while i < len(lines) and (
                lines[i].startswith("- ") or (lines[i].startswith("  ") and items)
            ):
                if lines[i].startswith("- "):
                    items.append(lines[i][2:].strip())
                else:
                    items[-1] += " " + lines[i].strip()
                i += 1
            blocks.append(Block("bullets", items=items))
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not _starts_block(lines[i]):
                para.append(lines[i].strip())
                i += 1
            blocks.append(Block("paragraph", " ".join(para)))
    return blocks


def _starts_block(line: str) -> bool:
    return bool(_HEADING.match(line) or _IMAGE.match(line) or line.startswith(("|", "- ")))


def _split_row(line: str) -> list[str]:
    body = line.strip()
    body = body.removeprefix("|")
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    cells = re.split(r"(?<!\\)\|", body)
    return [c.strip().replace("\\|", "|") for c in cells]


_INLINE = re.compile(r"(\*\*.+?\*\*|`[^`]+`|(?<![\w*])\*[^*\s][^*]*?\*(?![\w*]))")


def to_fpdf_markdown(text: str) -> str:
    """Translate inline Markdown into fpdf2's own markup, escaping everything else.

    fpdf2 reads ``**`` as bold, ``__`` as italics and ``--`` as underline; literal occurrences in
    the text (``--set``, ``__init__``) are escaped so they print as typed.
    """
    out = []
    pos = 0
    for m in _INLINE.finditer(text):
        out.append(_escape(text[pos : m.start()]))
        token = m.group(0)
        if token.startswith("**"):
            out.append("**" + _escape(token[2:-2]) + "**")
        elif token.startswith("`"):
            out.append(_escape(token[1:-1]))
        else:
            out.append("__" + _escape(token[1:-1]) + "__")
        pos = m.end()
    out.append(_escape(text[pos:]))
    return "".join(out)


def _escape(text: str) -> str:
    return re.sub(r"(\*\*|__|--)", r"\\\1", text)


def plain_text(text: str) -> str:
    """Inline Markdown with its markers removed (for table cells measured for width)."""
    return re.sub(r"\*\*|`|(?<![\w*])\*|\*(?![\w*])", "", text)


class _ReportPDF(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="P", unit="mm", format="A4")
        self._title = title
        for (family, style), name in _FONTS.items():
            self.add_font(family, style, str(_FONT_DIR / name))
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


def markdown_to_pdf(markdown: str, base_dir: Path, out_path: Path, title: str = "Report") -> None:
    """Typeset ``markdown`` (the report's subset) into ``out_path``.

    Image paths are read relative to ``base_dir``; an image that is missing is replaced by a line
    saying so rather than failing the whole report.
    """
    pdf = _ReportPDF(title)
    pdf.add_page()
    for block in parse_markdown(markdown):
        if block.kind == "heading":
            _heading(pdf, block)
        elif block.kind == "paragraph":
            _paragraph(pdf, block.text)
        elif block.kind == "bullets":
            _bullets(pdf, block.items)
        elif block.kind == "table":
            _table(pdf, block.rows)
        elif block.kind == "image":
            _image(pdf, base_dir / block.text, block.items[0])
    pdf.output(str(out_path))


def _heading(pdf: FPDF, block: Block) -> None:
    size = _HEADING_PT.get(block.level, _BODY_PT)
    if pdf.will_page_break(size * 2.2):
        pdf.add_page()
    pdf.ln(2.5 if block.level > 1 else 0)
    pdf.set_font("Sans", "B", size)
    pdf.multi_cell(0, size * 0.5, to_fpdf_markdown(block.text), markdown=True, align="L")
    pdf.ln(1.5)
    pdf.set_font("Sans", "", _BODY_PT)


def _paragraph(pdf: FPDF, text: str) -> None:
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.multi_cell(0, 4.6, to_fpdf_markdown(text), markdown=True, align="L")
    pdf.ln(1.8)


def _bullets(pdf: FPDF, items: list[str]) -> None:
    pdf.set_font("Sans", "", _BODY_PT)
    for item in items:
        x = pdf.l_margin
        pdf.set_x(x + 2)
        pdf.cell(4, 4.6, "•")
        pdf.set_left_margin(x + 6)
        pdf.multi_cell(0, 4.6, to_fpdf_markdown(item), markdown=True, align="L")
        pdf.set_left_margin(x)
        pdf.ln(0.8)
    pdf.ln(1.2)


def _table(pdf: FPDF, rows: list[list[str]]) -> None:
    if not rows:
        return
    ncols = max(len(r) for r in rows)
    rows = [r + [""] * (ncols - len(r)) for r in rows]
    size = 8.0 if ncols <= 6 else 7.0 if ncols <= 9 else 6.0
    pdf.set_font("Sans", "", size)
    widths = []
    for j in range(ncols):
        longest = max(pdf.get_string_width(plain_text(r[j])) for r in rows)
        widths.append(min(max(longest + 3.0, 12.0), 70.0))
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
                row.cell(to_fpdf_markdown(cell))
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.ln(3)


def _image(pdf: FPDF, path: Path, alt: str) -> None:
    if not path.is_file():
        _paragraph(pdf, f"[figure missing: {path.name}]")
        return
    from PIL import Image  # fpdf2 depends on Pillow; only the size is read here

    with Image.open(path) as im:
        w_px, h_px = im.size
    width = pdf.epw
    height = width * h_px / w_px
    max_height = pdf.eph * 0.42  # two figures to a page, each with its caption
    if height > max_height:
        width, height = width * max_height / height, max_height
    if pdf.will_page_break(height + 2):
        pdf.add_page()
    pdf.image(str(path), x=pdf.l_margin + (pdf.epw - width) / 2, w=width, h=height, alt_text=alt)
    pdf.set_xy(pdf.l_margin, pdf.get_y() + 1)
    pdf.set_font("Sans", "", _BODY_PT)
    pdf.cell(0, 0, "", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
