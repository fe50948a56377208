"""``nmpcbench report``: every section and table, a readable PDF, non-empty figures, bad folders,
and a report that is interrupted (killed, failing, Ctrl-C) leaving the previous one as it was.

The results folder is made by the real runner: ``eight`` for one second (20 steps), RCPROP and
IPOPT. One RCPROP step is then marked failed in the run's own file (status ``error``, its measured
time kept, as the runner records a failure) and the tables are rebuilt from ``runs/``. Tests of the
text build the Markdown alone (:func:`benchmarks.report.document.build`), which draws nothing; one
report is written whole, for the tests of the PDF, the figures and the swap.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import report
from benchmarks.cli import main
from benchmarks.report import draw
from benchmarks.report.document import build
from benchmarks.report.figures import figure_name
from benchmarks.report.model import load_paper
from benchmarks.report.publish import TMP_PREFIX
from benchmarks.store import ResultsFolder, schema

FAILED_STEP = 7
SHORT = ["--set", "duration=1.0", "--quiet", "--jobs", "1"]


def _run(folder: Path, *extra: str) -> Path:
    """A real short sweep of eight with RCPROP and IPOPT into ``folder``."""
    argv = ["run", "eight", "--solver", "rcprop", "--solver", "ipopt", *SHORT, *extra]
    assert main([*argv, "--out", str(folder)]) == 0
    return folder


def _fail_one_step(folder: Path, solver: str = "rcprop", step: int = FAILED_STEP) -> None:
    """Mark one step of ``solver``'s run as failed (keeping its time) and rebuild the tables."""
    (path,) = (folder / schema.RUNS_DIR).glob(f"*-{solver}-*.steps.csv")
    steps = pd.read_csv(path)
    steps.loc[steps["step"] == step, ["success", "converged", "status"]] = [False, False, "error"]
    steps.to_csv(path, index=False)
    ResultsFolder(folder).rebuild()


def _markdown(folder: Path, generated: str = "2026-01-01 00:00 UTC") -> str:
    """The report's Markdown of ``folder``, without drawing a figure or writing a file."""
    return build(ResultsFolder(folder).read(), generated).markdown


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A short real run with one failed step (no report)."""
    folder = _run(tmp_path_factory.mktemp("results") / "run")
    _fail_one_step(folder)
    return folder


@pytest.fixture(scope="module")
def markdown(results: Path) -> str:
    return _markdown(results)


@pytest.fixture(scope="module")
def reported(results: Path, tmp_path_factory) -> Path:
    """The same run, reported once, whole, through the command line."""
    from benchmarks.report import canvas

    folder = tmp_path_factory.mktemp("reported") / "run"
    shutil.copytree(results, folder)
    dpi, canvas.DPI = canvas.DPI, 40  # the same drawing, fewer pixels: a faster test
    try:
        assert main(["report", str(folder), "--jobs", "1"]) == 0
    finally:
        canvas.DPI = dpi
    return folder


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file of a report in ``folder``: report.md, report.pdf and figures/*."""
    files = [folder / report.REPORT_MD, folder / report.REPORT_PDF]
    files += sorted((folder / report.FIGURES_DIR).iterdir())
    return {str(f.relative_to(folder)): f.read_bytes() for f in files}


SECTIONS = [
    "## 1. Run",
    "## 2. Verdict",
    "## 3. The paper's tables",
    "## 4. Settings",
    "## 5. Figures",
    "## 6. Known limitations",
]


def test_markdown_has_every_section_and_table_in_order(markdown: str) -> None:
    text = markdown
    positions = [text.index(s) for s in SECTIONS]
    assert positions == sorted(positions)
    for title in (
        "**Table 1: unconstrained eight-shaped trajectory (simulation), beside scenario eight",
        "**Scenario parameters",
        "**Solver options that differ from their defaults",
        "**Choices the paper left open",
    ):
        assert title in text
    assert "Failed steps: rcprop on eight/duration=1.0: 1 of 20 (error 1)" in text
    assert "active_set" in text.split("## 2.")[0]  # the paper's missing solver is named


