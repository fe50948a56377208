"""The work-precision analysis and its report section, on hand-made tables.

Every table here is written by hand, so each expected figure can be read off the test: the ratio at
equal accuracy (and "no setup reaches it"), the fastest setup at an accuracy level, a failed step
moving a p95 to infinity and a performance profile down, the floor rule, the settings labels the
harness writes, the section present with replayed steps and absent without, and each kind of figure
drawn. Nothing runs a solver; only the drawing test imports matplotlib.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks.report import precision as P
from benchmarks.report.document import build
from benchmarks.report.figures import figure_name
from benchmarks.report.model import Run, load_paper
from benchmarks.report.precision_section import TITLE, section_precision
from benchmarks.report.verdict import UNEQUAL, section_verdict
from benchmarks.store import Results, RunKey, RunMeta, SweepPoint, schema
from benchmarks.store.summary import add_ratios, summarize_run

REPLAY = "replay=ipopt"
#: The sweep point of every settings label of the hand-made tables (run.json's ``points``).
POINTS = {
    p.label: p
    for p in (
        SweepPoint({"replay": "ipopt"}),
        SweepPoint({"rcprop.I_max": 1, "replay": "ipopt"}),
        SweepPoint({"rcprop.I_max": 5, "replay": "ipopt"}),
        SweepPoint({"rcprop.I_max": 50, "replay": "ipopt"}),
        SweepPoint({"ipopt.tol": 0.0001, "replay": "ipopt"}),
        SweepPoint({"ipopt.tol": 0.01, "replay": "ipopt"}),
        SweepPoint({"active_set.max_iter": 1, "replay": "ipopt"}),
        SweepPoint({"suboptimality": False}),
        SweepPoint({"rcprop.I_max": 5, "suboptimality": False}),
    )
}

#: The store's ratio columns divide by a base that a hand-made run may lack: NaN, as meant.
pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered in divide")


# -- hand-made tables --------------------------------------------------------------------------


def _steps(
    scenario: str,
    settings: str,
    solver: str,
    times: list[float],
    subopt: list[float],
    success: list[bool] | None = None,
    mode: str | None = "replay",
    error: float = 0.01,
) -> pd.DataFrame:
    """One run's steps.csv rows: the given times and suboptimalities, position errors ``error``."""
    n = len(times)
    d = pd.DataFrame({c: [0.0] * n for c in schema.STEP_COLUMNS if c not in ("mode",)})
    d["scenario"], d["settings"], d["solver"] = scenario, settings, solver
    d["step"] = range(n)
    d["t"] = np.arange(n) * 0.05
    d["x"] = d["x_ref"] + error
    d["y"] = d["y_ref"] - error
    d["solve_time_s"] = times
    d["suboptimality"] = subopt
    d["success"] = success if success is not None else [True] * n
    d["converged"] = d["success"]
    d["status"] = ["converged" if s else "error" for s in d["success"]]
    if mode is not None:
        d["mode"] = mode
    return d


def _wp_rows(rows: list[tuple[str, str, float, float]], **extra: list[float]) -> pd.DataFrame:
    """A work-precision table of one study: (solver, setup, median time s, median subopt); each
    ``extra`` column (``ratio_median``, its interval, the time's) given row by row."""
    out = []
    for solver, setup, t, s in rows:
        fam, _, value = setup.partition("=") if setup != "default" else ("", "", "")
        out.append(
            {
                "scenario": "eight",
                "study": "",
                "source": "ipopt",
                "solver": solver,
                "family": fam,
                "value": value,
                "setup": setup,
                "steps": 10,
                "time_median_s": t,
                "time_p95_s": t,
                "subopt_median": s,
                "subopt_p95": s,
                "failure_rate": 0.0,
            }
        )
    return pd.DataFrame(out).assign(**extra)


_PARAMS = {
    "title": "Figure eight",
    "description": "test",
    "paper_table": "1",
    "constraints": "none",
    "weights": {"Q": [1.0], "R": [0.1]},
    "T": 0.05,
    "settle_s": 0.0,
    "vmax": 1.0,
    "wmax": 1.0,
    "atmax": 1.0,
    "anmax": 1.0,
    "noise_std": [0.0],
    "actuator_gain": [1.0],
    "suboptimality": True,
    "replay": "",
}


