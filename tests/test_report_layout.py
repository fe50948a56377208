"""The layout of what the report typesets and draws, read back from the PDF and from the drawn
figures: a table cell's line breaks only between words and never inside a value, a table too wide
for the page is set in parts, a heading, a title or a figure always shares its page with what
follows; no two tick labels of the closed-loop panel and no two rung values of the work-precision
diagram overlap, a rung line breaks where nothing was measured between two rungs, and each
solver's path has a panel of its own.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.report.fmt import md_table
from benchmarks.report.pdf import markdown_to_pdf

NBSP = "\u00a0"


def _page_lines(pdf_path: Path) -> list[list[str]]:
    """Each page's lines of text, as pypdf reads them, without the footer; no-break spaces and
    runs of spaces read as one space."""
    import pypdf

    pages = []
    for page in pypdf.PdfReader(pdf_path).pages:
        lines = [" ".join(ln.replace(NBSP, " ").split()) for ln in page.extract_text().split("\n")]
        pages.append([ln for ln in lines if ln and "· page" not in ln])
    return pages


# -- table cells: breaks between words only -----------------------------------------------------


@pytest.mark.parametrize(
    ("text", "held"),
    [
        ("3.5e-10 %", "3.5e-10{}%"),
        ("480 of 480", "480{}of{}480"),
        ("0.00589 [0.00561, 0.00686]", "0.00589 [0.00561,{}0.00686]"),
        ("1.0× [1.0, 1.0]", "1.0× [1.0,{}1.0]"),
        ("Max time / step (ms)", "Max time{}/{}step (ms)"),
        ("gauss_newton here", "gauss_newton here"),
        ("Largest limit breach (unit of the limit)", "Largest limit breach (unit of the limit)"),
        # a list longer than a value may break after its commas, and only there
        ("[-0.35, -0.2, 0, 0, 0, 0]", "[-0.35, -0.2, 0, 0, 0, 0]"),
        ("x 0.0702 m, y 0.0506 m, θ 0.0023 rad", "x{}0.0702{}m, y{}0.0506{}m, θ{}0.0023{}rad"),
        ("0 / 0 / 120 / 0 / 0 of 120", "0 / 0 / 120 / 0 / 0 of 120"),
    ],
)
def test_a_number_keeps_its_unit_and_an_interval_its_ends(text: str, held: str) -> None:
    from benchmarks.report.pdf_tables import keep_together

    assert keep_together(text) == held.format(*[NBSP] * held.count("{}"))


#: A table like the paper's side by side: nine columns, long labels, medians with intervals.
_HEADER = [
    "figure",
    "RCPROP paper",
    "RCPROP here",
    "IPOPT (IP) paper",
    "IPOPT (IP) here",
    "active set (AS) paper",
    "active set (AS) here",
    "gauss_newton here",
    "rti here",
]
_VALUES = [
    "3.5e-10 %",
    "0.00589 [0.00561, 0.00686]",
    "480 of 480",
    "0.31× [0.29, 0.36]",
    "2.1e-12 %",
    "0.756 [0.729, 0.875]",
    "10.6× [10.1, 12.1]",
    "479 of 480",
]


def _wide_table(tmp_path: Path, columns: int = 9) -> list[list[str]]:
    header = _HEADER[:columns] + [f"extra column {k}" for k in range(columns - len(_HEADER))]
    rows = [
        ["Budget-exhausted steps, median over rounds"] + _VALUES[: columns - 1],
        ["Largest limit breach (unit of the limit)"] + _VALUES[::-1][: columns - 1],
    ]
    rows = [r + ["0.0194 [0.0189, 0.0202]"] * (columns - len(r)) for r in rows]
    md = "\n".join(["# t", "", *md_table("A wide table.", header, rows)])
    markdown_to_pdf(md, tmp_path, tmp_path / "t.pdf", title="t")
    return [header, *rows]


def test_a_table_breaks_its_header_between_words_and_never_wraps_a_value(tmp_path: Path) -> None:
    """Nine columns whose widest cells do not fit the page: every header word (gauss_newton)
    whole on one line, every value (3.5e-10 %, 480 of 480, an interval's two ends) too."""
    header, *rows = _wide_table(tmp_path)
    [lines] = _page_lines(tmp_path / "t.pdf")
    words = {w for ln in lines for w in ln.split()}
    for h in header:
        assert set(h.split()) <= words, h
    for r in rows:
        for value in r[1:]:
            for part in value.replace(" [", "\n[").split("\n"):  # a break before "[" may be
                assert any(part in ln for ln in lines), (part, lines)


def test_a_table_too_wide_for_the_page_is_set_in_parts_each_with_the_first_column(tmp_path):
    from markdown_it import MarkdownIt

    from benchmarks.report.pdf import _blocks, _ReportPDF

    header, *rows = _wide_table(tmp_path, columns=20)
    pages = _page_lines(tmp_path / "t.pdf")
    text = "\n".join(ln for p in pages for ln in p)
    assert text.count("figure") >= 2  # the first column heads every part
    assert all(h in text for h in header)
    pdf = _ReportPDF("t")
    pdf.add_page()
    md = "\n".join(md_table("A wide table.", header, rows))
    [table] = [b for b in _blocks(MarkdownIt().enable("table").parse(md), tmp_path, pdf) if b.rows]
    layout = table.layout
    assert len(layout.parts) >= 2
    assert [c for cols, _ in layout.parts for c in cols[1:]] == list(range(1, 20))
    assert all(cols[0] == 0 and sum(w) <= pdf.epw + 1e-9 for cols, w in layout.parts)


# -- keep with next: a heading is never the last thing on its page ------------------------------


def _picture(tmp_path: Path) -> Path:
    from PIL import Image

    path = tmp_path / "fig.png"
    Image.new("RGB", (800, 500), "white").save(path)
    return path


_NEXT = {
    "paragraph": ["Body text " * 60, ""],
    "table": [*md_table("Table title.", ["a", "b"], [["x", "1"], ["y", "2"]], note="A note.")],
    "figure": ["![fig](fig.png)", "", "*Figure 1. The caption.*", ""],
    "list": ["- first item " * 20, "- second item", ""],
}
_FIRST = {"paragraph": "Body text", "table": "Table title.", "figure": "Figure 1.", "list": "first"}


@pytest.mark.parametrize("after", list(_NEXT))
def test_a_heading_always_shares_its_page_with_the_start_of_what_follows(tmp_path, after) -> None:
    """Forty headings, each after a paragraph of its own length (0 to 19 lines), so that they
    land at every height of a page: on each heading's page, the next block starts below it (for
    a figure: the caption, which a figure keeps with it; for a table: its title and header).
    A heading the first line of its page shows the rule at work: it moved there."""
    _picture(tmp_path)
    md = ["# Report", ""]
    for k in range(40):
        md += ["word " * (k * 37 % 360), "", f"## Heading {k}.", "", *_NEXT[after]]
    markdown_to_pdf("\n".join(md), tmp_path, tmp_path / "t.pdf", title="t")
    pages = _page_lines(tmp_path / "t.pdf")
    moved = 0
    for k in range(40):
        [page] = [p for p in pages if f"Heading {k}." in p]
        at = page.index(f"Heading {k}.")
        moved += at == 0
        below = page[at + 1 :]
        assert any(ln.startswith(_FIRST[after]) for ln in below), (k, page[-3:])
        if after == "table":
            assert any(ln.startswith("a b") for ln in below), (k, page[-3:])
    assert moved >= 1


def test_a_tables_title_and_note_share_their_page_with_its_header(tmp_path: Path) -> None:
    """Forty tables, each after a paragraph of its own length: each title's page holds the
    table's note and header row below it."""
    md = ["# Report", ""]
    for k in range(40):
        md += ["word " * (k * 37 % 360), ""]
        md += md_table(f"Title {k}.", ["a", "b"], [["x", "1"], ["y", "2"]], note="A note.")
    markdown_to_pdf("\n".join(md), tmp_path, tmp_path / "t.pdf", title="t")
    pages = _page_lines(tmp_path / "t.pdf")
    moved = 0
    for k in range(40):
        [page] = [p for p in pages if f"Title {k}." in p]
        at = page.index(f"Title {k}.")
        moved += at == 0
        assert page[at + 1 : at + 3] == ["A note.", "a b"], (k, page[at:])
    assert moved >= 1


# -- figures: read back from the drawn figure -------------------------------------------------


@pytest.fixture
def drawn(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """``drawn(module, drawer, *args, **kw)``: the figure ``module.drawer`` draws, as it was
    written to its PNG (laid out and drawn by :func:`benchmarks.report.canvas.save`)."""
    import matplotlib.pyplot as plt

    from benchmarks.report import canvas

    monkeypatch.setattr(canvas, "DPI", 60)  # the same drawing, fewer pixels: a faster test
    kept: list = []
    close = plt.close
    monkeypatch.setattr(canvas.plt, "close", kept.append)  # the figure stays for the test

    def draw(module, drawer: str, *args, **kw):
        getattr(module, drawer)(*args, tmp_path / f"{drawer}.png", **kw)
        assert (tmp_path / f"{drawer}.png").stat().st_size > 1000
        return kept[-1]

    yield draw
    for fig in kept:
        close(fig)


def _tick_labels(axis) -> list:
    """The tick labels ``axis`` shows: with text, within its view."""
    lo, hi = sorted(axis.get_view_interval())
    k = 0 if axis.axis_name == "x" else 1
    labels = axis.get_ticklabels(minor=False) + axis.get_ticklabels(minor=True)
    return [
        t
        for t in labels
        if t.get_visible() and t.get_text() and lo <= t.get_position()[k] <= hi
    ]


def _overlapping(fig) -> list[tuple[str, str]]:
    """Pairs of tick labels of one axis whose boxes on the canvas intersect."""
    renderer = fig.canvas.get_renderer()
    out = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in _tick_labels(axis)]
            out += [
                (a, b)
                for i, (a, box_a) in enumerate(boxes)
                for b, box_b in boxes[i + 1 :]
                if box_a.overlaps(box_b)
            ]
    return out


def _closed_loop(rms_x: list[float], rms_y: list[float]):
    import pandas as pd

    n = len(rms_x)
    return pd.DataFrame(
        {
            "solver": ["rcprop"] * n + ["ipopt"],
            "family": ["I_max"] * n + [""],
            "value": [str(v) for v in (1, 2, 5, 10, 20, 50, 100)[:n]] + [""],
            "time_median_s": [5e-6 * 1.6**k for k in range(n)] + [1e-3],
            "rms_x": rms_x + [rms_x[-1]],
            "rms_y": rms_y + [rms_y[-1]],
        }
    )


@pytest.mark.parametrize(
    ("rms_x", "rms_y"),
    [
        ([5.48, 0.066, 0.051, 0.047, 0.040, 0.038, 0.038], [3.15, 0.076, 0.068, 0.068, 0.067, 0.066, 0.066]),
        ([0.0284, 0.0242, 0.0219, 0.0217], [0.059, 0.041, 0.033, 0.029]),
        ([0.9, 0.1, 0.078, 0.076], [0.32, 0.12, 0.11, 0.108]),
    ],
)
def test_no_two_tick_labels_of_the_closed_loop_panel_overlap(drawn, rms_x, rms_y) -> None:
    """Two decades and more (a run that lost the track beside the rest), a tenth of a decade,
    one decade: every label shown clears its neighbours, and each axis has at least two."""
    from benchmarks.report import precision_plots

    fig = drawn(precision_plots, "closed_loop_panel", _closed_loop(rms_x, rms_y), ["rcprop", "ipopt"])
    assert _overlapping(fig) == []
    assert all(len(_tick_labels(ax.yaxis)) >= 2 for ax in fig.axes)


def _work_precision(rows: list[tuple[str, str, str, float, float]]):
    """A work-precision table: ``(solver, family, value, median suboptimality, median time s)``
    per setup, p95s a little above the medians, nothing failed."""
    import pandas as pd

    t = pd.DataFrame(rows, columns=["solver", "family", "value", "subopt_median", "time_median_s"])
    return t.assign(
        subopt_p95=t["subopt_median"] * 3,
        time_p95_s=t["time_median_s"] * 1.2,
        failure_rate=0.0,
    )


#: The precision report's eight_heading study, as drawn in reports/precision: IPOPT's, the
#: active set's and gauss_newton's rungs at the floor or just above it, at nearby times.
_CROWDED = [
    ("rcprop", "", "", 7e-7, 2.0e-5),
    *[("rcprop", "I_max", str(v), s, t) for v, s, t in [
        (1, 8e-3, 5e-6), (2, 8e-3, 6e-6), (5, 7e-3, 8e-6), (10, 3e-4, 1.2e-5), (20, 7e-7, 2.0e-5),
        (50, 1e-12, 3.8e-5), (100, 1e-12, 3.8e-5), (200, 1e-12, 3.8e-5)]],
    ("ipopt", "", "", 1e-12, 1.5e-3),
    *[("ipopt", "tol", v, 1e-12, t) for v, t in [
        ("1e-10", 1.5e-3), ("1e-08", 1.5e-3), ("1e-06", 1.0e-3), ("0.0001", 1.0e-3),
        ("0.001", 1.0e-3), ("0.01", 1.0e-3)]],
    ("active_set", "", "", 1e-12, 2.7e-4),
    *[("active_set", "max_iter", str(v), 1e-12, 2.8e-4) for v in (2, 3, 5, 10)],
    *[("active_set", "tol_du", v, s, 2.1e-4) for v, s in [
        ("1e-08", 1e-12), ("1e-06", 1e-12), ("0.0001", 5e-11), ("0.001", 6e-11), ("0.01", 6e-11)]],
    ("gauss_newton", "", "", 1e-12, 7.8e-6),
    *[("gauss_newton", "max_iter", str(v), 1e-12, 7.8e-6) for v in (2, 3, 5, 10)],
    *[("gauss_newton", "tol", v, s, t) for v, s, t in [
        ("1e-10", 1e-12, 1.0e-5), ("1e-08", 1e-12, 8e-6), ("1e-06", 1e-12, 7.8e-6),
        ("0.0001", 5e-11, 6.2e-6), ("0.01", 6e-11, 6.2e-6)]],
    ("rti", "", "", 6e-11, 6.4e-6),
]
_ORDER = ["rcprop", "ipopt", "active_set", "gauss_newton", "rti"]


def _value_labels(fig) -> list:
    import matplotlib.text

    return [t for ax in fig.axes for t in ax.texts if isinstance(t, matplotlib.text.Annotation)]


def test_no_two_rung_labels_of_the_work_precision_diagram_overlap(drawn) -> None:
    """Thirty rungs, most at the floor: each label clears every other and the floor's, inside
    the axes, and every rung's value is in one."""
    from benchmarks.report import precision_plots

    wp = _work_precision(_CROWDED)
    fig = drawn(precision_plots, "work_precision_diagram", wp, _ORDER)
    renderer = fig.canvas.get_renderer()
    labels = _value_labels(fig)
    boxes = [_own_box(t, renderer) for t in labels]
    floor = [t.get_window_extent(renderer) for t in fig.axes[0].texts if t not in labels]
    clashes = [
        (labels[i].get_text(), j)
        for i in range(len(labels))
        for j, other in enumerate(boxes[i + 1 :] + floor)
        if boxes[i].overlaps(other)
    ]
    assert clashes == []
    inside = fig.axes[0].get_window_extent(renderer)
    for t, box in zip(labels, boxes, strict=True):
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1, t.get_text()
        assert inside.y0 <= box.y0 and box.y1 <= inside.y1, t.get_text()
    shown = {v for t in labels for v in t.get_text().split(", ")}
    assert shown == {v for v in wp.loc[wp["family"] != "", "value"]}


def _own_box(t, renderer):
    """A label's own box, without the line that may join it to its point."""
    import matplotlib.text

    t.update_positions(renderer)
    return matplotlib.text.Text.get_window_extent(t, renderer)


def test_a_rung_line_breaks_where_the_rungs_are_not_neighbours_in_accuracy(drawn) -> None:
    """tol 1e-10, 1e-08 (at the floor and just above: joined), 1e-06 (4 decades on: a gap),
    1e-04 (2 decades on: joined), 0.01 (failed steps, at ∞: a gap)."""
    import math

    import numpy as np

    from benchmarks.report import precision_plots

    rows = [("ipopt", "tol", v, s, 1e-3 / (k + 1)) for k, (v, s) in enumerate(
        [("1e-10", 1e-13), ("1e-08", 1e-11), ("1e-06", 1e-7), ("0.0001", 1e-5),
         ("0.01", math.inf)])]
    wp = _work_precision(rows)
    fig = drawn(precision_plots, "work_precision_diagram", wp, ["ipopt"])
    [line] = [ln for ln in fig.axes[0].lines if len(ln.get_xdata()) > 2]
    x = np.asarray(line.get_xdata(), dtype=float)
    runs = [len(r) for r in "".join("n" if np.isnan(v) else "x" for v in x).split("n")]
    assert runs == [2, 2, 1]  # joined, joined, alone
    assert list(x[~np.isnan(x)][:4]) == [1e-12, 1e-11, 1e-7, 1e-5]  # at least the floor


def _paths(n: int = 120):
    """Three solvers' closed loops round a circle: two on the same path, one 1 cm outside."""
    import numpy as np
    import pandas as pd

    t = np.arange(n) * 0.05
    rows = []
    for solver, r in (("rcprop", 1.0), ("ipopt", 1.0), ("gauss_newton", 1.01)):
        rows.append(
            pd.DataFrame(
                {
                    "solver": solver,
                    "step": np.arange(n),
                    "t": t,
                    "x": r * np.cos(t),
                    "y": r * np.sin(t),
                    "x_ref": np.cos(t),
                    "y_ref": np.sin(t),
                }
            )
        )
    return pd.concat(rows, ignore_index=True)


def test_each_solvers_path_has_a_panel_of_its_own_beside_the_reference(drawn) -> None:
    """The first panel holds every path; then one panel per solver, in the report's order,
    titled with its name, holding its path (the rows' x, y) and the reference alone; the panels
    share their axes."""
    import numpy as np

    from benchmarks.report import trajectory_plots
    from benchmarks.report.names import display_name

    steps = _paths()
    order = ["rcprop", "ipopt", "gauss_newton"]
    fig = drawn(trajectory_plots, "path_plane", steps, order)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 4

    def paths(ax) -> list:
        return [ln for ln in ax.lines if len(ln.get_xdata()) > 1]

    assert len(paths(panels[0])) == 1 + len(order)
    for ax, solver in zip(panels[1:], order, strict=True):
        assert ax.get_title() == display_name(solver)
        ref, own = paths(ax)
        d = steps[steps["solver"] == solver]
        assert np.array_equal(own.get_xdata(), d["x"]) and np.array_equal(own.get_ydata(), d["y"])
        assert np.array_equal(ref.get_xdata(), d["x_ref"])
        assert ax.get_xlim() == panels[0].get_xlim() and ax.get_ylim() == panels[0].get_ylim()


def test_one_solvers_path_is_one_panel(drawn) -> None:
    from benchmarks.report import trajectory_plots

    steps = _paths()
    fig = drawn(trajectory_plots, "path_plane", steps[steps["solver"] == "rcprop"], ["rcprop"])
    assert [ax.get_title() for ax in fig.axes] == [""]
    assert tuple(fig.get_size_inches()) == (6.4, 5.0)


def test_a_figure_kept_with_its_heading_is_read_only_once_drawn(tmp_path: Path) -> None:
    """The figures are drawn while the PDF is typeset: a figure below a heading is waited for
    before its size is read (the heading's keep-with-next needs it), here drawn only when
    waited for."""
    from PIL import Image

    waited = []

    def wait(path: Path) -> None:
        if not path.exists():
            Image.new("RGB", (800, 500), "white").save(path)
        waited.append(path.name)

    md = "# t\n\n## Scenario eight\n\n![fig](late.png)\n\n*Figure 1. The caption.*\n"
    markdown_to_pdf(md, tmp_path, tmp_path / "t.pdf", title="t", wait=wait)
    assert waited[0] == "late.png"
    [page] = _page_lines(tmp_path / "t.pdf")
    assert page[-2:] == ["Scenario eight", "Figure 1. The caption."]