def test_verdict_has_one_line_per_claim(markdown: str) -> None:
    verdict = markdown.split("## 2. Verdict")[1].split("## 3.")[0]
    lines = [ln for ln in verdict.splitlines() if ln.startswith("- ")]
    assert len(lines) == len(load_paper()["claims"])
    assert '"completing iterations 12 to 17 times faster than NMPCIP", printed 17' in verdict
    assert "Not measured: eight_constrained did not run." in verdict
    assert "truncated" in verdict
    # the fixture's RCPROP failed a step: its speed ratios decide nothing
    assert "not decided, failed steps (RCPROP 1)" in verdict


def test_the_markdown_loads_no_plotting_and_no_solver(results: Path) -> None:
    """Building the text imports neither matplotlib nor a solver backend, CasADi or numba."""
    code = (
        "import sys; from benchmarks.report.document import build; "
        "from benchmarks.store import ResultsFolder; "
        f"build(ResultsFolder({str(results)!r}).read(), 'now'); "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'casadi', 'numba') "
        "or (m.startswith('solvers.') and m != 'solvers.errors')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert not (results / report.REPORT_MD).exists()  # nothing written either


def test_pdf_opens_and_holds_the_verdict_lines(reported: Path) -> None:
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(reported / report.REPORT_PDF)
    text = " ".join(" ".join(p.extract_text().split()) for p in reader.pages)
    md = (reported / report.REPORT_MD).read_text()
    verdict = md.split("## 2. Verdict")[1].split("## 3.")[0]
    for line in (ln for ln in verdict.splitlines() if ln.startswith("- ")):
        quote = line.split('"')[1]
        assert quote in text
    assert "Known limitations" in text


