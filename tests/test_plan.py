"""Planning a sweep: the ``--set`` syntax, the runs a sweep's axes make, and ``--dry-run``, which
prints the plan and writes nothing."""

from __future__ import annotations

import pytest
from guarantees_helpers import cli, snapshot

from benchmarks.harness.plan import parse_set, plan, settings_key
from solvers.errors import ConfigError


def test_set_syntax():
    assert parse_set("Np=6,20") == [{"Np": 6}, {"Np": 20}]
    assert parse_set("T=0.05,0.1") == [{"T": 0.05}, {"T": 0.1}]
    assert parse_set("Np:Nc=6:3,20:10") == [{"Np": 6, "Nc": 3}, {"Np": 20, "Nc": 10}]
    assert parse_set("R=[1,2,3],[4,5,6]") == [{"R": [1, 2, 3]}, {"R": [4, 5, 6]}]
    assert parse_set("constraints=penalty,none") == [
        {"constraints": "penalty"},
        {"constraints": "none"},
    ]
    assert settings_key({"Np": 20, "Nc": 10}) == "Np=20;Nc=10"
    assert settings_key({}) == "default"


def test_an_integer_range_sweeps_every_integer_from_a_to_b():
    assert parse_set("seed=0..3") == [{"seed": s} for s in range(4)]
    assert parse_set("seed=2..2") == [{"seed": 2}]
    assert parse_set("seed=0..2,10") == [{"seed": 0}, {"seed": 1}, {"seed": 2}, {"seed": 10}]
    assert parse_set("delay=-1 .. 1") == [{"delay": -1}, {"delay": 0}, {"delay": 1}]
    assert parse_set('name="a..b"') == [{"name": "a..b"}]  # quoted: a string, no range


@pytest.mark.parametrize(
    "expr, message",
    [
        ("seed=5..2", "--set seed=5..2: the range 5..2 is empty (A..B needs A <= B)"),
        ("seed=0..x", "--set seed=0..x: a range A..B takes two integers, not '0..x'"),
        ("T=0.5..3", "--set T=0.5..3: a range A..B takes two integers, not '0.5..3'"),
        ("seed=0..", "--set seed=0..: a range A..B takes two integers, not '0..'"),
        (
            "seed=0..9999999",
            "--set seed=0..9999999: the range 0..9999999 has more than 1000000 values",
        ),
    ],
)
def test_a_bad_range_is_one_line(expr, message):
    with pytest.raises(ConfigError) as e:
        parse_set(expr)
    assert str(e.value) == message


def test_sets_form_a_cartesian_product():
    runs = plan(["eight"], ["rcprop"], ["Np:Nc=6:3,20:10", "rcprop.I_max=10,20,50"])
    # a sweep of RCPROP's own options keeps its base run of each settings (the ratios' base)
    assert [r.settings for r in runs] == [
        s
        for a, b in ((6, 3), (20, 10))
        for s in [f"Np={a};Nc={b}"] + [f"Np={a};Nc={b};rcprop.I_max={i}" for i in (10, 20, 50)]
    ]
    assert runs[-1].scenario.spec.Np == 20 and runs[-1].options["I_max"] == 50
    assert runs[0].options["I_max"] == 20  # the scenario's own


def test_a_sweep_of_one_solvers_option_varies_that_solver_alone():
    runs = plan(["eight"], ["rcprop", "ipopt"], ["ipopt.tol=1e-6,1e-8", "Np=6,8"])
    got = [(r.solver, r.settings) for r in runs]
    assert len(got) == len(set(got)) == 6  # RCPROP once per Np, not once per ipopt.tol too
    assert set(got) == {
        ("rcprop", "Np=6"),
        ("rcprop", "Np=8"),
        *(("ipopt", f"ipopt.tol={t};Np={n}") for t in ("1e-06", "1e-08") for n in (6, 8)),
    }


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["run", "eight", "--solver", "rcprop", "--set", "Np=6,8", "--dry-run"]
    res = cli([*argv, "--out", tmp_path / "out"], timeout=10)
    assert res.code == 0 and res.err == "", res.err
    assert res.out.splitlines() == [
        "eight  Np=6  rcprop  (480 steps)",
        "eight  Np=8  rcprop  (480 steps)",
        "plan: 2 runs, 960 closed-loop steps (dry run: nothing run or written)",
    ]
    assert snapshot(tmp_path) == {}
