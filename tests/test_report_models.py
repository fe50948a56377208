"""The report of a results folder of another model than the paper's robot, and of several models
mixed: the model's tracked states and inputs against time, its RMS errors in a measured-only table
with the form of the limits each solver solved, the paper's tables for the robot's scenarios alone.

Two folders are run once each, small (three steps of a ten-stage horizon, one timed solve a step):
the pendulum on a cart alone, and the robot's ``eight`` beside it in one sweep. Their reports' text
is built without drawing (:func:`benchmarks.report.document.build`); the figures of the pendulum's
own drawer are drawn from the mixed folder, whose step table holds the union of both models'
columns.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from guarantees_helpers import cli, figure_links

from benchmarks.report.document import Document, build
from benchmarks.report.figures import figure_name
from benchmarks.report.precision import closed_loop_points, precision_steps
from benchmarks.store import ResultsFolder
from benchmarks.store.keys import SweepPoint
from benchmarks.store.schema import RUN_JSON

#: Small enough to run in about a second: three steps, a ten-stage horizon, one timed solve.
SMALL = ["--set", "duration=0.06", "--set", "Np=10", "--set", "Nc=10", "--rounds", "1"]
RUN = ["--solver", "rcprop", "--solver", "ipopt", *SMALL, "--no-suboptimality", "--quiet"]
#: The settings label of both folders' runs, and the title of the pendulum's measured table.
SETTINGS = "duration=0.06;Np=10;Nc=10"
TABLE = f"Measured figures, scenario cartpole_balance, settings {SETTINGS}."


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory) -> Path:
    """The pendulum on a cart (balance) with RCPROP and IPOPT."""
    out = tmp_path_factory.mktemp("cartpole") / "out"
    res = cli(["run", "cartpole_balance", *RUN, "--jobs", "1", "--out", out], timeout=300)
    assert res.code == 0, res.err[-3000:]
    return out


@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> Path:
    """The robot's eight and the pendulum on a cart in one sweep."""
    out = tmp_path_factory.mktemp("mixed") / "out"
    argv = ["run", "eight", "cartpole_balance", *RUN, "--jobs", "1", "--out", out]
    res = cli(argv, timeout=300)
    assert res.code == 0, res.err[-3000:]
    return out


@pytest.fixture(scope="module")
def cartpole_doc(cartpole: Path) -> Document:
    return build(ResultsFolder(cartpole).read(), "now")


@pytest.fixture(scope="module")
def mixed_doc(mixed: Path) -> Document:
    return build(ResultsFolder(mixed).read(), "now")


def _markdown(folder: Path) -> str:
    return build(ResultsFolder(folder).read(), "now").markdown


