"""The statistics of a seed study on hand-made tables: the bootstrap interval, Holm's correction,
the identical case, the paired test's direction and the failure rate."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from benchmarks.report.robust.stats import (
    IDENTICAL,
    NO_DIFFERENCE,
    UNTESTED,
    bootstrap_mean,
    failed,
    holm,
    pair_tests,
    scalar_rms,
    solver_stats,
)


def _table(columns: dict[str, list[float]], failed_runs: dict[str, set[int]] | None = None):
    rows = []
    for solver, values in columns.items():
        for seed, v in enumerate(values):
            bad = seed in (failed_runs or {}).get(solver, set())
            rows.append({"seed": seed, "solver": solver, "rms": v, "failed": bad})
    return pd.DataFrame(rows)


def test_holm_on_a_known_example():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.01]) == pytest.approx([0.5, 0.02])
    assert holm([0.6, 0.7]) == pytest.approx([1.0, 1.0])  # capped at 1, never decreasing
    assert holm([]) == []


def test_the_bootstrap_interval_contains_the_mean_and_is_the_same_twice():
    values = [0.10, 0.12, 0.11, 0.15, 0.09, 0.13, 0.30, 0.12]
    mean, low, high = bootstrap_mean(values)
    assert mean == pytest.approx(sum(values) / len(values))
    assert low < mean < high
    assert 0.09 <= low and high <= 0.30
    assert bootstrap_mean(values) == (mean, low, high)  # a fixed seed


def test_the_bootstrap_of_equal_values_or_of_one_value():
    assert bootstrap_mean([0.25, 0.25, 0.25]) == (0.25, 0.25, 0.25)
    mean, low, high = bootstrap_mean([0.2, math.nan])
    assert mean == 0.2 and math.isnan(low) and math.isnan(high)
    assert all(math.isnan(v) for v in bootstrap_mean([]))


def test_the_failure_rate_counts_failed_steps_and_runs_not_done():
    assert not failed({"failures": 0, "run_status": "done"})
    assert failed({"failures": 2, "run_status": "done"})
    assert failed({"failures": 0, "run_status": "lost_track"})
    table = _table({"rcprop": [0.1, 0.2, 0.3, 0.4]}, {"rcprop": {1, 3}})
    (s,) = solver_stats(table, ["rcprop", "ipopt"])
    assert (s.solver, s.runs, s.failed, s.failure_rate) == ("rcprop", 4, 2, 0.5)
    assert s.median == pytest.approx(0.25) and s.mean == pytest.approx(0.25)


def test_scalar_rms_is_the_robots_position_error_else_the_first_tracked_state():
    row = {"rms_x": 0.3, "rms_y": 0.4, "rms_theta": 9.0, "rms_p": 0.5}
    assert scalar_rms(row, ("x", "y", "theta")) == pytest.approx(0.5)
    assert scalar_rms(row, ("p", "theta")) == 0.5


def test_identical_solvers_get_no_p_value():
    same = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    (t,) = pair_tests(_table({"ipopt": same, "active_set": list(same)}), ["ipopt", "active_set"])
    assert (t.first, t.second, t.n, t.outcome) == ("ipopt", "active_set", 6, IDENTICAL)
    assert math.isnan(t.p) and math.isnan(t.p_holm) and t.median_diff == 0
    # two optima within the solvers' tolerances (1e-9 of the RMS) are identical too
    near = [v * (1 + 1e-9 * (-1) ** i) for i, v in enumerate(same)]
    (t,) = pair_tests(_table({"ipopt": same, "active_set": near}), ["ipopt", "active_set"])
    assert t.outcome == IDENTICAL
    # 1e-5 of the RMS is a difference (here on every seed the same way: p = 2 / 2^6)
    apart = [v * (1 + 1e-5) for v in same]
    (t,) = pair_tests(_table({"ipopt": apart, "active_set": same}), ["ipopt", "active_set"])
    assert t.outcome == "worse" and t.p == pytest.approx(2 / 64)


def test_a_clear_difference_names_its_direction_and_holm_adjusts_over_the_pairs():
    base = [0.10, 0.13, 0.11, 0.16, 0.12, 0.15, 0.14, 0.17, 0.18, 0.19]
    worse = [v + 0.05 + 0.001 * i for i, v in enumerate(base)]
    table = _table({"rcprop": worse, "ipopt": base, "active_set": list(base)})
    tests = pair_tests(table, ["rcprop", "ipopt", "active_set"])
    assert [(t.first, t.second, t.outcome) for t in tests] == [
        ("rcprop", "ipopt", "worse"),
        ("rcprop", "active_set", "worse"),
        ("ipopt", "active_set", IDENTICAL),
    ]
    # two tested pairs with one p-value each (exact: 2 / 2^10): Holm doubles the smaller one
    assert tests[0].p == pytest.approx(2 / 1024)
    assert tests[0].p_holm == pytest.approx(4 / 1024) and tests[1].p_holm == pytest.approx(4 / 1024)
    flipped = pair_tests(table, ["ipopt", "rcprop"])
    assert flipped[0].outcome == "better" and flipped[0].median_diff < 0


def test_differences_all_zero_but_one_are_left_to_scipy():
    a = [0.1, 0.2, 0.3, 0.4, 0.5]
    b = [0.1, 0.2, 0.3, 0.4, 0.6]
    (t,) = pair_tests(_table({"rcprop": a, "ipopt": b}), ["rcprop", "ipopt"])
    assert t.outcome == NO_DIFFERENCE and t.n == 5
    assert 0.05 <= t.p <= 1 and t.p_holm == t.p


def test_a_pair_without_a_common_finite_seed_is_untested():
    table = _table({"rcprop": [0.1, math.nan], "ipopt": [math.nan, 0.2]})
    (t,) = pair_tests(table, ["rcprop", "ipopt"])
    assert (t.n, t.outcome) == (0, UNTESTED) and math.isnan(t.p_holm)