def _run(steps: pd.DataFrame, ended: dict[tuple[str, str], str] | None = None) -> Run:
    """A Run over hand-made steps: run.json as small as the report reads, summaries as the store
    computes them; ``ended``: the run status of (settings, solver), ``done`` for the others."""
    keys = [RunKey(*k) for k in steps[schema.KEY_COLUMNS].drop_duplicates().itertuples(False)]
    rows = []
    for k in keys:
        d = steps[(steps["scenario"] == k.scenario) & (steps["settings"] == k.settings)]
        status = (ended or {}).get((k.settings, k.solver), "done")
        rows.append(summarize_run(d[d["solver"] == k.solver], k, 0.0, status))
    meta = RunMeta(
        command=["nmpcbench", "run", "eight"],
        started="2026-01-01T00:00:00Z",
        finished="2026-01-01T00:01:00Z",
        complete=True,
        planned=keys,
        done=keys,
        points=POINTS,
        scenarios={
            sc: {k.settings: dict(_PARAMS) for k in keys if k.scenario == sc}
            for sc in {k.scenario for k in keys}
        },
        solvers={
            s: {"defaults": {}, "notes": "", "options": {}, "non_default": {}, "native": {}}
            for s in {k.solver for k in keys}
        },
        machine={"cpu": "test", "cores": 2, "memory_gib": 4.0, "os": "test", "python": "3.11"},
    )
    iterations = pd.DataFrame(columns=schema.ITERATION_COLUMNS)
    results = Results(Path("/nonexistent/hand-made"), meta, [], steps, iterations, add_ratios(rows, POINTS))
    return Run(results, load_paper())


def _precision_steps() -> pd.DataFrame:
    """A small precision sweep of eight: RCPROP default and two rungs, IPOPT default and two
    rungs, the active set at default, replayed; RCPROP and IPOPT defaults also in closed loop."""
    n = 10
    parts = [
        _steps("eight", REPLAY, "rcprop", [1e-3] * n, [1e-4] * n),
        _steps("eight", f"rcprop.I_max=5;{REPLAY}", "rcprop", [0.5e-3] * n, [1e-2] * n),
        _steps("eight", f"rcprop.I_max=50;{REPLAY}", "rcprop", [3e-3] * n, [1e-7] * n),
        _steps("eight", REPLAY, "ipopt", [20e-3] * n, [1e-13] * n),
        _steps("eight", f"ipopt.tol=0.0001;{REPLAY}", "ipopt", [8e-3] * n, [5e-5] * n),
        _steps("eight", f"ipopt.tol=0.01;{REPLAY}", "ipopt", [5e-3] * n, [2e-3] * n),
        _steps("eight", REPLAY, "active_set", [4e-3] * n, [1e-3] * n),
        _steps("eight", "default", "rcprop", [1e-3] * n, [1e-4] * n, mode="closed_loop"),
        _steps(
            "eight", "default", "ipopt", [20e-3] * n, [1e-13] * n, mode="closed_loop", error=0.005
        ),
        _steps(
            "eight",
            "suboptimality=false",
            "rcprop",
            [1.1e-3] * n,
            [math.nan] * n,
            mode="closed_loop",
        ),
        _steps(
            "eight",
            "rcprop.I_max=5;suboptimality=false",
            "rcprop",
            [0.5e-3] * n,
            [math.nan] * n,
            mode="closed_loop",
            error=0.03,
        ),
    ]
    return pd.concat(parts, ignore_index=True)


# -- the adapter -------------------------------------------------------------------------------