def _table(markdown: str, title: str) -> dict[str, list[str]]:
    """The rows of the table titled ``title`` (its bold line), by their first cell."""
    lines = markdown.splitlines()
    start = lines.index(f"**{title}**")
    rows = {}
    for line in lines[start + 1 :]:
        if rows and not line.startswith("|"):
            break
        if line.startswith("| ") and not line.startswith("| ---"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows[cells[0]] = cells[1:]
    return rows


def test_a_cartpole_report_tables_its_tracked_states(cartpole: Path, cartpole_doc) -> None:
    md = cartpole_doc.markdown
    assert "## 3. The paper's tables beside this run's" in md
    assert "### Scenario cartpole_balance (model cartpole): measured only" in md
    assert "RMS errors of the model's tracked states (p, theta)" in md
    rows = _table(md, TABLE)
    assert rows["figure"] == ["RCPROP here", "IPOPT (IP) here"]
    summary = pd.read_csv(cartpole / "summary.csv").set_index("solver")
    for state, unit in (("p", "m"), ("theta", "rad")):  # the units the model declares
        expected = [f"{summary.loc[s, f'rms_{state}']:.4f}" for s in ("rcprop", "ipopt")]
        assert rows[f"RMS error {state} ({unit})"] == expected
    assert not any(r.startswith("RMS error v") for r in rows)  # tracked states only
    # constraints = "native": IPOPT takes |F| <= 80 hard, RCPROP its exterior penalty
    assert rows["Limits solved as"] == ["penalty", "hard"]
    assert rows["Failed steps"] == ["0 of 3", "0 of 3"]
    # nothing of the robot or its paper: no table, claim, position or limit keys of its own
    assert "### Table" not in md and "Mx (m)" not in md and "NMPCPROP" not in md
    assert "No scenario of this run is of the paper's robot (its models: cartpole)" in md
    assert "Model cartpole: the simulated plant is the controller's own model" in md
    assert "The paper's solvers absent" not in md


def test_a_cartpole_report_has_its_signals_against_time(cartpole_doc: Document) -> None:
    doc = cartpole_doc
    names = [f.name for f in doc.figures]
    kinds = ["trajectory", "states", "errors", "time-distribution", "time-along-run"]
    assert names[:5] == [figure_name(k, "cartpole_balance", SETTINGS) for k in kinds]
    assert not {figure_name(k, "cartpole_balance", SETTINGS) for k in ("path", "inputs")} & {*names}
    assert [Path(link).stem for link in figure_links(doc.markdown)] == names
    where = f"cartpole_balance ({SETTINGS})"
    captions = [f.caption for f in doc.figures[:3]]
    assert captions[0].startswith(
        f"Tracked states (p, theta) with their references, and the inputs (F) applied, against "
        f"time, {where}, every solver"
    )
    assert captions[1].startswith("Every state of model cartpole with its reference against time")
    assert captions[2].startswith("Tracking errors (system minus reference) of p, theta")
    panels = [f.kwargs["panels"] for f in doc.figures[:3]]
    assert [c for c, _, _ in panels[1]] == ["p", "theta", "v", "dtheta"]
    assert panels[2] == [("p", "error p (m)", "error"), ("theta", "error theta (rad)", "error")]


def test_a_mixed_folder_has_the_papers_table_for_the_robot_alone(mixed_doc: Document) -> None:
    md = mixed_doc.markdown
    assert "### Table 1: scenario eight" in md
    assert "### Scenario cartpole_balance (model cartpole): measured only" in md
    assert "### Scenario eight (model" not in md  # the robot's scenario has the paper's table
    rows = _table(md, TABLE)
    assert set(rows) >= {"RMS error p (m)", "RMS error theta (rad)", "Limits solved as"}
    assert not any(r.startswith("RMS error x") for r in rows)  # the robot's are in its own table
    assert all(cell != "—" for cell in rows["RMS error p (m)"])
    names = {Path(link).stem for link in figure_links(md)}
    assert figure_name("path", "eight", SETTINGS) in names
    assert figure_name("trajectory", "cartpole_balance", SETTINGS) in names
    assert figure_name("path", "cartpole_balance", SETTINGS) not in names
    assert "Model cartpole: the simulated plant" in md and "Tables 3 and 4" not in md


def test_a_mixed_folders_cartpole_figures_draw_from_the_union_of_columns(
    mixed_doc: Document, tmp_path: Path
) -> None:
    from benchmarks.report import canvas, draw

    doc = mixed_doc
    names = [figure_name(k, "cartpole_balance", SETTINGS) for k in ("trajectory", "errors")]
    figures = [f for f in doc.figures if f.name in names]
    (steps, _), panels = figures[0].args, figures[0].kwargs["panels"]
    assert set(steps["scenario"]) == {"cartpole_balance"} and steps["p"].notna().all()
    assert steps["x"].isna().all()  # the robot's column, empty in the pendulum's rows
    assert panels == [
        ("p", "p (m)", "state"),
        ("theta", "theta (rad)", "state"),
        ("F", "F (N)", "input"),
    ]
    dpi, canvas.DPI = canvas.DPI, 40  # the same drawing, fewer pixels: a faster test
    try:
        draw.draw_figures(figures, tmp_path, workers=1)
    finally:
        canvas.DPI = dpi
    for fig in figures:
        assert (tmp_path / fig.rel).stat().st_size > 1000, fig.name


def test_the_formulation_is_the_one_each_runs_mark_records(cartpole: Path, tmp_path) -> None:
    folder = tmp_path / "out"
    shutil.copytree(cartpole, folder)
    marks = sorted((folder / "runs").glob("*.json"))
    assert {json.loads(m.read_text())["signals"]["formulation"] for m in marks} == {
        "hard",
        "penalty",
    }
    for m in marks:  # as if both had solved the penalties
        mark = json.loads(m.read_text())
        mark["signals"]["formulation"] = "penalty"
        m.write_text(json.dumps(mark))
    rows = _table(_markdown(folder), TABLE)
    assert rows["Limits solved as"] == ["penalty", "penalty"]
    meta = json.loads((folder / RUN_JSON).read_text())
    for params in meta["scenarios"]["cartpole_balance"].values():
        params["constraints"] = "none"
    (folder / RUN_JSON).write_text(json.dumps(meta))
    assert "The scenario's constraints are `none`." in _markdown(folder)


def test_only_a_robot_scenario_must_name_the_robots_limits(mixed: Path, tmp_path, capsys) -> None:
    folder = tmp_path / "out"
    shutil.copytree(mixed, folder)
    meta = json.loads((folder / RUN_JSON).read_text())
    for params in meta["scenarios"]["cartpole_balance"].values():
        del params["Fmax"]  # a limit key of the model's: the report reads none
    (folder / RUN_JSON).write_text(json.dumps(meta))
    assert "measured only" in _markdown(folder)
    del meta["scenarios"]["eight"][SETTINGS]["wmax"]
    (folder / RUN_JSON).write_text(json.dumps(meta))
    assert cli(["report", folder, "--print-markdown"]).err == (
        f"nmpcbench: error: {folder}: run.json: scenarios.eight.{SETTINGS} has no wmax\n"
    )


def test_closed_loop_points_hold_the_rms_of_every_models_states() -> None:
    n = 4
    rows = []
    for scenario, states in (("eight", ("x", "y")), ("cartpole_balance", ("p", "theta"))):
        key = {"scenario": scenario, "settings": "default", "solver": "rcprop"}
        d = pd.DataFrame(key, index=range(n))
        d["step"], d["solve_time_s"], d["suboptimality"] = range(n), 1e-3, np.nan
        d["success"], d["mode"] = True, "closed_loop"
        for k, s in enumerate(states):
            d[s], d[s + "_ref"] = 0.1 * (k + 1), 0.0
        rows.append(d)
    steps = pd.concat(rows, ignore_index=True)  # the union of columns: empty cells elsewhere
    frame = precision_steps(steps, {"default": SweepPoint()})
    cl = closed_loop_points(frame).set_index("scenario")
    assert cl.loc["cartpole_balance", "rms_p"] == pytest.approx(0.1)
    assert cl.loc["cartpole_balance", "rms_theta"] == pytest.approx(0.2)
    assert cl.loc["eight", "rms_y"] == pytest.approx(0.2)
    assert np.isnan(cl.loc["eight", "rms_p"]) and np.isnan(cl.loc["cartpole_balance", "rms_x"])
