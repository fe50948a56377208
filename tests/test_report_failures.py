"""A report that cannot be made: one line on stderr, and the folder as it was.

A folder that is not a results folder, a run.json lacking what the report reads, a per-run table
cut short (for the report and for ``--precision-from``), a folder the report cannot write; and a
report that fails, is interrupted (Ctrl-C, also while its drawing workers run) or killed, which
leaves the previous report as it was. The folders are copies of the committed ones
(``tests/data``, see ``conftest.py``), given a previous report by :func:`_with_previous_report`.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from guarantees_helpers import (
    Child,
    assert_one_line_error,
    assert_unchanged,
    cli,
    cut_mid_row,
    cut_to_rows,
    figure_links,
    snapshot,
)

from benchmarks import report
from benchmarks.cli import main
from benchmarks.report import draw
from benchmarks.report.document import build
from benchmarks.report.publish import TMP_PREFIX
from benchmarks.store import ResultsFolder, schema

#: How many figures the previous report embeds (as a larger sweep's report has).
OLD_FIGURES = 18


@pytest.fixture(scope="module", autouse=True)
def drawing_warmed(tmp_path_factory) -> None:
    """This process has imported the drawing modules and drawn a log axis before its first test:
    every drawing pool a report forks from it (or from a forked copy of it, :class:`Child`)
    starts with matplotlib imported and its fonts and tick-label parser loaded, instead of each
    worker loading them again. The workers of a fresh interpreter load them themselves
    (``workers-importing`` below)."""
    from benchmarks.report import canvas, plots, precision_plots  # noqa: F401

    fig, axes = canvas.new_figure(1, 1, (2.0, 2.0))
    axes[0, 0].semilogy([1.0, 2.0], [1e-3, 1.0])
    axes[0, 0].set_xlabel("time t (s)")
    canvas.save(fig, tmp_path_factory.mktemp("warm") / "warm.png")


def _copy(folder: Path, dest: Path) -> Path:
    shutil.copytree(folder, dest)
    return dest


def _with_previous_report(folder: Path) -> dict[str, bytes | None]:
    """Give ``folder`` a previous report, as a larger sweep's leaves it: report.md embedding
    18 figures, among them one under the name of each figure this folder's report draws, every
    figure file with bytes of its own, and report.pdf. Returns the folder's snapshot."""
    drawn = [f.rel for f in build(ResultsFolder(folder).read(), "then").figures]
    old = drawn + [f"figures/old-{i:02d}.png" for i in range(len(drawn) + 1, OLD_FIGURES + 1)]
    (folder / report.FIGURES_DIR).mkdir(exist_ok=True)
    for i, rel in enumerate(old, 1):
        (folder / rel).write_bytes(b"\x89PNG previous figure %d\n" % i)
    md = "".join(f"![Figure {i}]({rel})\n\n" for i, rel in enumerate(old, 1))
    md = "# the previous report\n\n" + md
    (folder / report.REPORT_MD).write_text(md, encoding="utf-8")
    (folder / report.REPORT_PDF).write_bytes(b"%PDF-1.4 the previous report\n")
    return snapshot(folder)


def _assert_a_whole_report(folder: Path, old: dict[str, bytes | None]) -> None:
    """Either the previous report, every file of it as it was, or a new one whose every figure
    exists: never the previous text pointing at figures that are gone."""
    md = (folder / report.REPORT_MD).read_bytes()
    if md == old[report.REPORT_MD]:
        previous = [rel for rel in old if rel.startswith(f"{report.FIGURES_DIR}/")]
        for rel in [*previous, report.REPORT_PDF]:
            assert (folder / rel).is_file(), f"the previous report.md is kept, but {rel} is gone"
            assert (folder / rel).read_bytes() == old[rel], f"{rel} of the previous report changed"
    else:
        links = figure_links(md.decode("utf-8"))
        missing = [rel for rel in links if not (folder / rel).is_file()]
        assert not missing, f"the new report.md embeds missing figures: {missing[:5]}"
        assert (folder / report.REPORT_PDF).is_file()


# -- folders the report cannot read --------------------------------------------------------------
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
    small_results: Path, tmp_path: Path, capsys
) -> None:
    folder = _copy(small_results, tmp_path / "run")
    run = json.loads((folder / schema.RUN_JSON).read_text())
    del run["machine"]["cpu"]
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    assert main(["report", str(folder)]) == 2
    assert capsys.readouterr().err == f"nmpcbench: error: {folder}: run.json: machine has no cpu\n"
    assert not (folder / report.REPORT_MD).exists()


CUTS = {
    "steps cut mid-row": ("steps.csv", cut_mid_row, "cut"),
    "steps short of the mark": ("steps.csv", cut_to_rows, "records 4 steps"),
    "iterations cut mid-row": ("iterations.csv", cut_mid_row, "cut"),
}


@pytest.mark.parametrize("how", list(CUTS))
@pytest.mark.parametrize("as_study", [False, True], ids=["report", "precision-from"])
def test_a_per_run_table_cut_short_is_one_line(
    how, as_study, tiny_results, replayed_results, tmp_path
):
    suffix, cut, says = CUTS[how]
    folder = _copy(replayed_results, tmp_path / "cut")
    (table,) = (folder / "runs").glob(f"*.{suffix}")
    cut(table)
    before = snapshot(folder)
    argv = ["report", tiny_results, "--precision-from", folder] if as_study else ["report", folder]
    res = cli([*argv, "--print-markdown"], timeout=300)
    assert_one_line_error(res, table.name, says, "--resume")
    assert_unchanged(before, folder, "the folder with the cut table")


