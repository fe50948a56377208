"""The measurement: interleaved blocks in rotated orders, re-solves equal to the loop, intervals,
noise, and the CasADi backends' status read after the timer."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from benchmarks.cli import main
from benchmarks.harness.groups import GroupRunner, plan_groups
from benchmarks.harness.timing import GroupTiming, TimingPlan, order
from benchmarks.store.intervals import (
    BOOT_BLOCK,
    noise,
    ratio_interval,
    resampled_medians,
)
from scenarios import load
from solvers.base import Status
from solvers.problem.ocp import OCP
from solvers.registry import make_solver

SOLVERS = ["rcprop", "ipopt", "active_set", "gauss_newton", "rti"]


# -- the schedule ----------------------------------------------------------------------------------
def test_order_rotates_every_block_and_reverses_every_other_round() -> None:
    assert order(3, 0, 0) == [0, 1, 2]
    assert order(3, 0, 1) == [1, 2, 0]
    assert order(3, 1, 0) == [0, 2, 1]  # rotated by one, reversed
    # over n blocks of a round, each run takes each position once
    for r in range(2):
        positions = np.array([order(4, r, b) for b in range(4)])
        for run in range(4):
            assert sorted(np.where(positions == run)[1]) == [0, 1, 2, 3]


class _Recorder:
    """A stand-in loop that records which steps it was asked to advance or re-solve, and when."""

    def __init__(self, name: str, n: int, log: list) -> None:
        self.name, self.n, self.log, self.failure = name, n, log, None
        self.steps_done, self.resolved = 0, []

    def advance(self, stop: int) -> None:
        stop = min(stop, self.n)
        self.log.append((self.name, 0, self.steps_done, stop))
        self.steps_done = stop

    def resolve(self, start: int, stop: int, times: np.ndarray) -> None:
        stop = min(stop, self.steps_done)
        if start < stop:
            self.log.append((self.name, len(self.log), start, stop))
            times[start:stop] = 1.0


class _Probe:
    """A stand-in probe: every reading 1.0 (calm), but ``slow`` readings in a row of 9.0 once
    ``arm`` is set."""

    def __init__(self) -> None:
        self.best, self.slow, self.arm = 1.0, 0, False

    def read(self) -> float:
        if self.arm and self.slow:
            self.slow -= 1
            return 9.0
        return 1.0

    def undisturbed_array(self, readings: np.ndarray) -> np.ndarray:
        return readings <= 1.5 * self.best


def test_a_unit_interleaves_blocks_in_every_round() -> None:
    log: list = []
    loops = [_Recorder(n, 100, log) for n in "abc"]
    GroupTiming(loops, TimingPlan(rounds=3, block=40), _Probe()).finish()  # type: ignore[arg-type]
    # round 1: each block of every loop in turn, the order rotated per block
    assert [(e[0], e[2], e[3]) for e in log[:9]] == [
        ("a", 0, 40), ("b", 0, 40), ("c", 0, 40),
        ("b", 40, 80), ("c", 40, 80), ("a", 40, 80),
        ("c", 80, 100), ("a", 80, 100), ("b", 80, 100),
    ]  # fmt: skip
    resolves = log[9:]
    assert len(resolves) == 2 * 9  # two re-solve rounds of three blocks of three loops
    for lp in loops:
        assert len(lp.resolved) == 2 and all(np.all(t == 1.0) for t in lp.resolved)
    # round 2 at block 0: the order rotated by one and reversed
    assert [e[0] for e in resolves[:3]] == ["abc"[i] for i in order(3, 1, 0)] == ["a", "c", "b"]
    assert all(lp.undisturbed.all() for lp in loops)  # every block ran calm: no extra round


def test_a_block_that_never_ran_calm_runs_again_until_it_does() -> None:
    """Loop a's first block ran between slow readings in all three rounds (the probe reads slow
    around it each time): it, and only it, gets extra rounds until one runs calm."""
    log: list = []
    loops = [_Recorder(n, 80, log) for n in "ab"]
    probe = _Probe()

    class Slow(_Recorder):  # the readings around a's block 0 are slow, in every round
        def advance(self, stop: int) -> None:
            super().advance(stop)
            probe.arm, probe.slow = stop == 40, 1 if stop == 40 else 0

        def resolve(self, start: int, stop: int, times: np.ndarray) -> None:
            super().resolve(start, stop, times)
            extra = len(self.resolved) > 2 and np.isfinite(self.resolved[2][0])
            probe.arm, probe.slow = start == 0 and not extra, 1 if start == 0 else 0

    loops[0] = Slow("a", 80, log)
    GroupTiming(loops, TimingPlan(rounds=3, block=40, max_rounds=9), probe).finish()  # type: ignore[arg-type]
    extra = [e for e in log[4:] if e[0] == "a" and e[2] == 0]
    assert len(extra) == 3  # rounds 2 and 3, then one extra round, calm at last
    assert len([e for e in log[4:] if e[0] == "b"]) == 4  # b's two blocks in rounds 2 and 3
    assert loops[0].undisturbed.all() and loops[1].undisturbed.all()
    assert len(loops[0].resolved) == 3 and len(loops[1].resolved) == 2


# -- a real group -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def group_output():
    from benchmarks.harness.plan import plan

    runs = plan(["eight_constrained"], SOLVERS, ["duration=1.5", "suboptimality=false"])
    (group,) = plan_groups(runs, rotate=False)
    return GroupRunner(timing=TimingPlan(rounds=3, block=10)).run(group, reference=False, trace=False)


def test_every_resolve_returns_the_loops_input_bit_for_bit(group_output) -> None:
    for d in group_output.runs:
        assert d.out.run_status == "done"
        assert d.out.resolve_max_du == 0.0, d.key
        assert d.timing["resolve_max_du"] == 0.0


def test_a_steps_time_is_the_fastest_of_its_timed_solves(group_output) -> None:
    for d in group_output.runs:
        t = d.out.timings
        assert len(t) == 30 and 3 <= t.shape[1] <= 9 and np.all(t[:, :3] > 0)
        np.testing.assert_array_equal(d.out.steps["solve_time_s"], np.nanmin(t, axis=1) * 1e-9)
        assert d.timing["time_cold_s"] == t[0, 0] * 1e-9  # the loop's own first solve
        assert d.timing["rounds"] == np.isfinite(t).sum(axis=1).mean() >= 3
        assert 0 <= d.timing["disturbed_share"] <= 1


def test_intervals_hold_the_point_figures(group_output) -> None:
    base = group_output.runs[0]
    assert base.key.solver == "rcprop"
    t0 = float(np.median(base.out.steps["solve_time_s"]))
    for d in group_output.runs:
        f = d.timing
        t = float(np.median(d.out.steps["solve_time_s"]))
        assert f["time_median_lo_s"] <= t <= f["time_median_hi_s"]
        assert f["ratio_median_lo"] <= t / t0 <= f["ratio_median_hi"]
        assert 0 <= f["noise_rel"] < 10
    assert base.timing["ratio_median_lo"] == base.timing["ratio_median_hi"] == 1.0


# -- intervals and noise ---------------------------------------------------------------------------
def test_interval_of_a_known_distribution_covers_its_median() -> None:
    rng = np.random.default_rng(1)
    covered = 0
    for _ in range(40):
        x = rng.lognormal(mean=0.0, sigma=0.3, size=400)
        draws = resampled_medians([x], resamples=500)[0]
        lo, hi = ratio_interval(float(np.median(x)), draws, allowance=0.0)
        covered += lo <= 1.0 <= hi  # the lognormal's median is exp(0) = 1
    assert covered >= 34  # a 95% interval: 38 of 40 expected, 34 is far in the tail


def test_paired_ratio_of_a_scaled_series_is_exact() -> None:
    rng = np.random.default_rng(2)
    x = rng.lognormal(size=200)
    draws = resampled_medians([x, 2.5 * x])
    lo, hi = ratio_interval(2.5, draws[1] / draws[0], allowance=0.0)
    assert lo == pytest.approx(2.5) and hi == pytest.approx(2.5)


def test_intervals_are_a_function_of_the_times() -> None:
    x = np.random.default_rng(3).lognormal(size=150)
    theta = float(np.median(x))
    assert ratio_interval(theta, resampled_medians([x])[0]) == ratio_interval(
        theta, resampled_medians([x.copy()])[0]
    )


def test_too_few_steps_give_no_interval() -> None:
    lo, hi = ratio_interval(1.0, resampled_medians([np.ones(BOOT_BLOCK)])[0])
    assert math.isnan(lo) and math.isnan(hi)


def test_noise_is_the_median_robust_relative_spread() -> None:
    t = np.array([[10.0, 10.0, 12.0], [20.0, 20.0, 20.0], [10.0, 11.0, 12.0]])
    # per step 1.4826 * MAD / median: 0, 0, 1.4826 / 11
    assert noise(t) == pytest.approx(0.0)
    t[0] = [9.0, 10.0, 11.0]
    assert noise(t) == pytest.approx(1.4826 / 11)
    assert math.isnan(noise(t[:, :1]))


# -- the CasADi backends' status, read after the timer --------------------------------------------
@pytest.fixture(scope="module")
def eight():
    sc = load("eight")
    return sc, OCP(sc.problem("ipopt"))


def _step(sc):
    window = sc.reference_trajectory(sc.spec.Np + 2)[: sc.spec.Np + 1]
    return np.array(sc.q0, dtype=float), window


@pytest.mark.parametrize("name", ["ipopt", "active_set"])
def test_status_is_read_after_the_call_and_belongs_to_its_own_solve(eight, name) -> None:
    sc, ocp = eight
    solver = make_solver(name, ocp, {**sc.solver_options(name), "max_iter": 1})
    state, window = _step(sc)
    first = solver.solve(state, window, None)
    assert first._stats is None  # nothing read inside the call
    bad = solver.solve(np.full_like(state, np.nan), window, None)  # settles the first one
    assert first._stats is not None
    assert first.reported is Status.BUDGET_EXHAUSTED and first.iterations == 1
    assert first.success and not first.converged
    assert not bad.success and bad.status is not Status.CONVERGED  # never read as a success


def test_a_converged_solve_reads_converged(eight) -> None:
    sc, ocp = eight
    solver = make_solver("active_set", ocp, sc.solver_options("active_set"))
    res = solver.solve(*_step(sc), None)
    assert res.converged and res.iterations >= 1 and math.isfinite(res.solver_time_s)
    assert res.extras["native_status"] == "Solve_Succeeded"


# -- the command line ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "extra, message",
    [
        (["--rounds", "0"], "--rounds must be between 1 and 100, got 0"),
        (["--rounds", "1000000000"], "--rounds must be between 1 and 100, got 1000000000"),
        (["--block", "0"], "--block must be >= 1, got 0"),
        (["--cpu", "4096"], "--cpu must be one of this process's CPUs"),
    ],
)
def test_bad_timing_options_are_one_line(extra, message, tmp_path, capsys) -> None:
    out = tmp_path / "r"
    argv = ["run", "eight", "--solver", "rcprop", "--set", "duration=0.5", *extra, "--quiet"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_summary_carries_the_interval_columns(tmp_path) -> None:
    out = tmp_path / "r"
    argv = ["run", "eight", "--solver", "rcprop", "--solver", "rti", "--set", "duration=1"]
    assert main([*argv, "--rounds", "2", "--no-suboptimality", "--quiet", "--out", str(out)]) == 0
    s = pd.read_csv(out / "summary.csv").set_index("solver")
    assert (s["rounds"] >= 2).all() and (s["resolve_max_du"] == 0).all()
    for solver in ("rcprop", "rti"):
        r = s.loc[solver]
        assert r["time_median_lo_s"] <= r["time_median_s"] <= r["time_median_hi_s"]
        assert r["ratio_median_lo"] <= r["ratio_median"] <= r["ratio_median_hi"]
