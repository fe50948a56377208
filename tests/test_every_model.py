"""Every solver on every model: what a solver does where the problem breaks (a warm start whose
prediction runs away, a QP that fails, a plant that overflows), each on the fastest pair that shows
it. The whole matrix is ``python -m benchmarks.micro.every_solver`` (not part of ``make test``)."""

import faulthandler
import math
import sys
import warnings

import numpy as np
import pytest

from benchmarks.harness.closed_loop import Loop, timed_solve
from benchmarks.micro import every_solver
from benchmarks.store.keys import RunKey
from benchmarks.store.summary import summarize_run
from scenarios import load
from solvers.base import Status
from solvers.nlpsol.backend import NO_START
from solvers.problem.ocp import OCP
from solvers.registry import make_solver

#: A hang is a failure: the test process ends with its traceback after this many seconds.
HANG_S = 60.0
#: A CSTR state of a diverged closed loop (nesterov's, one step before its plant overflowed).
DIVERGED = (5.75e283, -1.20e286, 0.549)


def _cstr(solver, options=None, **over):
    sc = load("cstr")
    if over:
        sc = sc.with_overrides(over, "test")
    ocp = OCP(sc.problem(solver))
    return sc, ocp, make_solver(solver, ocp, options or {})


def _runaway(sc, ocp):
    """The CSTR's start, its reference window and the steady input held: under it one RK4 step of
    the prediction reaches 1e37 K."""
    q = np.array(sc.q0, float)
    warm = np.tile(ocp.model.input_reference(), sc.spec.Nc)
    assert np.abs(ocp.predict(warm, q)).max() > 1e30
    return q, sc.reference_trajectory(sc.spec.Np + 1), warm


@pytest.fixture
def no_hang():
    """Dump every thread's traceback and end the process if the test runs past :data:`HANG_S`."""
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


def test_fatrop_starts_flat_where_the_prediction_runs_away(no_hang):
    """Stage-wise fatrop is given the flat start (every stage at the measured state) instead of the
    lifted one, from which its inertia correction never returned, and converges from it."""
    sc, ocp, fatrop = _cstr("fatrop")
    q, window, warm = _runaway(sc, ocp)
    x0 = fatrop.start(warm, ocp.param(q, window))
    np.testing.assert_array_equal(x0[fatrop._layout.q_index], np.tile(q, (sc.spec.Np + 1, 1)))
    np.testing.assert_array_equal(x0[fatrop._layout.u_index], warm)
    r = fatrop.solve(q, window, warm)
    assert r.converged and r.iterations < 50, r.extras
    # a start that does not run away is the lifted one
    cool = np.tile([285.0, 0.1], sc.spec.Nc)
    np.testing.assert_array_equal(
        fatrop.start(cool, ocp.param(q, window)), ocp.lift_stagewise(cool, ocp.param(q, window),
                                                                     fatrop._layout)
    )  # fmt: skip


def test_fatrop_in_single_shooting_fails_at_once_where_the_prediction_runs_away(no_hang, capfd):
    """No start to fall back on: the step fails without calling fatrop, and the closed loop records
    it (the plant gets the warm start's first input) and goes on."""
    sc, ocp, fatrop = _cstr("fatrop", {"shooting": "single"}, duration=0.5)
    q, window, warm = _runaway(sc, ocp)
    r = fatrop.solve(q, window, warm)
    assert (r.status, r.iterations, r.success, r.extras) == (Status.FAILED, 0, False, NO_START)
    assert np.isnan(r.u).all() and fatrop.trace() == []
    assert fatrop.iteration_times(q, window, warm, 0) is None
    loop = Loop(sc, "fatrop", "test", ocp)
    loop.solver = fatrop
    loop.warm = warm
    loop.advance(1)
    res, u_applied = loop.done[0][4], loop.done[0][2]
    assert res.status is Status.FAILED and not res.success
    np.testing.assert_array_equal(u_applied, warm[: ocp.nu])
    assert loop.run_status == "done" and np.isfinite(loop.q).all()
    assert capfd.readouterr() == ("", "")


@pytest.mark.parametrize(
    ("scenario", "solver", "options", "runaway"),
    [
        ("navigation", "sqp", {"qpsol": "qrqp"}, False),  # qrqp fails on its first step here
        ("cstr", "active_set", {}, True),  # qpOASES fails on the runaway start
        ("cstr", "alpaqa", {}, True),  # alpaqa meets NaN: CasADi warns twice per solve
    ],
)
def test_a_failed_solve_prints_nothing(scenario, solver, options, runaway, capfd):
    """A QP solver that raises inside sqpmethod (CasADi prints every input of the QP first) and
    a NaN met by alpaqa give a failed step and nothing on stdout or stderr."""
    sc = load(scenario)
    ocp = OCP(sc.problem(solver))
    s = make_solver(solver, ocp, options)
    if runaway:
        q, window, warm = _runaway(sc, ocp)
    else:
        q, window, warm = np.array(sc.q0, float), sc.reference_trajectory(sc.spec.Np + 1), None
    capfd.readouterr()
    stderr = sys.stderr
    res, _ = timed_solve(s, q, window, warm, ocp.spec.n_u)
    assert sys.stderr is stderr
    assert not res.success and res.status in (Status.ERROR, Status.FAILED)
    if res.status is Status.ERROR:
        assert "conic process failed" in res.extras["message"]
    if solver == "sqp":  # a traced pass over the same step fails the same way, without raising:
        times = s.iteration_times(q, window, warm, 0)  # the iterations before the QP that failed
        assert len(times) >= 1 and times == sorted(times) and times[0] > 0
    assert capfd.readouterr() == ("", "")


def test_an_overflowing_plant_aborts_the_run_without_a_warning(capfd):
    """The plant step from a diverged state overflows: the run is aborted after that step, its
    rows and summary are built, and numpy warns of nothing (any warning raises here)."""
    sc = load("cstr").with_overrides({"duration": 1.0}, "test")
    loop = Loop(sc, "sqp", "test", OCP(sc.problem("sqp")))
    loop.q = np.array(DIVERGED)
    capfd.readouterr()  # qpOASES' banner, printed when built
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loop.advance(loop.n)
        out = loop.finish(None)
        key, tracked = RunKey("cstr", "test", "sqp"), sc.model.tracked
        row = summarize_run(out.steps, key, 0.0, out.run_status, tracked=tracked)
    assert loop.steps_done == 1 and loop.ended
    assert out.run_status == "aborted: the plant state became non-finite after step 0"
    assert row["steps"] == 1 and row["failures"] == 1 and math.isinf(row["rms_T"])
    assert capfd.readouterr() == ("", "")


def test_the_matrix_reports_a_run_past_its_limit(tmp_path):
    """A run past its wall-time limit is killed and reported as such, not waited for."""
    entry = every_solver.Entry("ipopt")
    row = every_solver.run_one("cstr", entry, 1, 0.05, tmp_path / "out")
    assert row.status == "time limit (0.05 s)" and row.wall_s < 5
    assert not (tmp_path / "out").exists()
    table = every_solver.table([row]).splitlines()
    assert table[0].startswith("| scenario | solver | status |")
    assert table[2] == f"| cstr | ipopt | time limit (0.05 s) |  |  | {row.wall_s:.0f} | 0 |"