def test_report_on_a_read_only_folder_is_one_line(tiny_results, tmp_path):
    """Read-only even for root: the folder is made immutable (chattr +i); where the file system has
    no such attribute, report.md is a folder and figures a file instead."""
    folder = _copy(tiny_results, tmp_path / "out")
    immutable = (
        shutil.which("chattr")
        and subprocess.run(
            ["chattr", "+i", str(folder)], capture_output=True, check=False
        ).returncode
        == 0
    )
    if not immutable:
        (folder / "report.md").mkdir()
        (folder / "figures").write_text("not a folder\n")
    before = snapshot(folder)
    try:
        res = cli(["report", folder], timeout=300)
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=False)
    assert_one_line_error(res, (str(folder), folder.name))
    assert_unchanged(before, folder, "the read-only folder")


# -- a report that fails or is interrupted leaves the previous one ---------------------------------
def _failing_after(n: int, error: BaseException):
    """A drawing step that draws the first ``n`` figures, then raises ``error`` (the figures at a
    lower resolution: the same drawing, fewer pixels, a faster test)."""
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


def test_a_failing_report_leaves_the_previous_one(small_results, tmp_path: Path, monkeypatch):
    folder = _copy(small_results, tmp_path / "run")
    before = _with_previous_report(folder)
    stray = folder / f"{TMP_PREFIX}999999999"  # left by a report that was killed
    (stray / report.FIGURES_DIR).mkdir(parents=True)
    monkeypatch.setattr(draw, "draw_figures", _failing_after(1, RuntimeError("drawing failed")))
    with pytest.raises(RuntimeError, match="drawing failed"):
        report.write_report(folder)
    assert_unchanged(before, folder)  # neither its own temporary folder nor the stray one left


def test_ctrl_c_keeps_the_previous_report_exit_130(
    small_results, tmp_path: Path, monkeypatch, capsys
) -> None:
    folder = _copy(small_results, tmp_path / "run")
    before = _with_previous_report(folder)
    monkeypatch.setattr(draw, "draw_figures", _failing_after(1, KeyboardInterrupt()))
    assert main(["report", str(folder)]) == 130
    assert capsys.readouterr().err == (
        f"nmpcbench: interrupted; the previous report in {folder} is unchanged\n"
    )
    assert_unchanged(before, folder)


def test_a_pdf_layout_failure_is_one_line_and_keeps_the_previous_report(
    small_results, tmp_path: Path, monkeypatch, capsys
) -> None:
    from benchmarks.report import pdf

    folder = _copy(small_results, tmp_path / "run")
    before = _with_previous_report(folder)

    def refuse(*a, **k):
        raise ValueError("The row with index 18 is too high and cannot be rendered")

    monkeypatch.setattr(pdf, "markdown_to_pdf", refuse)
    assert main(["report", str(folder), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "typesetting report.pdf failed (ValueError" in err[0]
    assert_unchanged(before, folder)


def test_a_killed_report_leaves_the_previous_one(
    small_results, tmp_path: Path, monkeypatch
) -> None:
    """SIGKILL while the figures are being drawn: the old report.md, report.pdf and figures/ stay
    (only the temporary folder is left behind, for the next report to remove)."""
    from benchmarks.report import canvas

    folder = _copy(small_results, tmp_path / "run")
    before = _with_previous_report(folder)
    monkeypatch.setattr(canvas, "DPI", 40)  # in the forked command: the same drawing, fewer pixels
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
    assert [p.name for p in folder.glob(TMP_PREFIX + "*")] == [f"{TMP_PREFIX}{proc.pid}"]
    left = snapshot(folder)
    assert {k: v for k, v in left.items() if not k.startswith(TMP_PREFIX)} == before


def _children(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []


@pytest.mark.parametrize("when", ["workers-importing", "figures-drawn"])
def test_ctrl_c_of_a_report_drawing_in_worker_processes_is_one_line(
    when, replayed_results, tmp_path, monkeypatch
):
    """Ctrl-C reaches the whole process group, the drawing workers too (while they import the
    drawing modules, or draw): only the command answers, in one line, and the previous report
    stays. While the workers import: ``python -m benchmarks`` in a fresh interpreter, whose
    workers start without matplotlib. While they draw: the command in a forked copy of this
    process (:class:`Child`), which reaches its first figure without a fresh interpreter's
    imports."""
    folder = _copy(replayed_results, tmp_path / "out")
    old = _with_previous_report(folder)
    argv = ["report", str(folder), "--jobs", "2"]
    if when == "workers-importing":
        proc = subprocess.Popen(
            [sys.executable, "-m", "benchmarks", *argv],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # a process group of its own, as a terminal's job is
        )
        pid = proc.pid

        def ready() -> bool:
            return len(_children(proc.pid)) >= 2

    else:
        from benchmarks.report import canvas

        monkeypatch.setattr(canvas, "DPI", 40)  # the same drawing, fewer pixels
        child = Child(argv, tmp_path / "stderr", session=True)
        pid = child.pid

        def ready() -> bool:
            return bool(list(folder.glob(".report-tmp-*/figures/*.png")))

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not ready():
        time.sleep(0.002)
    os.killpg(pid, signal.SIGINT)
    if when == "workers-importing":
        err = proc.communicate(timeout=60)[1]
        code = proc.returncode
    else:
        code, err = child.wait(60), child.err
    assert code == 130, err[-3000:]
    assert err.splitlines() == [
        f"nmpcbench: interrupted; the previous report in {folder} is unchanged"
    ], err[-3000:]
    _assert_a_whole_report(folder, old)
