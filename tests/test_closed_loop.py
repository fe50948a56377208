"""Closed loops against the harness's reference figures and an independent loop, cross-backend
agreement, failed steps."""

import math
from typing import ClassVar

import numpy as np
import pytest

from benchmarks.harness.closed_loop import run_closed_loop
from benchmarks.harness.optimum import Optimum
from scenarios import load
from solvers.base import NoOptions, Solver, SolveResult, SolverInfo, Status
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP
from solvers.registry import SOLVERS, register


def steps(sc, solver, settings, ocp, reference):
    """The step table of ``solver``'s closed loop on ``sc``, without the run's fixed per-call cost
    (51 more timed solves after the loop), which no test here reads."""
    return run_closed_loop(sc, solver, settings, ocp, reference, call_cost_too=False).steps


def rms(d, c):
    return float(np.sqrt(np.mean((d[c] - d[c + "_ref"]) ** 2)))


@pytest.fixture(scope="module")
def loops():
    out = {}
    for name in ("eight", "eight_constrained"):
        sc = load(name).with_overrides({"suboptimality": False}, "test")
        ocp = OCP(sc.problem())
        for solver in ("rcprop", "ipopt", "active_set"):
            out[name, solver] = steps(sc, solver, "default", ocp, None)
    return out


#: The RMS figures of the converged closed loops (T = 0.05, RMS over every sample including the
#: initial state), recorded in docs/paper.md#reference-figures-measured-with-this-harness. Tolerance
#: 5e-4 m: the figures are given to 4 decimals and differ between CasADi/IPOPT builds far below that.
GOLDEN_RMS = [("eight", 0.0348, 0.0249), ("eight_constrained", 0.0379, 0.0661)]


@pytest.mark.parametrize("solver", ["ipopt", "active_set"])
@pytest.mark.parametrize("scenario,mx,my", GOLDEN_RMS)
def test_rms_reproduces_the_golden_figures(loops, scenario, solver, mx, my):
    d = loops[scenario, solver]
    assert len(d) == 480 and d["success"].all()
    assert rms(d, "x") == pytest.approx(mx, abs=5e-4)
    assert rms(d, "y") == pytest.approx(my, abs=5e-4)


def independent_loop(name: str) -> tuple[float, float]:
    """The closed loop of scenario ``name`` with nothing of the harness, CasADi or IPOPT: SciPy's
    L-BFGS-B on the hand-written costate gradient (eq. 9-11, 17-18), the plant written out as eq. 3.
    Returns its RMS (Mx, My) over every sample including the initial state."""
    from scipy.optimize import minimize

    from solvers.problem.adjoint import cost_grad, pack

    sc = load(name)
    spec = sc.problem()
    prm = pack(spec)
    n, Np, T = sc.n_steps, spec.Np, spec.T
    refs = sc.reference_trajectory(n + Np + 1)
    q = np.array(sc.q0, float)
    w = np.zeros(spec.n_u)
    err = []
    for j in range(n):
        window = refs[j : j + Np + 1]
        err.append(q[:2] - window[0, :2])

        def fg(u, q=q, window=window):
            g = np.empty(spec.n_u)
            return cost_grad(u, q, window, prm, g), g

        w = minimize(fg, w, jac=True, method="L-BFGS-B", options={"gtol": 1e-10}).x
        ax, ay, at = w[:3]
        x, y, th, vx, vy, om = q
        q = np.array(
            [
                x + T * (vx * np.cos(th) - vy * np.sin(th)),
                y + T * (vx * np.sin(th) + vy * np.cos(th)),
                th + T * om,
                vx + T * ax,
                vy + T * ay,
                om + T * at,
            ]
        )
        w = np.concatenate([w[3:], w[-3:]])  # shifted warm start, the last input held
    e = np.array(err)
    return tuple(float(v) for v in np.sqrt(np.mean(e**2, axis=0)))


@pytest.mark.parametrize("scenario,mx,my", GOLDEN_RMS)
def test_golden_figures_match_an_independent_loop(scenario, mx, my):
    ix, iy = independent_loop(scenario)
    assert ix == pytest.approx(mx, abs=5e-4) and iy == pytest.approx(my, abs=5e-4)


