"""``nmpcbench check``: doctored results fail naming each figure; noise inside the bands passes; a
baseline that cannot be used is one line and exit 2 (a regression is exit 1), and one with no
figures, which would check nothing, is refused."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks.cli import main
from benchmarks.harness.timing import TimingPlan
from benchmarks.regress import baseline as bl
from benchmarks.regress import check
from benchmarks.regress.measure import measure
from benchmarks.store import ResultsFolder
from benchmarks.store.schema import MEASURE_JSON

SETTINGS = "duration=1"


@pytest.fixture(scope="module")
def measurement(tmp_path_factory) -> Path:
    """A real, tiny measurement: one scenario, 20 steps, two timed solves of each."""
    out = tmp_path_factory.mktemp("check") / "m"
    return measure(["eight"], out, timing=TimingPlan(rounds=2), duration=1.0)


@pytest.fixture(scope="module")
def baseline_file(measurement: Path, tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("baseline") / "baseline.json"
    f.write_text(json.dumps(bl.make_baseline([check.collect(measurement)])), encoding="utf-8")
    return f


def doctored(measurement: Path, tmp_path: Path, solver: str, edit) -> Path:
    """A copy of ``measurement`` whose ``solver`` steps went through ``edit(steps) -> steps``, the
    tables rebuilt from the edited runs."""
    copy = tmp_path / "doctored"
    shutil.copytree(measurement, copy)
    rd = ResultsFolder(copy)
    for r in rd.records():
        if r.key.solver == solver:
            f = rd.runs / f"{r.id}.steps.csv"
            f.write_text(edit(pd.read_csv(f)).to_csv(index=False))
    rd.rebuild()
    return copy


def run_check(results: Path, baseline: Path, capsys) -> tuple[int, list[str]]:
    code = main(["check", str(results), "--baseline", str(baseline)])
    return code, [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("REGRESSED")]


def flagged(lines: list[str]) -> set[tuple[str, str]]:
    """(solver, figure) of every REGRESSED line."""
    out = set()
    for ln in lines:
        scenario, settings, solver, figure = ln.split(":")[0].split()[1:]
        assert (scenario, settings) == ("eight", SETTINGS)
        out.add((solver, figure))
    return out


def test_unchanged_passes(measurement: Path, baseline_file: Path, capsys) -> None:
    code, lines = run_check(measurement, baseline_file, capsys)
    assert code == 0 and lines == []


def test_rcprop_three_times_slower_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    def slower(s):
        s["solve_time_s"] *= 3.0
        return s

    code, lines = run_check(
        doctored(measurement, tmp_path, "rcprop", slower), baseline_file, capsys
    )
    assert code == 1
    assert flagged(lines) == {
        (s, f) for s in ("ipopt", "active_set") for f in ("ratio_median", "ratio_p95")
    }
    line = next(ln for ln in lines if " ipopt ratio_median:" in ln)
    assert "baseline" in line and "new" in line and "allowed" in line


def test_rcprop_looking_faster_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    def faster(s):
        s["solve_time_s"] /= 3.0
        return s

    code, lines = run_check(
        doctored(measurement, tmp_path, "rcprop", faster), baseline_file, capsys
    )
    assert code == 1 and ("ipopt", "ratio_median") in flagged(lines)


def test_ipopt_iterations_doubled_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    def doubled(s):
        s["iterations"] *= 2
        return s

    code, lines = run_check(
        doctored(measurement, tmp_path, "ipopt", doubled), baseline_file, capsys
    )
    assert code == 1 and flagged(lines) == {("ipopt", "iterations_mean")}


def test_rms_drift_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    def drifted(s):
        s["x"] += 0.005
        return s

    code, lines = run_check(
        doctored(measurement, tmp_path, "rcprop", drifted), baseline_file, capsys
    )
    assert code == 1 and flagged(lines) == {("rcprop", "rms_x")}


def test_failing_solver_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    def failing(s):
        s.loc[5:7, ["success", "converged"]] = False
        s.loc[5:7, "status"] = "failed"
        return s

    code, lines = run_check(
        doctored(measurement, tmp_path, "active_set", failing),
        baseline_file,
        capsys,
    )
    assert code == 1
    assert {("active_set", "failures"), ("active_set", "converged_steps")} <= flagged(lines)


def test_missing_figure_fails(measurement, baseline_file, tmp_path, capsys) -> None:
    data = json.loads(baseline_file.read_text())
    extra = dict(data["figures"][0], scenario="eight_constrained")
    data["figures"].append(extra)
    f = tmp_path / "b.json"
    f.write_text(json.dumps(data))
    code, lines = run_check(measurement, f, capsys)
    assert code == 1 and len(lines) == 1 and "new missing" in lines[0]


def _inside(entry: dict, fraction: float) -> float:
    """The baseline value moved ``fraction`` of the way to the upper (> 0) or lower (< 0) edge of
    its band, the edges as the band itself states them."""
    value = bl._num(entry["value"])
    if math.isnan(value):
        return value
    lo, hi = bl.Band.from_dict(entry["band"]).bounds(value)
    return value + fraction * ((hi if fraction > 0 else value) - (value if fraction > 0 else lo))


@pytest.mark.parametrize("seed", range(5))
def test_noise_inside_the_bands_passes(baseline_file: Path, seed: int) -> None:
    data = json.loads(baseline_file.read_text())
    rng = np.random.default_rng(seed)
    noisy = {}
    for e in data["figures"]:
        key = (e["scenario"], e["settings"], e["solver"], e["figure"])
        noisy[key] = _inside(e, float(rng.uniform(-0.95, 0.95)))
    assert check.compare(data, noisy) == []


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_just_outside_each_band_fails(baseline_file: Path, sign: float) -> None:
    data = json.loads(baseline_file.read_text())
    for e in data["figures"]:
        key = (e["scenario"], e["settings"], e["solver"], e["figure"])
        band = bl.Band.from_dict(e["band"])
        value = bl._num(e["value"])
        if math.isnan(value):
            continue
        edge = _inside(e, sign * 1.05)
        if not band.factor and band.atol == band.rtol == 0:
            edge = value + sign * max(1e-9, abs(value) * 1e-9)
        assert [b.key for b in check.compare({"figures": [e]}, {key: edge})] == [key]


def test_baseline_records_machine_and_versions(baseline_file: Path) -> None:
    data = json.loads(baseline_file.read_text())
    assert {"machine", "packages", "git_commit", "created", "figures"} <= set(data)
    assert data["packages"]["casadi"] != "not installed"
    kinds = {e["figure"]: e["kind"] for e in data["figures"]}
    assert kinds["ratio_median"] == kinds["ratio_p95"] == "timing"
    assert kinds["iterations_mean"] == kinds["rms_x"] == "deterministic"
    for e in data["figures"]:
        assert {"value", "band", "spread"} <= set(e)
        if e["kind"] == "timing":
            assert e["band"]["factor"] >= bl.MIN_FACTOR


def test_timing_band_widens_with_measured_spread() -> None:
    key = ("eight", SETTINGS, "ipopt", "ratio_median")
    runs = [bl.Measured({key: v}) for v in (40.0, 40.0, 60.0)]
    entry = bl.make_baseline(runs)["figures"][0]
    assert entry["value"] == 40.0
    assert entry["band"]["factor"] == pytest.approx(1.5**bl.SAFETY)
    assert entry["spread"]["max_deviation_factor"] == pytest.approx(1.5)


def test_measurement_describes_itself(measurement: Path) -> None:
    meta = json.loads((measurement / MEASURE_JSON).read_text())
    assert meta["kind"] == "nmpcbench-measure"
    assert (meta["repeats"], meta["block"], meta["duration_s"]) == (2, 40, 1.0)
    summary = ResultsFolder(measurement).read().summary
    assert (summary["rounds"] >= 2).all()  # more where a block ran only in disturbed spells


def test_not_a_results_folder(tmp_path: Path, baseline_file: Path, capsys) -> None:
    assert main(["check", str(tmp_path), "--baseline", str(baseline_file)]) == 2
    assert "neither a measurement" in capsys.readouterr().err


# -- a baseline that cannot be used ----------------------------------------------------------------
GOOD_FIGURE = {
    "scenario": "eight",
    "settings": SETTINGS,
    "solver": "rcprop",
    "figure": "steps",
    "kind": "deterministic",
    "value": 20,
    "band": {"atol": 0.0, "rtol": 0.0},
}


def _baseline(**figure):
    """A baseline of one figure, ``GOOD_FIGURE`` changed by ``figure`` (a key given ``...`` is
    left out)."""
    fig = {k: v for k, v in {**GOOD_FIGURE, **figure}.items() if v is not ...}
    return {"kind": bl.BASELINE_KIND, "version": 1, "figures": [fig]}


NOT_A_BASELINE = "not an nmpcbench baseline (no kind 'nmpcbench-baseline')"
NOT_A_LIST = "not an nmpcbench baseline (figures is not a list)"
FIGURE = "figures[0] (eight duration=1 rcprop steps): "
BROKEN_BASELINES = [
    ("list", [1, 2], NOT_A_BASELINE),
    ("string", "baseline", NOT_A_BASELINE),
    ("number", 3, NOT_A_BASELINE),
    ("no-kind", {"figures": []}, NOT_A_BASELINE),
    ("no-figures", {"kind": bl.BASELINE_KIND, "version": 1}, NOT_A_LIST),
    ("figures-table", {"kind": bl.BASELINE_KIND, "version": 1, "figures": {"a": 1}}, NOT_A_LIST),
    ("figures-string", {"kind": bl.BASELINE_KIND, "version": 1, "figures": "abc"}, NOT_A_LIST),
    ("empty", {"kind": bl.BASELINE_KIND, "version": 1, "figures": []}, "baseline has no figures"),
    ("version", {**_baseline(), "version": 7}, "baseline version 7"),
    ("entry-not-table", {**_baseline(), "figures": ["steps"]}, "figures[0]: not a table"),
    ("missing-key", {**_baseline(), "figures": [{"scenario": "eight"}]}, "figures[0]: no settings"),
    ("value-text", _baseline(value="fast"), FIGURE + "value must be a number or null, got 'fast'"),
    ("value-bool", _baseline(value=True), FIGURE + "value must be a number or null"),
    ("no-band", _baseline(band=...), FIGURE + "no band"),
    ("band-number", _baseline(band=3), FIGURE + "band must hold factor, or atol and rtol, got 3"),
    ("band-text", _baseline(band="x2"), FIGURE + "band must hold factor"),
    ("band-empty", _baseline(band={}), FIGURE + "band must hold factor"),
    ("band-negative", _baseline(band={"atol": -1}), "band atol must be a number >= 0"),
    ("band-factor", _baseline(band={"factor": 0.5}), "band factor must be >= 1"),
    (
        "band-factor-text",
        _baseline(band={"factor": "wide"}),
        FIGURE + "band factor must be a number >= 0, got 'wide'",
    ),
    ("unknown-figure", _baseline(figure="speed"), "unknown figure 'speed'"),
    (
        "duplicate",
        {**_baseline(), "figures": [GOOD_FIGURE, GOOD_FIGURE]},
        "a second entry for this figure",
    ),
]


@pytest.mark.parametrize(
    "data,message", [b[1:] for b in BROKEN_BASELINES], ids=[b[0] for b in BROKEN_BASELINES]
)
def test_a_broken_baseline_is_one_line_and_exit_2(measurement, tmp_path, capsys, data, message):
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps(data))
    assert main(["check", str(measurement), "--baseline", str(f)]) == 2
    out, err = capsys.readouterr()
    assert err.startswith(f"nmpcbench: error: {f}: ") and err.count("\n") == 1, err
    assert message in err and "Traceback" not in err, err
    assert out == ""


def test_a_usable_baseline_of_one_figure_checks(measurement, tmp_path, capsys):
    """The control: one good figure, within its band."""
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps(_baseline()))
    assert main(["check", str(measurement), "--baseline", str(f)]) == 0
    out = capsys.readouterr().out
    assert f"check: all 1 figures within their bands (baseline {f})" in out


def test_the_committed_baseline_loads():
    from benchmarks.regress.baseline import BASELINE_PATH, load_baseline

    assert len(load_baseline(BASELINE_PATH)["figures"]) > 0
