"""Replay of common states, the work-precision plan, both clocks and the fixed per-call cost."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

from benchmarks.harness.closed_loop import call_cost, new_replays, run_closed_loop
from benchmarks.harness.optimum import Optimum
from benchmarks.harness.plan import Precision, plan
from benchmarks.store import RunKey
from benchmarks.store.summary import add_ratios, summarize_run
from scenarios import load
from solvers.base import NoOptions, Solver, SolveResult, SolverInfo, Status
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP
from solvers.registry import SOLVERS, register

LOG: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]] = {}


class Recorder(Solver):
    """A test solver that logs what it is given and answers with a fixed plan."""

    info: ClassVar[SolverInfo] = SolverInfo("recorder_a", "test double", NoOptions)
    ANSWER: ClassVar[float] = 0.1

    def __init__(self, ocp, options):
        self.n, self.options = ocp.spec.n_u, {}
        LOG[self.info.name] = []

    def solve(self, state, ref_window, warm):
        LOG[self.info.name].append(
            (state.copy(), ref_window.copy(), None if warm is None else warm.copy())
        )
        return SolveResult(np.full(self.n, self.ANSWER), 0.0, Status.CONVERGED, 1)


class RecorderB(Recorder):
    info: ClassVar[SolverInfo] = SolverInfo("recorder_b", "test double", NoOptions)
    ANSWER: ClassVar[float] = -0.2  # another answer: its own closed loop would go elsewhere


@pytest.fixture
def recorders():
    """The two recorders registered, and one store of recordings for the test."""
    register(Recorder)
    register(RecorderB)
    yield new_replays()
    for name in ("recorder_a", "recorder_b"):
        SOLVERS.pop(name)
        LOG.pop(name, None)


def short(name: str = "eight", **over):
    return load(name).with_overrides({"duration": 1.0, **over}, "test")


def test_replay_gives_every_solver_the_same_states_windows_and_warm_starts(recorders):
    sc = short(replay="rcprop", suboptimality=False)
    ocp = OCP(sc.problem())
    outs = {
        s: run_closed_loop(sc, s, "r", ocp, None, replays=recorders)
        for s in ("recorder_a", "recorder_b")
    }
    a, b = LOG["recorder_a"][: sc.n_steps], LOG["recorder_b"][: sc.n_steps]
    assert len(a) == len(b) == sc.n_steps == 20
    rec = recorders.recording(sc)
    refs = sc.reference_trajectory(sc.n_steps + sc.spec.Np + 1)
    for j, ((qa, wa, ua), (qb, wb, ub)) in enumerate(zip(a, b)):
        assert np.array_equal(qa, qb) and np.array_equal(wa, wb)
        assert np.array_equal(qa, rec.meas[j])  # the source's measured state, not a plant's
        assert np.array_equal(wa, refs[j : j + sc.spec.Np + 1])
        if j == 0:
            assert ua is None and ub is None
        else:  # the source's plan of the step before, shifted: not the solver's own answer
            assert np.array_equal(ua, ub) and np.array_equal(ua, ocp.shift(rec.plans[j - 1]))
    for out in outs.values():
        assert (out.steps["mode"] == "replay").all()
        assert np.allclose(out.steps["x"], rec.states[:, 0])
    # in closed loop the two answers drive the plant apart: replay is what makes them comparable
    loops = {s: run_closed_loop(short(suboptimality=False), s, "c", ocp, None).steps for s in LOG}
    assert (loops["recorder_a"]["mode"] == "closed_loop").all()
    assert not np.allclose(loops["recorder_a"]["x"], loops["recorder_b"]["x"])


def test_the_recording_is_the_source_closed_loop_at_its_defaults(recorders):
    rung = short(replay="rcprop", suboptimality=False).with_overrides({"rcprop.I_max": 1}, "t")
    rec = recorders.recording(rung)
    ocp = OCP(rung.problem())
    defaults = dataclasses.replace(rung, replay="", solvers={})
    plain = run_closed_loop(defaults, "rcprop", "s", ocp, None)
    own = run_closed_loop(dataclasses.replace(rung, replay=""), "rcprop", "s", ocp, None)
    assert np.array_equal(rec.answers, np.array(plain.returned))
    assert not np.allclose(rec.answers, np.array(own.returned))  # the rung's I_max = 1 is not it
    assert recorders.recording(dataclasses.replace(rung, solvers={})) is rec  # made once


def test_replayed_runs_share_one_reference(recorders, monkeypatch):
    sc = short(replay="ipopt")
    ocp = OCP(sc.problem())
    ref = Optimum(ocp)
    calls = []
    real = ref.costs
    monkeypatch.setattr(ref, "costs", lambda *a: calls.append(1) or real(*a))
    rc = run_closed_loop(sc, "rcprop", "r", ocp, ref, replays=recorders).steps
    ip = run_closed_loop(sc, "ipopt", "r", ocp, ref, replays=recorders).steps
    assert len(calls) == 1  # solved once for every replaying solver
    assert np.array_equal(rc["reference_cost"], ip["reference_cost"])
    assert np.abs(ip["suboptimality"]).max() < 1e-7  # IPOPT replaying itself is at the optimum
    assert rc["suboptimality"].min() > -1e-9 and rc["suboptimality"].max() > 1e-6


def test_an_unknown_replay_source_is_one_line():
    with pytest.raises(ConfigError, match="unknown solver 'nope'"):
        short(replay="nope")


def test_the_precision_plan_varies_each_solver_alone():
    runs = plan(
        ["eight"],
        ["rcprop", "ipopt"],
        [],
        precision=Precision(ladders={"rcprop": {"I_max": (1, 5)}, "ipopt": {"tol": (1e-2,)}}),
    )
    keys = {(r.settings, r.solver) for r in runs}
    for s in ("rcprop", "ipopt"):
        for settings in ("default", "replay=ipopt", "suboptimality=false"):
            assert (settings, s) in keys
    assert ("replay=ipopt;rcprop.I_max=5", "rcprop") in keys
    assert ("suboptimality=false;rcprop.I_max=1", "rcprop") in keys
    assert ("replay=ipopt;ipopt.tol=0.01", "ipopt") in keys
    assert not any(s == "ipopt" and "rcprop." in t for t, s in keys)
    assert len(runs) == 6 + 2 * 2 + 2
    by = {(r.settings, r.solver): r for r in runs}
    assert by["replay=ipopt;rcprop.I_max=5", "rcprop"].options["I_max"] == 5
    assert by["replay=ipopt;rcprop.I_max=5", "rcprop"].scenario.replay == "ipopt"
    assert by["suboptimality=false;rcprop.I_max=5", "rcprop"].scenario.suboptimality is False


def test_a_replay_only_study_runs_no_closed_loop_beyond_the_defaults():
    ladders = {"rcprop": {"I_max": (1, 5)}, "ipopt": {"tol": (1e-2,)}}
    runs = plan(
        ["eight"], ["rcprop", "ipopt"], [], precision=Precision(ladders=ladders, closed_loop=False)
    )
    keys = {(r.settings, r.solver) for r in runs}
    assert not any("suboptimality=false" in t for t, _ in keys)
    assert {("default", "rcprop"), ("replay=ipopt", "ipopt")} <= keys
    assert ("replay=ipopt;rcprop.I_max=5", "rcprop") in keys
    assert len(runs) == 4 + 2 + 1


def test_declared_ladders_are_used_and_replaced_option_by_option():
    p = Precision(ladders={"gauss_newton": {"tol": (1e-3,)}})
    ladder = p.ladder("gauss_newton")
    assert ladder["tol"] == (1e-3,) and ladder["max_iter"] == (1, 2, 3, 5, 10)
    assert Precision().ladder("ipopt")["tol"][0] == 1e-2


@pytest.mark.parametrize(
    ("sets", "precision", "message"),
    [
        (["rcprop.I_max=1"], Precision(), "sweeps solver options by their ladders"),
        (["replay=ipopt"], Precision(), "sets replay itself"),
        ([], Precision(source="nope"), "--replay-source nope: unknown solver"),
        ([], Precision(ladders={"ipopt": {"nope": (1,)}}), "ipopt has no option nope"),
        ([], Precision(ladders={"sqp": {"max_iter": (1,)}}), "sqp is not among the solvers"),
    ],
)
def test_bad_precision_plans_are_one_line(sets, precision, message):
    with pytest.raises(ConfigError, match=message):
        plan(["eight"], ["rcprop", "ipopt"], sets, precision=precision)


def _steps(solver: str, wall: float, own: float) -> pd.DataFrame:
    n = 4
    return pd.DataFrame(
        {
            "t": [0.05 * j for j in range(n)],
            "solve_time_s": [wall] * n,
            "solver_time_s": [own] * n,
            "success": [True] * n,
            "converged": [True] * n,
            "status": ["converged"] * n,
            "suboptimality": [0.0] * n,
            "iterations": [1] * n,
            "violation": [0.0] * n,
            "active_changed": [False] * n,
            **{c: [0.0] * n for c in ("x", "y", "theta", "x_ref", "y_ref", "theta_ref")},
        }
    )


def test_ratios_on_both_clocks():
    rows = [
        summarize_run(
            _steps("rcprop", 10e-6, math.nan), RunKey("e", "default", "rcprop"), 0, "done"
        ),
        summarize_run(_steps("ipopt", 500e-6, 300e-6), RunKey("e", "default", "ipopt"), 0, "done"),
    ]
    out = add_ratios(rows).set_index("solver")
    assert out.loc["ipopt", "ratio_median"] == pytest.approx(50)
    assert out.loc["ipopt", "solver_time_median_s"] == pytest.approx(300e-6)
    assert out.loc["ipopt", "ratio_solver_median"] == pytest.approx(30)  # over RCPROP's wall time
    assert math.isnan(out.loc["rcprop", "solver_time_median_s"])
    assert out.loc["rcprop", "ratio_solver_median"] == pytest.approx(1)


def test_the_fixed_call_cost_is_a_trivial_solve():
    sc = short()
    ocp = OCP(sc.problem())
    from solvers.registry import make_solver

    s = make_solver("rcprop", ocp, sc.solver_options("rcprop"))
    cost = call_cost(s, ocp, repeats=5)
    assert 0 < cost < 0.05
    r = s.solve(np.zeros(6), np.zeros((sc.spec.Np + 1, 6)), None)
    assert r.converged and r.iterations == 0 and np.all(r.u == 0)  # nothing to do: J = 0


def test_a_failing_solver_has_no_call_cost(recorders):
    class Failing(Recorder):
        def solve(self, state, ref_window, warm):
            return SolveResult(np.full(self.n, np.nan), np.nan, Status.FAILED, 0)

    ocp = OCP(short().problem())
    assert math.isnan(call_cost(Failing(ocp, {}), ocp, repeats=3))


def test_a_precision_plan_beyond_the_run_limit_is_refused_before_it_is_built():
    from benchmarks.harness.plan import PlanLimits

    # 2 solvers: 3 base runs each and 2 per rung (8 rcprop, 6 ipopt): 34 runs per sweep point
    with pytest.raises(ConfigError, match="the plan has 68 runs, above the limit of 40"):
        plan(["eight"], ["rcprop", "ipopt"], ["T=0.05,0.1"], PlanLimits(max_runs=40), Precision())
    assert len(plan(["eight"], ["rcprop", "ipopt"], [], precision=Precision())) == 34


def test_native_options_that_differ_between_settings_are_kept_per_settings():
    from benchmarks.harness.executor import solvers_meta

    runs = plan(["eight"], ["fatrop", "rcprop"], ["Np:Nc=6:3,10:5"])
    natives = {
        r.key: ({"equality": [True] * r.scenario.spec.Np} if r.solver == "fatrop" else {})
        for r in runs
    }
    meta = solvers_meta(runs, natives)
    assert meta["fatrop"]["native"] == {"equality": [True] * 6}
    assert meta["fatrop"]["native_by_settings"] == {"Np=10;Nc=5": {"equality": [True] * 10}}
    assert meta["rcprop"]["native"] == {} and meta["rcprop"]["native_by_settings"] == {}


def test_a_step_without_the_solvers_clock_leaves_its_own_clock_median_to_the_others():
    d = _steps("ipopt", 500e-6, 300e-6)
    d.loc[1, "solver_time_s"] = math.nan  # a step that raised: no t_wall_total
    rows = [
        summarize_run(
            _steps("rcprop", 10e-6, math.nan), RunKey("e", "default", "rcprop"), 0, "done"
        ),
        summarize_run(d, RunKey("e", "default", "ipopt"), 0, "done"),
    ]
    out = add_ratios(rows).set_index("solver")
    assert out.loc["ipopt", "solver_time_median_s"] == pytest.approx(300e-6)
    assert out.loc["ipopt", "ratio_solver_median"] == pytest.approx(30)  # not the wall clock's 50