def test_rcprop_tracks_near_the_paper(loops):
    # the paper's Table 1 RCPROP: Mx 0.0356, My 0.0314; Table 2: 0.0361, 0.0609; a prototype
    # measured Mx 0.039 constrained at mu = 100 (docs/paper.md#prototype-measurements-behind-the-choices). RCPROP must stay within 20% of the converged solvers.
    for sc in ("eight", "eight_constrained"):
        d, ref = loops[sc, "rcprop"], loops[sc, "ipopt"]
        assert d["success"].all() and (d["status"] == "budget_exhausted").all()
        for c in ("x", "y"):
            assert rms(d, c) == pytest.approx(rms(ref, c), rel=0.2)


def test_converged_solvers_give_the_same_closed_loop(loops):
    for sc in ("eight", "eight_constrained"):
        a, b = loops[sc, "ipopt"], loops[sc, "active_set"]
        cols = ["x", "y", "theta", "vx", "vy", "omega"]
        np.testing.assert_allclose(a[cols].to_numpy(), b[cols].to_numpy(), atol=1e-4)


def test_constrained_loop_nearly_respects_the_limits(loops):
    # exterior penalties allow small breaches; a prototype measured about 0.002 m/s^2 at mu = 100
    assert loops["eight_constrained", "ipopt"]["violation"].max() < 5e-3
    assert loops["eight", "ipopt"]["violation"].max() > 1.0  # unconstrained: far beyond


def test_each_group_of_limits_has_its_breach_in_its_unit(loops):
    from solvers.models.robot import Robot

    # vx 2.5 m/s (vmax 2), omega 3.5 rad/s (wmax 3), ax -1.5 m/s^2 (atmax 1): three groups broken
    states = np.array([[0, 0, 0, 2.5, 0, 3.5], [0, 0, 0, 0, 0, 0]], dtype=float)
    inputs = np.array([[-1.5, 0, 0], [0, 0, 0]], dtype=float)
    robot = Robot()
    got = robot.breaches(states, inputs)
    assert robot.limit_units() == {
        "vmax": "m/s", "wmax": "rad/s", "atmax": "m/s^2", "anmax": "rad/s^2"
    }
    np.testing.assert_allclose(np.array(list(got.values())), [[0.5, 0], [0.5, 0], [0.5, 0], [0, 0]])
    np.testing.assert_allclose(robot.violation(states, inputs), [0.5, 0.0])
    # a loop's step table holds every group's breach, ``violation`` the largest of them
    d = loops["eight_constrained", "ipopt"]
    groups = d[[f"violation_{g}" for g in got]].to_numpy()
    np.testing.assert_array_equal(d["violation"].to_numpy(), groups.max(axis=1))
    assert d["violation_atmax"].max() > 0 and d["violation_vmax"].max() == 0  # it brushes atmax


def test_converged_loops_stay_well_inside_the_lost_track_bound(loops):
    # the robot's bound is 1 m on x and y; a converged solver's largest position error is its
    # start's offset from the reference (0.35 m), after which it closes in
    for (scenario, solver), d in loops.items():
        sc = load(scenario)
        assert sc.lost_track == (1.0, 1.0, 0.0, 0.0, 0.0, 0.0) and len(d) == sc.n_steps
        for c in ("x", "y"):
            assert (d[c] - d[c + "_ref"]).abs().max() <= 0.35 + 1e-12, (scenario, solver, c)


def test_a_loop_that_loses_the_track_stops_there_as_lost_track():
    # RCPROP at one iteration a step leaves the figure eight of eight_constrained (RMS Mx 5.48 m
    # over the whole period): its position error passes 1 m at t = 4.05 s (step 81)
    sc = load("eight_constrained").with_overrides(
        {"duration": 5.0, "suboptimality": False, "rcprop.I_max": 1}, "test"
    )
    out = run_closed_loop(sc, "rcprop", "test", OCP(sc.problem("rcprop")), None)
    assert out.run_status == "lost_track" and math.isnan(out.call_cost_s)
    d = out.steps
    err = np.maximum((d["x"] - d["x_ref"]).abs(), (d["y"] - d["y_ref"]).abs()).to_numpy()
    assert len(d) == 82 < sc.n_steps and d["t"].iloc[-1] == pytest.approx(4.05)
    assert err[-1] > 1.0 and (err[:-1] <= 1.0).all()  # its last row is the first beyond the bound
    # without the bound (0: none) the same loop runs on to its end
    free = sc.with_overrides({"lost_track": [0.0] * 6}, "test")
    out = run_closed_loop(free, "rcprop", "test", OCP(free.problem("rcprop")), None)
    assert out.run_status == "done" and len(out.steps) == sc.n_steps