def test_points_read_as_the_contract_says() -> None:
    lab = P.label_of(SweepPoint({"Np": 20, "rcprop.I_max": 5, "replay": "ipopt"}), "rcprop")
    assert (lab.study, lab.family, lab.value, lab.source) == ("Np=20", "I_max", "5", "ipopt")
    assert lab.setup == "I_max=5" and lab.reference
    lab = P.label_of(SweepPoint({"replay": "ipopt"}), "gauss_newton")
    assert (lab.study, lab.family, lab.setup, lab.source) == ("", "", "default", "ipopt")
    point = SweepPoint({"gauss_newton.tol": 1e-06, "suboptimality": False})
    lab = P.label_of(point, "gauss_newton")
    assert (lab.family, lab.value, lab.source, lab.reference) == ("tol", "1e-06", "", False)
    assert P.label_of(SweepPoint(), "ipopt") == P.Label("", "", "", "", True)
    assert P.label_of(SweepPoint({"Np": 6, "Nc": 3}), "sqp").study == "Np=6;Nc=3"


def test_adapter_columns_and_a_missing_mode_is_closed_loop() -> None:
    steps = _precision_steps()
    frame = P.precision_steps(steps, POINTS)
    assert list(frame.columns[: len(P.PRECISION_COLUMNS)]) == P.PRECISION_COLUMNS
    rung = frame[(frame["solver"] == "ipopt") & (frame["family"] == "tol")]
    assert set(rung["value"]) == {"0.0001", "0.01"} and set(rung["mode"]) == {"replay"}
    assert set(rung["source"]) == {"ipopt"} and set(rung["study"]) == {""}
    old = P.precision_steps(steps.drop(columns="mode"), POINTS)  # a folder from before replay
    assert set(old["mode"]) == {P.CLOSED_LOOP} and not P.has_replay(old)
    assert P.work_precision(old).empty and P.profile_ratios(old).empty


def test_closed_loop_points_count_a_setup_once() -> None:
    cl = P.closed_loop_points(P.precision_steps(_precision_steps(), POINTS))
    rc = cl[cl["solver"] == "rcprop"].set_index("setup")
    # RCPROP's default ran with and without the reference: the panel takes the one without
    assert rc.loc["default", "steps"] == 10
    assert rc.loc["default", "time_median_s"] == pytest.approx(1.1e-3)
    assert rc.loc["I_max=5", "rms_x"] == pytest.approx(0.03)
    assert rc.loc["I_max=5", "rms_y"] == pytest.approx(0.03)
    ip = cl[cl["solver"] == "ipopt"].set_index("setup")  # only with the reference: that one
    assert ip.loc["default", "rms_x"] == pytest.approx(0.005)


def test_a_setup_that_lost_the_track_is_a_failed_run_and_not_on_the_panel() -> None:
    # RCPROP at I_max = 5 in closed loop lost the track, its RMS over the steps before it stopped
    # the lowest of the study: the table says the run failed, the panel leaves it out
    steps = _precision_steps()
    lost = "rcprop.I_max=5;suboptimality=false"
    m = steps["settings"] == lost
    steps.loc[m, "x"] = steps.loc[m, "x_ref"] + 1e-3
    run = _run(steps, {(lost, "rcprop"): "lost_track"})
    cl = P.closed_loop_points(P.precision_steps(run), run.summary).set_index(["solver", "setup"])
    assert cl.loc[("rcprop", "I_max=5"), "run_status"] == "lost_track"
    assert cl["rms_x"].idxmin() == ("rcprop", "I_max=5")  # it would have won Mx
    assert (cl.drop(index=("rcprop", "I_max=5"))["run_status"] == "done").all()
    lines, figures = section_precision(run)
    text = "\n".join(lines)
    table = lines[lines.index("**Closed loop, eight: RMS position errors per setup**") :]
    row = next(ln for ln in table if ln.startswith("| RCPROP | I_max=5 | 0.500"))
    assert row.endswith("| 0.0010 | 0.0300 | not imposed | run lost the track | 10 |")
    (panel,) = [f for f in figures if f.drawer == "closed_loop_panel"]
    drawn = panel.args[0]
    assert "I_max=5" not in set(drawn.loc[drawn["solver"] == "rcprop", "setup"])
    assert len(drawn) == len(cl) - 1
    assert "1 setup whose run failed (lost the track) not drawn: the table lists them." in text