def test_every_figure_is_a_non_empty_png(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
    figures = sorted((reported / report.FIGURES_DIR).glob("*.png"))
    assert len(figures) >= 7
    for f in figures:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000
        assert f"{report.FIGURES_DIR}/{f.name}" in text
    assert not list(reported.glob(TMP_PREFIX + "*"))  # the report was swapped in whole


def test_same_folder_same_report_but_the_date(reported: Path) -> None:
    first = (reported / report.REPORT_MD).read_text()
    second = _markdown(reported, "2030-06-01 12:00 UTC")

    def strip(t: str) -> list[str]:
        return [ln for ln in t.splitlines() if not ln.startswith("- Report generated:")]

    assert strip(first) == strip(second)


def test_unfinished_folder_says_what_is_missing(results: Path, tmp_path: Path) -> None:
    folder = tmp_path / "unfinished"
    shutil.copytree(results, folder)
    run = json.loads((folder / schema.RUN_JSON).read_text())
    run["planned"].append(
        {"scenario": "eight_constrained", "settings": "default", "solver": "rcprop"}
    )
    # the runner records the parameters of every planned run before the first one starts
    (params,) = run["scenarios"]["eight"].values()
    run["scenarios"]["eight_constrained"] = {"default": {**params, "name": "eight_constrained"}}
    run["complete"] = False
    run["finished"] = None
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    text = _markdown(folder)
    assert "Unfinished sweep: 2 of 3 planned runs are on disk; missing: " in text
    assert "eight_constrained/default/rcprop" in text


def test_a_sweep_gets_its_parameter_figure(tmp_path: Path) -> None:
    folder = _run(tmp_path / "sweep", "--set", "rcprop.I_max=5,20", "--no-suboptimality")
    doc = build(ResultsFolder(folder).read(), "now")
    name = figure_name("sweep", "eight", "rcprop.I_max")
    (figure,) = [f for f in doc.figures if f.name == name]
    assert figure.rel in doc.markdown
    draw.draw_figures([figure], folder)  # this one alone
    assert (folder / report.FIGURES_DIR / f"{name}.png").stat().st_size > 5000
    assert "against rcprop.I_max" in doc.markdown


@pytest.mark.parametrize("content", [None, "{}", "not json", '{"schema_version": 1}'])
def test_not_a_results_folder_is_one_line_exit_2(tmp_path: Path, capsys, content) -> None:
    if content is not None:
        (tmp_path / schema.RUN_JSON).write_text(content)
        if content.startswith('{"schema'):
            (tmp_path / schema.STEPS_CSV).write_text("a,b\n1,2\n")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nmpcbench: error:") and err.count("\n") == 1
    assert not (tmp_path / report.REPORT_MD).exists()
    assert not list(tmp_path.glob(TMP_PREFIX + "*"))


def test_a_run_json_lacking_what_the_report_reads_is_one_line_exit_2(
    results: Path, tmp_path: Path, capsys
) -> None:
    folder = tmp_path / "run"
    shutil.copytree(results, folder)
    run = json.loads((folder / schema.RUN_JSON).read_text())
    del run["machine"]["cpu"]
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    assert main(["report", str(folder)]) == 2
    assert capsys.readouterr().err == f"nmpcbench: error: {folder}: run.json: machine has no cpu\n"
    assert not (folder / report.REPORT_MD).exists()


def _failing_after(n: int, error: BaseException):
    """A drawing step that draws the first ``n`` figures, then raises ``error`` (the figures at a
    lower resolution, as in ``reported``: the same drawing, fewer pixels, a faster test)."""
    from benchmarks.report import canvas

    real = draw.draw_figures

    def draw_figures(figures, folder, workers=None, stop=None):
        dpi, canvas.DPI = canvas.DPI, 40
        try:
            real(figures[:n], folder, 1)
        finally:
            canvas.DPI = dpi
        raise error

    return draw_figures


def test_a_failing_report_leaves_the_previous_one(reported: Path, tmp_path: Path, monkeypatch):
    folder = tmp_path / "run"
    shutil.copytree(reported, folder)
    before = _snapshot(folder)
    stray = folder / f"{TMP_PREFIX}999999999"  # left by a report that was killed
    (stray / report.FIGURES_DIR).mkdir(parents=True)
    monkeypatch.setattr(draw, "draw_figures", _failing_after(2, RuntimeError("drawing failed")))
    with pytest.raises(RuntimeError, match="drawing failed"):
        report.write_report(folder)
    assert _snapshot(folder) == before
    assert not list(folder.glob(TMP_PREFIX + "*"))  # neither its own nor the stray one


def test_ctrl_c_keeps_the_previous_report_exit_130(
    reported: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    folder = tmp_path / "run"
    shutil.copytree(reported, folder)
    before = _snapshot(folder)
    monkeypatch.setattr(draw, "draw_figures", _failing_after(1, KeyboardInterrupt()))
    assert main(["report", str(folder)]) == 130
    assert capsys.readouterr().err == (
        f"nmpcbench: interrupted; the previous report in {folder} is unchanged\n"
    )
    assert _snapshot(folder) == before
    assert not list(folder.glob(TMP_PREFIX + "*"))


def test_a_killed_report_leaves_the_previous_one(reported: Path, tmp_path: Path) -> None:
    """SIGKILL while the figures are being drawn: the old report.md, report.pdf and figures/ stay
    (only the temporary folder is left behind, for the next report to remove)."""
    from guarantees_helpers import Child

    folder = tmp_path / "run"
    shutil.copytree(reported, folder)
    before = _snapshot(folder)
    # `nmpcbench report` in a forked copy of this process: a real separate process, as the
    # command is, without a fresh interpreter's imports (`python -m benchmarks`: test_cli); its
    # stderr to a file (the killed command's resource tracker warns of its semaphores)
    proc = Child(["report", folder], tmp_path / "stderr")
    deadline = time.monotonic() + 120
    try:
        while not list(folder.glob(f"{TMP_PREFIX}*/{report.FIGURES_DIR}/*.png")):
            assert proc.poll() is None, f"finished before a figure was drawn: {proc.err}"
            assert time.monotonic() < deadline
            time.sleep(0.01)
    finally:
        proc.kill()
    assert _snapshot(folder) == before
    assert [p.name for p in folder.glob(TMP_PREFIX + "*")] == [f"{TMP_PREFIX}{proc.pid}"]


def test_text_values_are_quoted_and_cannot_fake_a_key(tmp_path: Path) -> None:
    """A text value's ; = and , stay inside its quotes (a control character in it is refused at
    the start: tests/test_guarantees_input.py)."""
    folder = tmp_path / "labels"
    argv = [
        "run",
        "eight",
        "--solver",
        "rcprop",
        "--no-suboptimality",
        "--quiet",
        "--jobs",
        "1",
        "--set",
        'description="x;Np=99 y,z"',
        "--set",
        "duration=0.2",
        "--out",
        str(folder),
    ]
    assert main(argv) == 0
    md = _markdown(folder)
    assert "(x;Np=99 y,z)" in md  # the description, as given
    assert 'settings description="x;Np=99 y,z";duration=0.2' in md  # the label, quoted


def test_print_markdown_is_the_report_and_writes_nothing(reported: Path, capsys) -> None:
    before = _snapshot(reported)
    assert main(["report", str(reported), "--print-markdown"]) == 0
    printed = capsys.readouterr().out.splitlines()
    written = (reported / report.REPORT_MD).read_text(encoding="utf-8").splitlines()
    assert len(printed) == len(written)
    differ = [a for a, b in zip(printed, written) if a != b]
    assert all(a.startswith("- Report generated:") for a in differ)  # the date line at most
    assert _snapshot(reported) == before


def test_a_long_list_is_cut_in_the_text_and_a_huge_cell_in_the_pdf(tmp_path: Path) -> None:
    import pypdf

    from benchmarks.report.fmt import LIST_SHOWN, fmt_value, md_table
    from benchmarks.report.pdf import markdown_to_pdf

    flags = [True] * 600  # fatrop's per-constraint equality flags at Np = 100
    text = fmt_value(flags)
    assert text.count("true") == LIST_SHOWN and "(600 values)" in text
    assert fmt_value([1, 2, 3]) == "[1, 2, 3]"
    huge = "x " * 6000  # one cell taller than a page
    md = "\n".join(["# t", "", *md_table("A table.", ["a", "b"], [["row", huge], ["next", "y"]])])
    out = tmp_path / "t.pdf"
    markdown_to_pdf(md, tmp_path, out, title="t")
    pages = "".join(p.extract_text() for p in pypdf.PdfReader(out).pages)
    assert "next" in pages and "..." in pages


def _pdf_pictures(pdf_path: Path) -> list:
    """The pixels of every image in a PDF, in page order, as decoded by pypdf."""
    import numpy as np
    import pypdf

    pages = pypdf.PdfReader(pdf_path).pages
    return [np.asarray(im.image.convert("RGB")) for page in pages for im in page.images]


def test_the_pdf_holds_every_figure_with_the_pixels_of_its_png(reported: Path) -> None:
    """Every figure is in the PDF, decoded by a PDF reader to exactly the pixels of its PNG file,
    in the order of the Markdown."""
    import numpy as np
    from PIL import Image

    md = (reported / report.REPORT_MD).read_text()
    files = re.findall(r"^!\[[^\]]*\]\(([^)]+)\)$", md, flags=re.MULTILINE)
    pictures = _pdf_pictures(reported / report.REPORT_PDF)
    assert len(files) >= 7 and len(pictures) == len(files)
    for rel, pixels in zip(files, pictures, strict=True):
        with Image.open(reported / rel) as im:
            assert im.mode == "RGB"
            assert np.array_equal(np.asarray(im), pixels), rel


def test_a_png_of_any_kind_shows_the_same_pixels_in_the_pdf(tmp_path: Path) -> None:
    """RGB, opaque RGBA, a palette and a gamma chunk: each PNG shows its own pixels in the PDF."""
    import numpy as np
    from PIL import Image, PngImagePlugin

    from benchmarks.report.pdf import markdown_to_pdf

    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (24, 40, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    opaque = np.dstack([rgb, np.full((24, 40), 255, np.uint8)])
    Image.fromarray(opaque).save(tmp_path / "rgba.png")
    Image.fromarray(rgb).quantize(16).save(tmp_path / "palette.png")
    gamma = PngImagePlugin.PngInfo()
    gamma.add(b"gAMA", (45455).to_bytes(4, "big"))
    Image.fromarray(rgb).save(tmp_path / "gamma.png", pnginfo=gamma)
    names = ["rgb.png", "rgba.png", "palette.png", "gamma.png"]
    md = "# t\n\n" + "\n\n".join(f"![{n}]({n})" for n in names) + "\n"
    markdown_to_pdf(md, tmp_path, tmp_path / "t.pdf", title="t")
    pictures = _pdf_pictures(tmp_path / "t.pdf")
    assert len(pictures) == len(names)
    for name, pixels in zip(names, pictures, strict=True):
        with Image.open(tmp_path / name) as im:
            assert np.array_equal(np.asarray(im.convert("RGB")), pixels), name


def test_a_pdf_layout_failure_is_one_line_and_keeps_the_previous_report(
    reported: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    import benchmarks.report.pdf as pdf

    folder = tmp_path / "run"
    shutil.copytree(reported, folder)
    before = _snapshot(folder)

    def refuse(*a, **k):
        raise ValueError("The row with index 18 is too high and cannot be rendered")

    monkeypatch.setattr(pdf, "markdown_to_pdf", refuse)
    assert main(["report", str(folder), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "typesetting report.pdf failed (ValueError" in err[0]
    assert _snapshot(folder) == before


def test_a_figure_is_written_with_the_pixels_savefig_gives(tmp_path: Path) -> None:
    """canvas.save draws once and writes RGB: the same pixels as matplotlib's savefig (which lays
    a constrained figure out in a dry draw first), on a figure with a log axis and an outside
    legend like the report's."""
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image

    from benchmarks.report import canvas

    def figure():
        fig, axes = canvas.new_figure(1, 2, (6.0, 3.0))
        h = axes[0, 0].plot([1, 2, 3], [1e-3, 1e-1, 1.0], marker="o")[0]
        axes[0, 0].set_yscale("log")
        axes[0, 0].set_ylabel("suboptimality (%, log scale)")
        axes[0, 1].plot([0, 1], [1, 0])
        axes[0, 1].set_xlabel("time t (s)")
        canvas.legend(fig, [h], ["RCPROP"])
        return fig

    for _ in range(2):  # and the second figure of a process as the first
        fig = figure()
        canvas.wide_log_axes_without_minor_ticks(fig)  # what _save does before drawing
        fig.savefig(tmp_path / "savefig.png", dpi=canvas.DPI)
        plt.close(fig)
        canvas.save(figure(), tmp_path / "save.png")
        a = np.asarray(Image.open(tmp_path / "savefig.png").convert("RGB"))
        with Image.open(tmp_path / "save.png") as im:
            assert im.mode == "RGB"
            b = np.asarray(im)
        assert a.shape == b.shape and np.array_equal(a, b)


@pytest.mark.parametrize(("top", "minor_ticks"), [(1e-2, True), (1.0, False)])
def test_a_log_axis_of_more_than_three_decades_has_no_minor_ticks(top, minor_ticks) -> None:
    import matplotlib.pyplot as plt

    from benchmarks.report import canvas

    fig, axes = canvas.new_figure(1, 1, (4.0, 3.0))
    ax = axes[0, 0]
    ax.plot([1, 2], [1e-4, top])  # 2 decades (2.2 with the margins), or 4
    ax.set_yscale("log")
    canvas.wide_log_axes_without_minor_ticks(fig)
    assert (len(ax.yaxis.get_minorticklocs()) > 0) == minor_ticks
    assert len(ax.yaxis.get_majorticklocs()) > 0
    plt.close(fig)


def test_the_convergence_caption_names_the_solvers_without_a_trace(
    results: Path, markdown: str, tmp_path: Path
) -> None:
    (caption,) = [line for line in markdown.splitlines() if "Convergence within" in line]
    assert "Without a per-iteration trace" not in caption  # RCPROP and IPOPT both have one
    folder = tmp_path / "run"
    shutil.copytree(results, folder)
    (path,) = (folder / schema.RUNS_DIR).glob("*-ipopt-*.iterations.csv")
    path.write_text(path.read_text().splitlines()[0] + "\n")  # IPOPT's trace gone, header kept
    ResultsFolder(folder).rebuild()
    (caption,) = [line for line in _markdown(folder).splitlines() if "Convergence within" in line]
    assert caption.endswith("Without a per-iteration trace (the solver reports none): IPOPT (IP).*")


# -- intervals, the verdict's words, the measurement's noise -------------------------------------

#: The repeated timing's columns of summary.csv (schema.TIMING_COLUMNS), as the harness writes them.
TIMED = {
    "rcprop": {
        "time_median_lo_s": 11.9e-6,
        "time_median_hi_s": 12.4e-6,
        "ratio_median_lo": 1.0,
        "ratio_median_hi": 1.0,
        "rounds": 5,
        "noise_rel": 0.02,
        "disturbed_share": 0.0,
        "resolve_max_du": 0.0,
    },
    "ipopt": {
        "time_median_lo_s": 0.571e-3,
        "time_median_hi_s": 0.612e-3,
        "ratio_median_lo": 45.1,
        "ratio_median_hi": 52.0,
        "rounds": 5,
        "noise_rel": 0.04,
        "disturbed_share": 0.0,
        "resolve_max_du": 0.0,
    },
}


def _timed(folder: Path, timed: dict[str, dict[str, float]], failed: str = "", **meta_timing: str):
    """The folder as read, its summary rows given the repeated timing's columns by hand (``timed``
    per solver) and no failed step but one of solver ``failed``, run.json's ``timing`` given
    ``meta_timing``."""
    import dataclasses

    from benchmarks.report.model import Run

    res = ResultsFolder(folder).read()
    summary = res.summary.copy()
    summary["failures"] = (summary["solver"] == failed).astype(int)
    for solver, values in timed.items():
        for col, v in values.items():
            summary.loc[summary["solver"] == solver, col] = v
    meta = dataclasses.replace(res.meta, timing={**res.meta.timing, **meta_timing})
    return Run(dataclasses.replace(res, summary=summary, meta=meta), load_paper())


def _claim(solver: str, metric: str) -> dict:
    (claim,) = [
        c
        for c in load_paper()["claims"]
        if c["table"] == 1 and c.get("solver") == solver and c.get("metric") == metric
    ]
    return claim


def test_speed_words_judge_the_interval_against_the_papers_range() -> None:
    from benchmarks.report.verdict import speed_words

    # a claim printed 17 stands for [17, 18)
    assert speed_words((16.2, 17.9), 17) == "reproduced"
    assert speed_words((12.0, 17.0), 17) == "reproduced"  # touches its low end
    assert speed_words((17.9, 30.0), 17) == "reproduced"
    assert speed_words((18.0, 22.0), 17) == (
        "larger than the paper's, 1.1× the top of its range [17, 18)"
    )
    assert speed_words((6.0, 7.6), 17) == (
        "smaller than the paper's, 0.40× the bottom of its range [17, 18)"
    )
    assert speed_words((0.5, 1.0), 17) == "contradicted: RCPROP is not faster"
    assert speed_words((0.9, 1.2), 2).startswith("smaller than the paper's")  # not all below 1
    assert speed_words(None, 17) == "no interval: not decided"


@pytest.mark.parametrize(
    ("lo", "hi", "words"),
    [
        (16.5, 17.6, "reproduced"),
        (45.1, 52.0, "larger than the paper's, 2.7× the top of its range [17, 18)"),
        (5.0, 7.0, "smaller than the paper's, 0.35× the bottom of its range [17, 18)"),
        (0.6, 0.95, "contradicted: RCPROP is not faster"),
    ],
)
def test_the_verdict_line_judges_by_the_interval(results: Path, lo, hi, words) -> None:
    from benchmarks.report.verdict import verdict_line

    ip = {**TIMED["ipopt"], "ratio_median_lo": lo, "ratio_median_hi": hi}
    run = _timed(results, {**TIMED, "ipopt": ip})
    line = verdict_line(run, _claim("ipopt", "ratio_mean"))
    point = run.ratio("eight", "duration=1.0", "ipopt", "ratio_median")
    assert f"judged by the median ratio {point:.1f}× [{lo:.1f}, {hi:.1f}]: {words}." in line
    # one number never decides: the max claim has no interval
    line = verdict_line(run, _claim("ipopt", "ratio_max"))
    assert line.endswith("no interval: not decided (a max ratio has no interval).")


def test_a_ratio_over_failed_steps_decides_nothing_even_with_an_interval(results: Path) -> None:
    from benchmarks.report.verdict import verdict_line

    run = _timed(results, TIMED, failed="rcprop")
    line = verdict_line(run, _claim("ipopt", "ratio_mean"))
    assert "[45.1, 52.0]: not decided, failed steps (RCPROP 1)." in line


def test_tables_print_each_median_with_its_interval(results: Path) -> None:
    from benchmarks.report.tables import section_tables

    run = _timed(results, TIMED, interval="95% bootstrap over 12 blocks of 40 steps")
    text = "\n".join(section_tables(run))
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| Median time ratio [95% interval]")]
    assert "| 1.0× [1.0, 1.0] |" in row and "× [45.1, 52.0] |" in row
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| Median time / step (ms) [95%")]
    assert "[0.0119, 0.0124] |" in row and "[0.571, 0.612] |" in row
    assert "In brackets: 95% bootstrap over 12 blocks of 40 steps;" in text  # run.json's words


def test_the_header_prints_the_noise_and_warns(results: Path) -> None:
    from benchmarks.report.header import section_header

    quiet = "\n".join(section_header(_timed(results, TIMED, rounds="5, interleaved"), "now"))
    assert "- Timing, rounds: 5, interleaved" in quiet
    assert "- Timed solves of a step (mean per run): 5" in quiet
    assert "- Measurement noise: 2.0% to 4.0% over 2 runs" in quiet
    assert "- Steps without an undisturbed solve: at most 0% of a run's steps" in quiet
    assert "Warning" not in quiet
    noisy = {
        "rcprop": {**TIMED["rcprop"], "resolve_max_du": 3e-4},
        "ipopt": {**TIMED["ipopt"], "noise_rel": 0.15, "rounds": 3.5, "disturbed_share": 0.25},
    }
    text = "\n".join(section_header(_timed(results, noisy), "now"))
    assert "- Timed solves of a step (mean per run): 3.5 to 5" in text
    assert (
        "**Warning: more than 10% of the steps without an undisturbed solve** in 1 run: "
        "eight/duration=1.0/ipopt (25%). The machine stayed disturbed"
    ) in text
    assert (
        "**Warning: re-solved steps differ from the closed loop's** by more than 1e-06 in an "
        "input, in eight/duration=1.0/rcprop (0.00030): what was re-timed was not what the closed "
        "loop solved."
    ) in text


def test_a_folder_without_intervals_says_no_interval(results: Path, markdown: str) -> None:
    """A summary without the timing columns (a folder written before them) reports "no
    interval" where the real run, timed in rounds, prints intervals."""
    import dataclasses

    from benchmarks.report.verdict import verdict_line

    assert "| Median time ratio [95% interval] | — | 1.0× [1.0, 1.0] |" in markdown
    assert "- Measurement noise: not recorded (no interval)" not in markdown
    res = ResultsFolder(results).read()
    bare = res.summary.drop(columns=schema.TIMING_COLUMNS).assign(failures=0)
    old = dataclasses.replace(res, summary=bare)
    text = build(old, "now").markdown
    assert "(no interval)" in text and "Measurement noise: not recorded (no interval)" in text
    from benchmarks.report.model import Run

    line = verdict_line(Run(old, load_paper()), _claim("ipopt", "ratio_mean"))
    point = Run(old, load_paper()).ratio("eight", "duration=1.0", "ipopt", "ratio_median")
    assert f"judged by the median ratio {point:.1f}×: no interval: not decided." in line