def test_the_settled_rms_leaves_out_the_start_up_transient(loops):
    from benchmarks.store import RunKey
    from benchmarks.store.summary import summarize_run

    d = loops["eight_constrained", "ipopt"]
    assert load("eight_constrained").settle_s == 5.0 and load("cartpole_balance").settle_s == 0
    row = summarize_run(d, RunKey("eight_constrained", "default", "ipopt"), 0.0, "done", settle_s=5)
    late = d[d["t"] >= 5.0]
    for c in ("x", "y", "theta"):
        assert row[f"rms_{c}"] == pytest.approx(rms(d, c))  # eq. 22: every step
        assert row[f"rms_settled_{c}"] == pytest.approx(rms(late, c))
    # the start (0.35 m off) dominates eq. 22; after 5 s the loop tracks to about a millimetre
    assert row["rms_y"] > 0.06 and row["rms_settled_y"] < 2e-3


def test_a_lost_track_bound_the_start_already_passes_is_refused():
    message = r"^test: lost_track: q0 is 0.35 from the reference in x at t = 0, beyond its bound"
    with pytest.raises(ConfigError, match=message):
        load("eight").with_overrides({"lost_track": [0.3, 1.0, 0, 0, 0, 0]}, "test")


def test_suboptimality_against_the_reference():
    sc = load("eight").with_overrides({"duration": 1.0}, "test")
    ocp = OCP(sc.problem())
    ref = Optimum(ocp)
    ip = steps(sc, "ipopt", "default", ocp, ref)
    rc = steps(sc, "rcprop", "default", ocp, ref)
    assert np.abs(ip["suboptimality"]).max() < 1e-7
    assert (rc["suboptimality"] > -1e-9).all() and rc["suboptimality"].max() > 1e-6
    assert np.isfinite(rc["reference_cost"]).all()


class Flaky(Solver):
    """A test solver: NaN at step 2, an exception at step 4, zeros otherwise."""

    info: ClassVar[SolverInfo] = SolverInfo("flaky", "test double", NoOptions)

    def __init__(self, ocp, options):
        self.n, self.k, self.options = ocp.spec.n_u, 0, {}

    def solve(self, state, ref_window, warm):
        self.k += 1
        if self.k == 3:
            return SolveResult(np.full(self.n, np.nan), np.nan, Status.CONVERGED, 1)
        if self.k == 5:
            raise RuntimeError("boom")
        return SolveResult(np.zeros(self.n), 0.0, Status.CONVERGED, 1)


@pytest.fixture
def flaky():
    register(Flaky)
    yield "flaky"
    SOLVERS.pop("flaky")


def test_failed_steps_are_recorded_and_the_loop_goes_on(flaky):
    sc = load("eight").with_overrides({"duration": 0.5, "suboptimality": False}, "test")
    d = run_closed_loop(sc, flaky, "default", OCP(sc.problem()), None).steps
    assert len(d) == 10
    assert list(d["success"]) == [True, True, False, True, False] + [True] * 5
    assert d.loc[2, "status"] == "nonfinite" and d.loc[4, "status"] == "error"
    assert (d["solve_time_s"] > 0).all()  # a failed step's time counts, never as zero


def test_rcprop_gradient_routes_give_the_same_loop():
    sc = load("eight_constrained").with_overrides({"duration": 6.0, "suboptimality": False}, "t")
    ocp = OCP(sc.problem())
    runs = {}
    for route in ("codegen", "handwritten"):
        s = sc.with_overrides({"rcprop.gradient": route}, "t")
        runs[route] = steps(s, "rcprop", route, ocp, None)
    cols = ["x", "y", "theta", "vx", "vy", "omega", "ax", "ay", "atheta"]
    np.testing.assert_allclose(
        runs["codegen"][cols].to_numpy(), runs["handwritten"][cols].to_numpy(), atol=1e-9
    )