# -- the rules ---------------------------------------------------------------------------------


def test_a_failed_step_makes_the_p95_infinite_and_counts_in_the_failure_rate() -> None:
    times = [1e-3] * 20
    ok = P.work_precision(
        P.precision_steps(_steps("eight", REPLAY, "rcprop", times, [1e-4] * 20), POINTS)
    )
    assert ok["subopt_p95"].iloc[0] == pytest.approx(1e-4) and ok["failure_rate"].iloc[0] == 0
    success = [True] * 20
    success[7] = False
    sub = [1e-4] * 20
    sub[7] = math.nan  # the harness writes NaN for a failed step
    bad = P.work_precision(
        P.precision_steps(_steps("eight", REPLAY, "rcprop", times, sub, success), POINTS)
    )
    row = bad.iloc[0]
    assert row["subopt_p95"] == math.inf  # one failure in 20 reaches the 95th percentile
    assert row["subopt_median"] == pytest.approx(1e-4)
    assert row["failure_rate"] == pytest.approx(0.05)
    assert row["time_median_s"] == pytest.approx(1e-3)  # a failed step keeps its time


def test_values_below_the_floor_or_negative_count_as_the_floor() -> None:
    sub = [-1e-14, 1e-15, 0.0, 1e-13, -1e-14]
    wp = P.work_precision(
        P.precision_steps(_steps("eight", REPLAY, "ipopt", [1e-3] * 5, sub), POINTS)
    )
    assert wp["subopt_median"].iloc[0] == P.PRECISION_FLOOR
    assert wp["subopt_p95"].iloc[0] == P.PRECISION_FLOOR
    assert P.PRECISION_FLOOR == 1e-12
    # a step without a reference (NaN, succeeded) is not measured: it does not count
    wp = P.work_precision(
        P.precision_steps(
            _steps("eight", REPLAY, "ipopt", [1e-3] * 3, [math.nan, 1e-6, 1e-6]), POINTS
        )
    )
    assert wp["subopt_median"].iloc[0] == pytest.approx(1e-6)


def test_quantile_reaches_infinity_only_through_the_tail() -> None:
    assert P.quantile([1.0, 2.0, 3.0, math.inf], 0.5) == 2.5
    assert P.quantile([1.0, 2.0, math.inf, math.inf], 0.5) == math.inf
    assert P.quantile([1.0, 2.0, 3.0], 0.95) == pytest.approx(np.percentile([1, 2, 3], 95))
    assert math.isnan(P.quantile([], 0.5))


# -- the verdict at equal accuracy -------------------------------------------------------------


def test_equal_accuracy_takes_the_fitted_time_at_the_least_accurate_setup_reaching_it() -> None:
    wp = _wp_rows(
        [
            ("rcprop", "default", 1e-3, 1e-4),
            ("rcprop", "I_max=50", 3e-3, 1e-8),  # RCPROP's own rungs do not change s*
            ("ipopt", "tol=0.01", 2e-3, 1e-3),  # cheap, not accurate enough
            ("ipopt", "tol=0.0001", 6e-3, 1e-4),  # exactly s*: the least accurate reaching it
            ("ipopt", "tol=1e-08", 5e-3, 1e-10),  # more accurate and cheaper: pooled with it
            ("ipopt", "default", 20e-3, 1e-12),
        ]
    )
    ea = P.equal_accuracy(wp, "ipopt")
    assert ea.s_star == 1e-4 and ea.base_time_s == 1e-3
    # log times 20, 5, 6, 2 (ms, most accurate first) fitted non-increasing: 5 and 6 pool to
    # their geometric mean
    assert ea.setup == "tol=0.0001" and ea.reached
    assert ea.time_s == pytest.approx(math.sqrt(30) * 1e-3) and ea.measured_s == 6e-3
    assert ea.ratio == pytest.approx(math.sqrt(30)) and ea.ratio_ci is None  # steps alone
    wp2 = wp[wp["setup"] != "tol=1e-08"]
    ea = P.equal_accuracy(wp2, "ipopt")
    assert ea.setup == "tol=0.0001" and ea.ratio == pytest.approx(6.0)


