"""``nmpcbench report``: every section and table, a readable PDF, non-empty figures, bad folders.

The results folder is fabricated here, valid per :mod:`benchmarks.schema`: a short loop of two
solvers on ``eight``, one step of which failed (it keeps its measured time).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks import report, schema
from benchmarks.cli import main

SOLVERS = ("rcprop", "ipopt")
N_STEPS = 20
T = 0.05


def _fabricate(folder: Path, solvers=SOLVERS, complete: bool = True) -> Path:
    """A small results folder: ``eight`` for a second, two solvers, rcprop's step 7 failed."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    t = np.arange(N_STEPS) * T
    P = 24.0
    w = 2 * np.pi / P
    ref = {
        "x_ref": -2 * np.sin(w * t),
        "y_ref": np.sin(2 * w * t),
        "theta_ref": 0 * t,
        "vx_ref": -2 * w * np.cos(w * t),
        "vy_ref": 2 * w * np.cos(2 * w * t),
        "omega_ref": 0 * t,
    }
    steps, iters, summary = [], [], []
    for k, solver in enumerate(solvers):
        decay = np.exp(-t / (0.3 + 0.1 * k))
        d = pd.DataFrame(
            {
                "scenario": "eight",
                "settings": "default",
                "solver": solver,
                "step": np.arange(N_STEPS),
                "t": t,
                **ref,
            }
        )
        d["x"] = d["x_ref"] - 0.35 * decay
        d["y"] = d["y_ref"] - 0.2 * decay
        d["theta"] = 0.01 * decay
        for c in ("vx", "vy", "omega"):
            d[c] = d[c + "_ref"] * (1 - decay)
        for c in schema.INPUT_COLUMNS:
            d[c] = rng.normal(0, 0.5, N_STEPS) * decay
        base = 2e-5 if solver == "rcprop" else 6e-4
        d["solve_time_s"] = base * (1 + 0.2 * rng.random(N_STEPS))
        d.loc[0, "solve_time_s"] = base * 8
        d["solver_time_s"] = np.nan
        d["iterations"] = 20 if solver == "rcprop" else 8
        d["cost"] = 10 * decay + 0.1
        d["reference_cost"] = d["cost"] / (1 + (1e-4 if solver == "rcprop" else 1e-9))
        d["suboptimality"] = d["cost"] / d["reference_cost"] - 1
        d["grad_inf"] = 1e-3
        d["kkt"] = 1e-3 if solver == "rcprop" else 1e-9
        d["violation"] = 0.0
        d["success"] = True
        d["converged"] = solver != "rcprop"
        d["status"] = "budget_exhausted" if solver == "rcprop" else "converged"
        if solver == "rcprop":
            d.loc[7, ["success", "converged", "status"]] = [False, False, "error"]
        steps.append(d[schema.STEP_COLUMNS])
        for step in range(N_STEPS):
            n_it = 20 if solver == "rcprop" else 8
            for i in range(n_it):
                iters.append(
                    {
                        "scenario": "eight",
                        "settings": "default",
                        "solver": solver,
                        "step": step,
                        "iteration": i,
                        "cost": 0.1 + 10 * math.exp(-i / 3) * math.exp(-step * T),
                        "measure": 10 * math.exp(-i),
                        "delta_min": np.nan,
                        "delta_max": np.nan,
                        "backtrack": 0,
                        "time_s": np.nan,
                    }
                )
        e = d[["x", "y", "theta"]].to_numpy() - d[["x_ref", "y_ref", "theta_ref"]].to_numpy()
        rms = np.sqrt((e**2).mean(axis=0))
        times = d["solve_time_s"]
        summary.append(
            {
                "scenario": "eight",
                "settings": "default",
                "solver": solver,
                "steps": N_STEPS,
                "failures": int((~d["success"]).sum()),
                "converged_steps": int(d["converged"].sum()),
                "budget_exhausted_steps": int((d["status"] == "budget_exhausted").sum()),
                "time_mean_s": times.mean(),
                "time_median_s": times.median(),
                "time_p95_s": times.quantile(0.95),
                "time_max_s": times.max(),
                "time_cold_s": times.iloc[0],
                "time_shgeom_s": times.median(),
                "ratio_mean": np.nan,
                "ratio_median": np.nan,
                "ratio_max": np.nan,
                "iterations_mean": d["iterations"].mean(),
                "rms_x": rms[0],
                "rms_y": rms[1],
                "rms_theta": rms[2],
                "subopt_median": d["suboptimality"].median(),
                "subopt_max": d["suboptimality"].max(),
                "max_violation": 0.0,
                "build_time_s": 0.2,
                "run_status": "ok",
            }
        )
    summary_df = pd.DataFrame(summary)
    rc = summary_df[summary_df["solver"] == "rcprop"].iloc[0]
    for m in ("mean", "median", "max"):
        summary_df[f"ratio_{m}"] = summary_df[f"time_{m}_s"] / rc[f"time_{m}_s"]
    pd.concat(steps).to_csv(folder / schema.STEPS_CSV, index=False)
    pd.DataFrame(iters, columns=schema.ITERATION_COLUMNS).to_csv(
        folder / schema.ITERATIONS_CSV, index=False
    )
    summary_df[schema.SUMMARY_COLUMNS].to_csv(folder / schema.SUMMARY_CSV, index=False)
    planned = [{"scenario": "eight", "settings": "default", "solver": s} for s in solvers]
    run = {
        "schema_version": schema.SCHEMA_VERSION,
        "command": ["nmpcbench", "run", "eight", "--out", str(folder)],
        "invocations": [
            {
                "command": ["nmpcbench", "run", "eight"],
                "started": "2025-01-01T00:00",
                "finished": "2025-01-01T00:01",
            }
        ],
        "started": "2025-01-01T00:00:00",
        "finished": "2025-01-01T00:01:00" if complete else None,
        "complete": complete,
        "planned": planned,
        "done": planned,
        "scenarios": {
            "eight": {
                "default": {
                    "T": T,
                    "Np": 6,
                    "Nc": 3,
                    "Q": [75, 75, 75, 5, 5, 5],
                    "R": [0.01, 0.01, 0.01],
                    "constraints": False,
                    "blocking": "hold",
                    "period": 24.0,
                    "duration": 1.0,
                    "q0": [-0.35, -0.2, 0, 0, 0, 0],
                    "paper_table": 1,
                    "title": "eight",
                }
            }
        },
        "solvers": {s: {"options": {"I_max": 20}, "non_default": {}, "notes": ""} for s in solvers},
        "choices": {"sampling time T": {"value": 0.05, "why": "reproduces Table 1"}},
        "timing": {"boundary": "perf_counter_ns around the solve call"},
        "machine": {
            "cpu": "test CPU",
            "cores": 2,
            "memory_gib": 4.0,
            "os": "Linux",
            "python": "3.11",
        },
        "packages": {"casadi": "3.6"},
        "git_commit": "abc123",
    }
    (folder / schema.RUN_JSON).write_text(json.dumps(run, indent=1))
    return folder