def test_pooled_reference_equals_the_in_process_one():
    from benchmarks.harness.optimum import OptimumPool

    sc = load("eight_constrained").with_overrides({"duration": 1.0}, "t")
    ocp = OCP(sc.problem())
    pool = OptimumPool(2)
    try:
        a = steps(sc, "rcprop", "default", ocp, Optimum(ocp))
        b = steps(sc, "rcprop", "default", ocp, pool.reference(ocp.spec))
    finally:
        pool.close()
    np.testing.assert_array_equal(a["reference_cost"].to_numpy(), b["reference_cost"].to_numpy())
    assert np.isfinite(a["reference_cost"]).all()


class Unbuildable(Flaky):
    info: ClassVar[SolverInfo] = SolverInfo("unbuildable", "test double", NoOptions)

    def __init__(self, ocp, options):
        raise RuntimeError("no such library")


def test_a_solver_that_cannot_be_built_is_a_failed_run_and_the_sweep_goes_on(tmp_path, capsys):
    import pandas as pd

    from benchmarks.cli import main

    register(Unbuildable)
    try:
        out = tmp_path / "r"
        code = main(
            [
                "run",
                "eight",
                "--solver",
                "unbuildable",
                "--solver",
                "rcprop",
                "--set",
                "duration=0.2",
                "--no-suboptimality",
                "--quiet",
                "--out",
                str(out),
            ]
        )
    finally:
        SOLVERS.pop("unbuildable")
    assert code == 0
    assert "unbuildable" in capsys.readouterr().err
    s = pd.read_csv(out / "summary.csv").set_index("solver")
    assert s.loc["unbuildable", "steps"] == 0
    assert s.loc["unbuildable", "run_status"].startswith("build failed: RuntimeError: no such")
    assert s.loc["rcprop", "steps"] == 4 and s.loc["rcprop", "run_status"] == "done"


def test_measurement_noise_is_the_same_for_every_solver_and_reproducible():
    sc = load("eight").with_overrides(
        {"duration": 2.0, "noise_std": [0.01, 0.01, 0.005, 0.02, 0.02, 0.01], "seed": 3}, "t"
    )
    ocp = OCP(sc.problem())
    ref = Optimum(ocp)
    meas = ["x_meas", "y_meas", "theta_meas", "vx_meas", "vy_meas", "omega_meas"]
    true = ["x", "y", "theta", "vx", "vy", "omega"]

    def noise_of(solver, scenario=sc, reference=None):
        d = steps(scenario, solver, "default", ocp, reference)
        return d, d[meas].to_numpy() - d[true].to_numpy()

    d_ip, n_ip = noise_of("ipopt", reference=ref)
    _, n_rc = noise_of("rcprop")
    np.testing.assert_allclose(n_ip, n_rc, atol=1e-12)  # the same draws whatever the trajectory
    assert np.abs(n_ip).max() > 1e-3
    np.testing.assert_allclose(noise_of("ipopt")[1], n_ip, atol=1e-12)  # reproducible
    other = sc.with_overrides({"seed": 4}, "t")
    assert not np.allclose(noise_of("ipopt", other)[1], n_ip)
    # the reference re-solves the problem the solver saw (the measured state): IPOPT stays optimal
    assert np.abs(d_ip["suboptimality"]).max() < 1e-7


def test_actuator_gain_makes_the_plant_differ_from_the_model():
    base = load("eight").with_overrides({"duration": 4.0, "suboptimality": False}, "t")
    weak = base.with_overrides({"actuator_gain": [0.7, 0.7, 0.7]}, "t")
    ocp = OCP(base.problem())
    a = steps(base, "ipopt", "default", ocp, None)
    b = steps(weak, "ipopt", "default", ocp, None)
    assert np.abs(b["x"].to_numpy() - a["x"].to_numpy()).max() > 1e-3  # another trajectory
    # the controller, unaware, commands more to make up for the weak actuators
    assert np.abs(b[["ax", "ay"]].to_numpy()).mean() > np.abs(a[["ax", "ay"]].to_numpy()).mean()
    np.testing.assert_array_equal(a[["x_meas", "y_meas"]].to_numpy(), a[["x", "y"]].to_numpy())


def test_noise_must_be_non_negative():
    from solvers.errors import ConfigError

    with pytest.raises(ConfigError, match="noise_std must be non-negative"):
        load("eight").with_overrides({"noise_std": [-1, 0, 0, 0, 0, 0]}, "t")