def test_a_setup_timed_lucky_low_does_not_win_equal_accuracy() -> None:
    """IPOPT's tol=1e-06 was timed at 1 ms between rungs of 9 ms: the cheapest setup at least as
    accurate as RCPROP (the old rule) would read 1.0x; the monotone fit pools it with its less
    accurate neighbour, and the ratio's interval is the same fit of the rungs' interval ends."""
    rows = [
        ("rcprop", "default", 1e-3, 1e-4),
        ("ipopt", "default", 20e-3, 1e-12),
        ("ipopt", "tol=1e-08", 9e-3, 1e-10),
        ("ipopt", "tol=1e-06", 1e-3, 1e-8),  # lucky
        ("ipopt", "tol=0.0001", 9e-3, 5e-5),
        ("ipopt", "tol=0.01", 2e-3, 2e-3),
    ]
    ratio = [t / 1e-3 for _, _, t, _ in rows]
    wp = _wp_rows(
        rows,
        ratio_median=ratio,
        ratio_median_lo=[0.9 * r for r in ratio],
        ratio_median_hi=[1.2 * r for r in ratio],
        time_median_lo_s=[0.9 * t for _, _, t, _ in rows],
        time_median_hi_s=[1.2 * t for _, _, t, _ in rows],
    )
    cheapest = wp[(wp["solver"] == "ipopt") & (wp["subopt_median"] <= 1e-4)]
    assert cheapest.loc[cheapest["time_median_s"].idxmin(), "setup"] == "tol=1e-06"
    ea = P.equal_accuracy(wp, "ipopt")
    assert ea.setup == "tol=0.0001" and ea.setup != "tol=1e-06"
    # 20, 9, 1, 9, 2 ms fitted non-increasing: 1 and 9 pool to sqrt(1 * 9) = 3
    assert ea.time_s == pytest.approx(3e-3) and ea.ratio == pytest.approx(3.0)
    assert ea.ratio_ci == pytest.approx((2.7, 3.6)) and ea.time_ci == pytest.approx(
        (2.7e-3, 3.6e-3)
    )
    fit = P.monotone_fit(wp["subopt_median"][1:], wp["time_median_s"][1:])
    assert fit == pytest.approx([20e-3, 9e-3, 3e-3, 3e-3, 2e-3])
    from benchmarks.report.precision_section import describe_equal_accuracy

    text = describe_equal_accuracy(ea)
    assert (
        "takes 3.00 ms [2.70, 3.60] per step by the monotone fit (its own median 9.00 ms)" in text
    )
    assert "3.0× [2.7, 3.6] RCPROP's 1.00 ms [0.900, 1.20]" in text
    # the fastest at 1e-4 by the same fit: RCPROP's 1 ms, not IPOPT's lucky rung
    solver, at = P.fastest_at(wp, 1e-4)
    assert (solver, at.setup, at.time_s) == ("rcprop", "default", pytest.approx(1e-3))


def test_setups_on_the_floor_are_not_charged_for_accuracy_nobody_can_see() -> None:
    """Three IPOPT setups all reach the floor: the measure cannot rank them, so the cheapest of
    them stands for that accuracy (slower first among ties), not their average."""
    wp = _wp_rows(
        [
            ("rcprop", "default", 0.02e-3, 1e-4),
            ("ipopt", "default", 1.5e-3, 1e-12),
            ("ipopt", "tol=1e-08", 1.0e-3, 1e-12),
            ("ipopt", "tol=0.0001", 0.75e-3, 1e-12),
            ("ipopt", "tol=0.01", 0.6e-3, 3e-2),
        ]
    )
    ea = P.equal_accuracy(wp, "ipopt")
    assert ea.setup == "tol=0.0001" and ea.time_s == pytest.approx(0.75e-3)
    assert ea.ratio == pytest.approx(37.5)


