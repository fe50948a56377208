"""The robustness section and the summary's one row per seed study, on a small seed sweep run
here (four seeds of a noisy scenario, a few steps each), and absent from a run without one."""

from __future__ import annotations

import pandas as pd
import pytest
from guarantees_helpers import cli

from benchmarks.report.document import build
from benchmarks.report.fmt import fmt_rms
from benchmarks.report.model import Run, load_paper
from benchmarks.report.robust.seeds import seed_studies, study_table
from benchmarks.report.robust_section import TITLE, section_robust
from benchmarks.report.summary_section import SEED_NOTE, section_summary, summary_rows
from benchmarks.store.folder import ResultsFolder

SCENARIO = "robust_eight_noise_high"
SOLVERS = ("rcprop", "ipopt", "active_set")


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory) -> Run:
    out = tmp_path_factory.mktemp("seeds") / "out"
    argv = ["run", SCENARIO, *(a for s in SOLVERS for a in ("--solver", s))]
    argv += ["--set", "seed=0..3", "--set", "duration=0.25", "--no-suboptimality"]
    argv += ["--rounds", "1", "--max-rounds", "1", "--quiet", "--out", out]
    result = cli(argv, timeout=300)
    assert result.code == 0, result.err
    return Run(ResultsFolder(out).read(), load_paper())


def test_a_seed_sweep_is_one_study_over_its_seeds(seed_run):
    (study,) = seed_studies(seed_run)
    assert study.scenario == SCENARIO and study.base == "duration=0.25"
    assert study.settings == {s: f"seed={s};duration=0.25" for s in range(4)}
    table = study_table(seed_run, study)
    assert len(table) == 12 and set(table["solver"]) == set(SOLVERS)
    assert not table["failed"].any()
    # the robot's scalar RMS is its RMS position error
    row = table.iloc[0]
    assert row["rms"] == pytest.approx((row["rms_x"] ** 2 + row["rms_y"] ** 2) ** 0.5)


def test_the_section_has_per_solver_and_pair_tables_and_one_figure(seed_run):
    lines, figures = section_robust(seed_run, 7)
    text = "\n".join(lines)
    assert lines[0] == TITLE
    assert f"### {SCENARIO} (duration=0.25)" in lines
    plant = "The plant: `noise_std` = [0.01, 0.01, 0.025, 0.05, 0.05, 0.1]. Over seeds 0..3."
    assert plant in lines
    assert "every step was timed once (one solve a step," in text
    for name in ("RCPROP", "IPOPT (IP)", "active set (AS)"):
        assert any(line.startswith(f"| {name} | 4 | 0 (0%) |") for line in lines)
    pairs = [line for line in lines if " − " in line and line.startswith("| ")]
    assert [p.split(" | ")[0] for p in pairs] == [
        "| RCPROP − IPOPT (IP)",
        "| RCPROP − active set (AS)",
        "| IPOPT (IP) − active set (AS)",
    ]
    assert all(p.split(" | ")[1] == "4" for p in pairs)
    (fig,) = figures
    assert fig.drawer == "rms_distribution" and f"![Figure 7]({fig.rel})" in lines
    assert list(fig.args[1]) == list(SOLVERS) and fig.kwargs == {"ylabel": "RMS position error (m)"}
    doc = build(seed_run.results, "2026-01-01")
    assert doc.figures[-1].name == fig.name and TITLE in doc.markdown


def test_the_summary_shows_a_seed_study_as_one_row_per_solver(seed_run):
    rows = summary_rows(seed_run)
    assert [r[0] for r in rows] == [f"{SCENARIO} (duration=0.25), median over 4 seeds"] * 3
    (study,) = seed_studies(seed_run)
    summary = seed_run.summary
    ours = summary["settings"].isin(study.settings.values())
    rcprop = summary[(summary["solver"] == "rcprop") & ours]
    median_x = fmt_rms(pd.to_numeric(rcprop["rms_x"]).median())
    assert rows[0][1] == "RCPROP" and rows[0][-1].startswith(f"x {median_x} m, ")
    assert rows[0][2].endswith("(no interval)")
    assert any(SEED_NOTE in line for line in section_summary(seed_run))


def test_a_run_without_a_seed_study_has_no_robustness_section(small_results):
    run = Run(ResultsFolder(small_results).read(), load_paper())
    assert seed_studies(run) == []
    assert section_robust(run, 1) == ([], [])
    assert not any(SEED_NOTE in line for line in section_summary(run))


def test_the_rms_distribution_is_drawn_by_the_report_drawer(seed_run, tmp_path):
    from benchmarks.report.draw import draw_one

    (fig,) = section_robust(seed_run, 1)[1]
    draw_one((fig, tmp_path / "robust.png"))
    assert (tmp_path / "robust.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