@pytest.fixture(scope="module")
def reported(tmp_path_factory) -> Path:
    """A fabricated results folder, reported once through the command line."""
    folder = _fabricate(tmp_path_factory.mktemp("results") / "run")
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


def test_markdown_has_every_section_in_order(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
    positions = [text.index(s) for s in SECTIONS]
    assert positions == sorted(positions)
    assert "Table 1: unconstrained" in text
    assert "Failed steps: rcprop on eight/default: 1 of 20 (error 1)" in text


def test_verdict_lines_quote_the_paper(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
    assert "completing iterations 12 to 17 times faster than NMPCIP" in text
    assert "Table 2" in text and "not measured" in text


def test_pdf_opens_and_holds_the_verdict(reported: Path) -> None:
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(reported / report.REPORT_PDF)
    text = " ".join(p.extract_text() for p in reader.pages)
    assert "Verdict" in text
    assert "12 to 17 times faster" in " ".join(text.split())


def test_every_figure_is_a_non_empty_png(reported: Path) -> None:
    text = (reported / report.REPORT_MD).read_text()
    figures = sorted((reported / report.FIGURES_DIR).glob("*.png"))
    assert figures
    for f in figures:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 1000
        assert f"{report.FIGURES_DIR}/{f.name}" in text


def test_unfinished_folder_says_what_is_missing(tmp_path: Path) -> None:
    folder = _fabricate(tmp_path / "run", complete=False)
    run = json.loads((folder / schema.RUN_JSON).read_text())
    run["planned"].append(
        {"scenario": "eight_constrained", "settings": "default", "solver": "rcprop"}
    )
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    assert main(["report", str(folder)]) == 0
    text = (folder / report.REPORT_MD).read_text()
    assert "Unfinished sweep: 2 of 3 planned runs" in text
    assert "eight_constrained/default/rcprop" in text


def test_not_a_results_folder_is_one_line_exit_2(tmp_path: Path, capsys) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nmpcbench: error:") and err.count("\n") == 1
