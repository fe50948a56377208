"""``nmpcbench report``: the per-run files are the truth, and an interrupted report leaves the
previous one whole.

Issue "Nothing lost, nothing mixed", cases 3 (the report trusts the top-level tables), 4 (an
interrupted report destroys the previous one; Ctrl-C prints the run command's message) and 7
(``report`` on a folder it cannot write: one line, not a traceback).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from guarantees_helpers import (
    ERROR_PREFIX,
    TINY_RUN,
    assert_one_line_error,
    assert_unchanged,
    cli,
    cut_mid_row,
    cut_to_rows,
    figure_links,
    snapshot,
)

#: The previous report of a folder: 18 figures, as the issue's sweep had.
OLD_FIGURES = [f"figures/old-{i:02d}.png" for i in range(1, 19)]
OLD_MD = "# the previous report\n\n" + "".join(
    f"![Figure {i}]({f})\n\n" for i, f in enumerate(OLD_FIGURES, 1)
)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """A finished results folder: one run of RCPROP on ``eight``, four steps, none failed."""
    out = tmp_path_factory.mktemp("tiny") / "out"
    res = cli([*TINY_RUN, "--out", out])
    assert res.code == 0, res.err
    return out


def _copy(tiny: Path, dest: Path) -> Path:
    shutil.copytree(tiny, dest)
    return dest


def _with_previous_report(folder: Path) -> dict[str, bytes | None]:
    (folder / "figures").mkdir(exist_ok=True)
    for i, f in enumerate(OLD_FIGURES, 1):
        (folder / f).write_bytes(b"\x89PNG previous figure %d\n" % i)
    (folder / "report.md").write_text(OLD_MD, encoding="utf-8")
    (folder / "report.pdf").write_bytes(b"%PDF-1.4 the previous report\n")
    return snapshot(folder)


def _assert_a_whole_report(folder: Path, old: dict[str, bytes | None]) -> None:
    """Either the previous report, every file of it as it was, or a new one whose every figure
    exists: never the previous text pointing at figures that are gone."""
    md = (folder / "report.md").read_text(encoding="utf-8")
    if md == OLD_MD:
        for rel in [*OLD_FIGURES, "report.pdf"]:
            assert (folder / rel).is_file(), f"the previous report.md is kept, but {rel} is gone"
            assert (folder / rel).read_bytes() == old[rel], f"{rel} of the previous report changed"
    else:
        links = figure_links(md)
        missing = [rel for rel in links if not (folder / rel).is_file()]
        assert not missing, f"the new report.md embeds missing figures: {missing[:5]}"
        assert (folder / "report.pdf").is_file()


# -- 3. the per-run files are the truth ----------------------------------------------------------
@pytest.fixture(scope="module")
def torn(tiny, tmp_path_factory):
    """The tiny folder with the last row of steps.csv cut mid-line and summary.csv deleted (both
    left as a killed writer or a careless hand leaves them), and its report's Markdown (printed:
    the figures and the PDF have nothing to say about the tables)."""
    folder = _copy(tiny, tmp_path_factory.mktemp("torn") / "out")
    lines = (folder / "steps.csv").read_text().rstrip("\n").split("\n")
    lines[-1] = lines[-1][: len(lines[-1]) // 2]
    (folder / "steps.csv").write_text("\n".join(lines))
    (folder / "summary.csv").unlink()
    before = snapshot(folder)
    res = cli(["report", folder, "--print-markdown"], timeout=300)
    return res, folder, before


def _report_or_refusal(torn) -> str | None:
    res, folder, before = torn
    if res.code == 2:  # refusing the disagreeing tables is allowed: one line, nothing written
        assert_one_line_error(res)
        assert_unchanged(before, folder, "the refused folder")
        return None
    assert res.code == 0 and "Traceback" not in res.err, res.err[-3000:]
    assert_unchanged(before, folder, "a folder whose Markdown was printed")
    return res.out


def test_a_torn_steps_row_is_no_failed_step(torn):
    md = _report_or_refusal(torn)
    if md is not None:
        invented = re.findall(r"(?im)^.*fail\w*.*\b[1-9]\d* of \d+.*$", md)
        assert not invented, f"the report counts a failed step that never happened: {invented}"


def test_a_deleted_summary_loses_no_finished_run(torn):
    md = _report_or_refusal(torn)
    if md is not None:
        lost = re.findall(r"(?im)^.*\bno runs?\b.*\bfinished.*$", md)
        assert not lost, f"the report says no run finished, with one on disk: {lost}"


# -- 4. an interrupted report leaves the previous one whole --------------------------------------
# -- 7. a folder the report cannot write ---------------------------------------------------------
def test_report_on_a_read_only_folder_is_one_line(tiny, tmp_path):
    """Read-only even for root: the folder is made immutable (chattr +i); where the file system has
    no such attribute, report.md is a folder and figures a file instead."""
    folder = _copy(tiny, tmp_path / "out")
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
    assert res.lines[0].startswith(ERROR_PREFIX)
    assert_unchanged(before, folder, "the read-only folder")


# -- a per-run table that does not match its mark: one line, for the report and --precision-from -
@pytest.fixture(scope="module")
def replayed(tmp_path_factory) -> Path:
    """A finished folder of replayed steps (RCPROP on its own recorded closed loop): what
    ``--precision-from`` reads."""
    out = tmp_path_factory.mktemp("replayed") / "out"
    res = cli([*TINY_RUN, "--set", "replay=rcprop", "--out", out])
    assert res.code == 0, res.err
    return out


CUTS = {
    "steps cut mid-row": ("steps.csv", cut_mid_row, "cut"),
    "steps short of the mark": ("steps.csv", cut_to_rows, "records 4 steps"),
    "iterations cut mid-row": ("iterations.csv", cut_mid_row, "cut"),
}


@pytest.mark.parametrize("how", list(CUTS))
@pytest.mark.parametrize("as_study", [False, True], ids=["report", "precision-from"])
def test_a_per_run_table_cut_short_is_one_line(how, as_study, tiny, replayed, tmp_path):
    suffix, cut, says = CUTS[how]
    folder = _copy(replayed, tmp_path / "cut")
    (table,) = (folder / "runs").glob(f"*.{suffix}")
    cut(table)
    before = snapshot(folder)
    argv = ["report", tiny, "--precision-from", folder] if as_study else ["report", folder]
    res = cli([*argv, "--print-markdown"], timeout=300)
    assert_one_line_error(res, table.name, says, "--resume")
    assert_unchanged(before, folder, "the folder with the cut table")


# -- figure file names hold no user text -----------------------------------------------------------
@pytest.fixture(scope="module")
def long_text_study(tmp_path_factory) -> Path:
    """A work-precision study without the suboptimality reference, its scenario given a
    300-character description full of slashes, reported with its figures (one run and one
    report serve the two tests below)."""
    out = tmp_path_factory.mktemp("long") / "study"
    text = "a/b " * 75
    study = ["--precision", "--ladder", "rcprop.I_max=5", "--ladder", "ipopt.tol=1e-4"]
    res = cli(
        [*TINY_RUN, "--solver", "ipopt", *study, "--set", f'description="{text}"', "--out", out],
        timeout=300,
    )
    assert res.code == 0, res.err[-3000:]
    res = cli(["report", out, "--jobs", "1"], timeout=300)
    assert res.code == 0 and res.err == "", res.err[-3000:]
    return out


def test_figure_names_do_not_grow_with_a_long_description(long_text_study):
    links = figure_links((long_text_study / "report.md").read_text(encoding="utf-8"))
    assert links and all((long_text_study / rel).is_file() for rel in links)
    assert max(len(Path(rel).name) for rel in links) <= 40, links
    assert not any("a_b" in rel or "description" in rel for rel in links), links


# -- a work-precision study without the suboptimality reference reports, saying why -------------
def test_a_precision_study_without_suboptimality_reports_without_an_accuracy_axis(
    long_text_study,
):
    md = (long_text_study / "report.md").read_text(encoding="utf-8")
    assert md.count("No replayed step here has a finite suboptimality") == 2  # study, profile
    assert "![Figure" in md and all((long_text_study / rel).is_file() for rel in figure_links(md))


# -- the report says what a replay's source ran, and marks a source solver whose runs failed -----
def test_a_replay_of_a_source_whose_own_runs_failed_says_so(tmp_path):
    f = (
        tmp_path / "bad_ipopt.toml"
    )  # IPOPT's own runs cannot build; the replayed loop (defaults) runs
    f.write_text("duration = 0.2\n[solvers.ipopt]\nnative = {no_such_option = 1}\n")
    out = tmp_path / "out"
    argv = ["run", f, "--solver", "rcprop", "--solver", "ipopt", "--set", "replay=ipopt"]
    res = cli([*argv, "--no-suboptimality", "--quiet", "--out", out])
    assert res.code == 0, res.err[-3000:]
    res = cli(["report", out, "--print-markdown"], timeout=300)
    assert res.code == 0 and res.err == "", res.err[-3000:]
    assert "replaying IPOPT (IP)'s closed loop at its default options" in res.out
    (line,) = [ln for ln in res.out.splitlines() if "every run of IPOPT (IP)" in ln]
    assert line.startswith("- bad_ipopt: every run of IPOPT (IP) at the scenario's options failed")
    assert "build failed" in line and line.endswith("IPOPT (IP)'s at its default options.")


def _children(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []


@pytest.mark.parametrize("when", ["workers-importing", "figures-drawn"])
def test_ctrl_c_of_a_report_drawing_in_worker_processes_is_one_line(when, replayed, tmp_path):
    """Ctrl-C reaches the whole process group, the drawing workers too (while they import the
    drawing modules, or draw): only the command answers, in one line, and the previous report
    stays."""
    import os
    import signal
    import sys
    import time

    folder = _copy(replayed, tmp_path / "out")
    old = _with_previous_report(folder)
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmarks", "report", str(folder), "--jobs", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a process group of its own, as a terminal's job is
    )

    def ready() -> bool:
        if when == "workers-importing":
            return len(_children(proc.pid)) >= 2
        return bool(list(folder.glob(".report-tmp-*/figures/*.png")))

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not ready():
        time.sleep(0.002)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err[-3000:]
    assert err.splitlines() == [
        f"nmpcbench: interrupted; the previous report in {folder} is unchanged"
    ], err[-3000:]
    _assert_a_whole_report(folder, old)