def test_the_times_come_from_the_summary_where_it_has_them() -> None:
    """A run's median time and its interval in summary.csv are taken rather than recomputed
    from the steps (whose solve_time_s is each step's median over its rounds)."""
    steps = _precision_steps()
    run = _run(steps)
    summary = run.summary.copy()
    ip = (summary["solver"] == "ipopt") & (summary["settings"] == f"ipopt.tol=0.0001;{REPLAY}")
    summary.loc[ip, ["time_median_s", "time_median_lo_s", "time_median_hi_s"]] = [7e-3, 6e-3, 8e-3]
    summary.loc[ip, ["ratio_median", "ratio_median_lo", "ratio_median_hi"]] = [7.0, 6.1, 7.9]
    wp = P.work_precision(P.precision_steps(steps, POINTS), summary)
    row = wp[(wp["solver"] == "ipopt") & (wp["setup"] == "tol=0.0001")].iloc[0]
    assert (row["time_median_s"], row["time_median_lo_s"]) == (7e-3, 6e-3)
    ea = P.equal_accuracy(wp, "ipopt")
    # the other setups have no ratio interval: the fit of the ends needs every setup's
    assert ea.time_s == pytest.approx(7e-3) and ea.ratio_ci is None
    assert P.work_precision(P.precision_steps(steps, POINTS))["time_median_lo_s"].isna().all()


def test_equal_accuracy_when_no_setup_reaches_it() -> None:
    wp = _wp_rows(
        [
            ("rcprop", "default", 1e-3, 1e-6),
            ("active_set", "max_iter=1", 2e-3, 1e-2),
            ("active_set", "default", 4e-3, 1e-5),
        ]
    )
    ea = P.equal_accuracy(wp, "active_set")
    assert not ea.reached and ea.ratio is None and ea.setup is None
    assert ea.best_subopt == 1e-5 and ea.s_star == 1e-6
    from benchmarks.report.precision_section import describe_equal_accuracy

    assert "no setup of active set (AS) reaches" in describe_equal_accuracy(ea)
    assert not P.equal_accuracy(wp, "ipopt").peer_ran
    # without RCPROP's default setup there is no s*
    assert P.equal_accuracy(wp[wp["solver"] != "rcprop"], "active_set").s_star is None


def test_equal_accuracy_from_the_steps() -> None:
    wp = P.work_precision(P.precision_steps(_precision_steps(), POINTS))
    ea = P.equal_accuracy(wp, "ipopt")  # s* = 1e-4; tol=0.0001 (5e-5, 8 ms) is the cheapest
    assert ea.setup == "tol=0.0001" and ea.ratio == pytest.approx(8.0)
    assert not P.equal_accuracy(wp, "active_set").reached  # 1e-3 > 1e-4


def test_fastest_at_each_level() -> None:
    wp = P.work_precision(P.precision_steps(_precision_steps(), POINTS))
    picks = {lv: P.fastest_at(wp, lv) for lv in P.ACCURACY_LEVELS}
    assert (picks[1e-2][0], picks[1e-2][1].setup) == ("rcprop", "I_max=5")
    assert (picks[1e-4][0], picks[1e-4][1].setup) == ("rcprop", "default")
    assert (picks[1e-6][0], picks[1e-6][1].setup) == ("rcprop", "I_max=50")
    assert P.fastest_at(wp, 1e-14) is None  # below the floor nothing reaches


# -- performance profiles ----------------------------------------------------------------------


def _two_solvers(success_a: list[bool], sub_a: list[float]) -> pd.DataFrame:
    return P.precision_steps(
        pd.concat(
            [
                _steps("eight", REPLAY, "rcprop", [1e-3] * 4, sub_a, success_a),
                _steps("eight", REPLAY, "ipopt", [4e-3] * 4, [1e-10] * 4),
                _steps("eight", f"rcprop.I_max=1;{REPLAY}", "rcprop", [1e-4] * 4, [1e-4] * 4),
            ],
            ignore_index=True,
        ),
        POINTS,
    )


