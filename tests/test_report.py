"""``nmpcbench report``: every section and table, a readable PDF, non-empty figures, bad folders.

The results folder is made by the real runner: ``eight`` for one second (20 steps), RCPROP and
IPOPT. One RCPROP step is then marked failed in the run's own file (status ``error``, its measured
time kept, as the runner records a failure) and the tables are rebuilt from ``runs/``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import report
from benchmarks.store import schema
from benchmarks.cli import main
from benchmarks.store.folder import ResultsDir

FAILED_STEP = 7
SHORT = ["--set", "duration=1.0", "--quiet"]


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
    ResultsDir(folder).rebuild()


@pytest.fixture(scope="module")
def reported(tmp_path_factory) -> Path:
    """A short real run with one failed step, reported once through the command line."""
    folder = _run(tmp_path_factory.mktemp("results") / "run")
    _fail_one_step(folder)
    assert main(["report", str(folder)]) == 0
    return folder


SECTIONS = [
    "## 1. Run",
    "## 2. Verdict",
    "## 3. The paper's tables",
    "## 4. Settings",
    "## 5. Figures",
    "## 6. Known limitations",
]


def test_markdown_has_every_section_and_table_in_order(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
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


def test_verdict_has_one_line_per_claim(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
    verdict = text.split("## 2. Verdict")[1].split("## 3.")[0]
    lines = [ln for ln in verdict.splitlines() if ln.startswith("- ")]
    assert len(lines) == len(report.load_paper()["claims"])
    assert '"completing iterations 12 to 17 times faster than NMPCIP", printed 17' in verdict
    assert "Not measured: eight_constrained did not run." in verdict
    assert "truncated" in verdict
    # the fixture's RCPROP failed a step: its speed ratios decide nothing
    assert "not decided, failed steps (RCPROP 1)" in verdict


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


def test_same_folder_same_report_but_the_date(reported: Path) -> None:
    first = (reported / report.REPORT_MD).read_text()
    assert main(["report", str(reported)]) == 0
    second = (reported / report.REPORT_MD).read_text()

    def strip(t: str) -> list[str]:
        return [ln for ln in t.splitlines() if not ln.startswith("- Report generated:")]

    assert strip(first) == strip(second)


def test_unfinished_folder_says_what_is_missing(reported: Path, tmp_path: Path) -> None:
    import shutil

    folder = tmp_path / "unfinished"
    shutil.copytree(reported, folder)
    run = json.loads((folder / schema.RUN_JSON).read_text())
    run["planned"].append(
        {"scenario": "eight_constrained", "settings": "default", "solver": "rcprop"}
    )
    run["complete"] = False
    run["finished"] = None
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    assert main(["report", str(folder)]) == 0
    text = (folder / report.REPORT_MD).read_text()
    assert "Unfinished sweep: 2 of 3 planned runs are on disk; missing: " in text
    assert "eight_constrained/default/rcprop" in text


def test_a_sweep_gets_its_parameter_figure(tmp_path: Path) -> None:
    folder = _run(tmp_path / "sweep", "--set", "rcprop.I_max=5,20", "--no-suboptimality")
    assert main(["report", str(folder)]) == 0
    assert (folder / report.FIGURES_DIR / "eight-sweep-rcprop.I_max.png").stat().st_size > 5000
    text = (folder / report.REPORT_MD).read_text()
    assert "against rcprop.I_max" in text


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