def test_a_failed_step_moves_the_profile() -> None:
    clean = P.profile_ratios(_two_solvers([True] * 4, [1e-5] * 4))
    assert list(clean.columns) == ["rcprop", "ipopt"]  # default setups only: no I_max=1
    assert (clean["rcprop"] == 1).all() and (clean["ipopt"] == 4).all()
    assert P.profile_curve(clean["rcprop"], [1.0])[0] == 1.0
    failed = P.profile_ratios(_two_solvers([True, True, False, True], [1e-5, 1e-5, math.nan, 1e-5]))
    assert failed.loc[("eight", "", "ipopt", 2), "rcprop"] == math.inf
    assert failed.loc[("eight", "", "ipopt", 2), "ipopt"] == 1.0  # now the best on that step
    rho = P.profile_curve(failed["rcprop"], [1.0, 1e9, math.inf])
    assert list(rho) == [0.75, 0.75, 0.75]  # the curve drops by that step, at every tau
    assert list(P.profile_curve(failed["ipopt"], [1.0, 4.0])) == [0.25, 1.0]


def test_a_step_above_the_threshold_is_unsolved() -> None:
    frame = _two_solvers([True] * 4, [1e-5, 1e-2, 1e-5, 1e-5])
    default = P.profile_ratios(frame)
    assert default.loc[("eight", "", "ipopt", 1), "rcprop"] == math.inf
    loose = P.profile_ratios(frame, threshold=0.1)
    assert (loose["rcprop"] == 1).all()
    assert P.PROFILE_THRESHOLD == 1e-3


def test_the_profile_by_study_shows_each_study_apart() -> None:
    from benchmarks.report.profile_section import _profile_by_study

    one = _two_solvers([True] * 4, [1e-5] * 4)
    other = one.assign(scenario="cartpole_balance")
    # on the second study RCPROP stays above the threshold: IPOPT solves it alone
    other.loc[other["solver"] == "rcprop", "suboptimality"] = 1e-2
    ratios = P.profile_ratios(pd.concat([one, other], ignore_index=True))
    table = "\n".join(_profile_by_study(ratios))
    assert "| eight | 4 | 100% / 100% | 0% / 100% |" in table
    assert "| cartpole_balance | 4 | 0% / 0% | 100% / 100% |" in table
    assert _profile_by_study(P.profile_ratios(one)) == []  # one study: the pooled table says it


# -- the section and the verdict ----------------------------------------------------------------


def test_the_section_and_the_verdict_with_replayed_steps() -> None:
    run = _run(_precision_steps())
    lines, figures = section_precision(run, first_figure=3)
    text = "\n".join(lines)
    assert lines[0] == TITLE
    assert "**Work-precision, eight, replaying IPOPT (IP)'s closed loop" in text
    assert "| RCPROP | I_max=5 | 0.500 (no interval) | 0.500 |" in text
    assert "IPOPT (IP) at tol=0.0001" in text and "8.0× (no interval) RCPROP's 1.00 ms" in text
    assert text.count("isotonic regression of log median time") == 1  # the rule, stated once
    assert "no setup of active set (AS) reaches RCPROP's median suboptimality 1.0e-04" in text
    assert "at 1e-02, RCPROP I_max=5, 0.500 ms (no interval); at 1e-04" in text
    assert "**Closed loop, eight: RMS position errors per setup**" in text
    assert f"![Figure 3](figures/{figure_name('work-precision', 'eight', '', 'ipopt')}.png)" in text
    assert [f.drawer for f in figures] == [
        "work_precision_diagram",
        "closed_loop_panel",
        "performance_profile",
    ]
    verdict = "\n".join(section_verdict(run))
    assert UNEQUAL not in verdict
    claims = [ln for ln in verdict.splitlines() if ln.startswith("- ")]
    assert len(claims) == len(run.paper["claims"])  # one bullet per claim still
    ipopt_t1 = claims[0]
    source = "replaying IPOPT (IP)'s closed loop at its default options"
    assert f"At equal accuracy on eight, {source}: IPOPT (IP)" in ipopt_t1
    assert "8.0× (no interval)" in ipopt_t1
    # the equal-accuracy sentence answers the average claim once, not the max claim beside it
    assert sum("At equal accuracy on eight" in c for c in claims[:2]) == 1
    max_t1 = claims[1]
    assert "max time ratio" in max_t1 and "At equal accuracy" not in max_t1
    assert "both maxima are the runs' cold first steps" in max_t1
    assert "over the warm steps (the second on) the max ratio is 20.0" in max_t1
    assert "No replayed steps of eight_constrained" not in verdict  # it did not run at all
    assert "Fastest at each accuracy level, eight" in verdict


def test_no_replay_no_section_and_the_verdict_says_unequal_accuracies() -> None:
    steps = _precision_steps()
    run = _run(steps[steps["mode"] == "closed_loop"])
    assert section_precision(run) == ([], [])
    verdict = "\n".join(section_verdict(run))
    assert UNEQUAL in verdict and "At equal accuracy" not in verdict
    old = _run(steps[steps["mode"] == "closed_loop"].drop(columns="mode"))
    assert section_precision(old) == ([], [])


def test_the_document_carries_the_section_and_numbers_its_figures_on() -> None:
    with_replay = build(_run(_precision_steps()).results, "now")
    assert TITLE in with_replay.markdown
    assert with_replay.markdown.index(TITLE) < with_replay.markdown.index("## 6. Known limitations")
    names = [f.name for f in with_replay.figures]
    assert names[-1] == "performance-profile" and len(set(names)) == len(names)
    n = len(with_replay.figures)
    assert f"![Figure {n}](figures/performance-profile.png)" in with_replay.markdown
    steps = _precision_steps()
    without = build(_run(steps[steps["mode"] == "closed_loop"]).results, "now")
    assert TITLE not in without.markdown


def test_each_kind_of_figure_draws(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmarks.report import canvas
    from benchmarks.report.draw import draw_figures

    monkeypatch.setattr(canvas, "DPI", 40)  # the same drawing, fewer pixels: a faster test

    steps = _precision_steps()
    success = [True] * 10
    success[3] = False
    steps = pd.concat(
        [
            steps,
            _steps(
                "eight",
                f"active_set.max_iter=1;{REPLAY}",
                "active_set",
                [3e-3] * 10,
                [1e-5] * 10,
                success,
            ),
        ],
        ignore_index=True,
    )
    _, figures = section_precision(_run(steps))
    draw_figures(figures, tmp_path, workers=1)
    for f in figures:
        png = (tmp_path / f.rel).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 2000


def test_a_bench_report_carries_the_equal_accuracy_lines_of_another_study() -> None:
    steps = _precision_steps()
    bench = _run(steps[steps["mode"] == "closed_loop"].copy())
    study = _run(steps)
    alone = "\n".join(section_verdict(bench))
    assert UNEQUAL in alone and "At equal accuracy" not in alone
    joined = "\n".join(section_verdict(Run(bench.results, load_paper(), study.results)))
    assert UNEQUAL not in joined
    assert "the report of the work-precision study hand-made (same commit and machine)" in joined
    assert joined.count("At equal accuracy on eight") == 2  # under Table 1's two average claims


def test_a_study_of_another_commit_is_refused(tmp_path, monkeypatch) -> None:
    import dataclasses

    from benchmarks.report import read_precision
    from benchmarks.store import ResultsFolder
    from solvers.errors import ResultsError

    steps = _precision_steps()
    bench = _run(steps[steps["mode"] == "closed_loop"].copy()).results
    assert read_precision(bench, None) is None
    with pytest.raises(ResultsError):
        read_precision(bench, tmp_path)  # an empty folder: not a results folder
    study = _run(steps).results
    monkeypatch.setattr(ResultsFolder, "read", lambda self: study)
    assert read_precision(bench, tmp_path) is study
    other = dataclasses.replace(bench, meta=dataclasses.replace(bench.meta, git_commit="abc"))
    with pytest.raises(ResultsError, match="its git commit is .*, this run's abc"):
        read_precision(other, tmp_path)
    monkeypatch.setattr(ResultsFolder, "read", lambda self: bench)
    with pytest.raises(ResultsError, match="no replayed steps"):
        read_precision(bench, tmp_path)
