"""Bad input: one line saying what and where, exit 2, no traceback, nothing written."""

import subprocess
import sys

import pandas as pd
import pytest

from benchmarks.cli import main
from benchmarks.harness.plan import parse_set, plan, settings_key

BAD = [
    (["run", "nosuch"], "unknown scenario 'nosuch'"),
    (["run", "eight", "--solver", "nosuch"], "unknown solver 'nosuch'"),
    (["run", "eight", "--set", "bogus=1"], "unknown key 'bogus'"),
    (["run", "eight", "--set", "Np=abc"], "Np must be an integer"),
    (["run", "eight", "--set", "T=0"], "T must be > 0"),
    (["run", "eight", "--set", "T=-0.1"], "T must be > 0"),
    (["run", "eight", "--set", "Nc=7"], "Nc must be in 1..Np"),
    (["run", "eight", "--set", "R=[-1,0,0]"], "R must be non-negative"),
    (["run", "eight", "--set", "Q=[1,2]"], "Q must be a list of 6 numbers"),
    (["run", "eight", "--set", "rcprop.I_max=0"], "rcprop.I_max must be >= 1"),
    (["run", "eight", "--set", "rcprop.bogus=1"], "unknown option rcprop.bogus"),
    (["run", "eight", "--set", "nosolver.x=1"], "unknown solver 'nosolver'"),
    (["run", "eight", "--set", "constraints=hard"], "rcprop has no hard constraints"),
    (
        ["run", "eight", "--solver", "gauss_newton", "--set", "constraints=hard"],
        "gauss_newton has no hard constraints",
    ),
    (["run", "eight", "--set", "constraints=soft"], "constraints must be none | penalty | hard"),
    (["run", "eight", "--set", "Np:Nc=6:3,20"], "has 1 values for 2 keys"),
    (["run", "eight", "--set", "Np"], "expected KEY=V1,V2"),
    (["run", "/no/such/file.toml"], "does not exist"),
    (["run", "eight", "eight"], "scenario eight is named twice"),
    (["run", "eight", "--set", "reference=x.csv"], "needs quotes"),
    (["run", "eight", "--resume"], "--resume needs --out"),
    (["run"], "the following arguments are required"),
    (["frobnicate"], "invalid choice"),
]


@pytest.mark.parametrize("argv,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path):
    out = tmp_path / "out"
    code = _main(
        argv
        + (
            ["--out", str(out)]
            if argv[:1] == ["run"] and len(argv) > 1 and "--resume" not in argv
            else []
        )
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert message in err and len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert not out.exists()  # nothing written


def test_an_empty_out_is_refused(capsys):
    assert _main(["run", "eight", "--solver", "rcprop", "--out", ""]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "nmpcbench: error: --out needs a folder name, got an empty one"


def _main(argv):
    try:
        return main(argv)
    except SystemExit as e:  # argparse's own errors
        return e.code


@pytest.mark.parametrize(
    "content,message",
    [
        ("T = [", "malformed TOML"),
        ("T = 0.05\nfoo = 1\n", "unknown key 'foo'"),
        ("[solvers.nosuch]\nx = 1\n", "solvers.nosuch"),
        ("[solvers.rcprop]\nI_max = 0.5\n", "rcprop.I_max must be an integer"),
        ("Np = true\n", "Np must be an integer"),
    ],
)
def test_malformed_scenario_files(content, message, tmp_path, capsys):
    f = tmp_path / "mine.toml"
    f.write_text(content)
    assert _main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and str(f) in err and len(err.strip().splitlines()) == 1


def test_existing_results_are_never_touched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert _main(["run", "eight", "--out", str(out)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine" and len(list(out.iterdir())) == 1


def test_no_traceback_from_the_console_script(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "benchmarks", "run", "eight", "--set", "T=0"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert p.returncode == 2
    assert p.stderr.strip() == "nmpcbench: error: eight with T=0: T must be > 0, got 0.0"


def test_list_names_every_scenario_and_solver(capsys):
    from scenarios import scenario_names
    from solvers.registry import available_solvers

    assert main(["list"]) == 0
    listed: dict[str, list[str]] = {}
    section = ""
    for line in capsys.readouterr().out.splitlines():
        if not line.startswith(" "):
            section = line.rstrip(":")
        elif not line.strip().startswith("options:"):
            listed.setdefault(section, []).append(line.split()[0])
    assert listed["scenarios"] == scenario_names()
    assert set(scenario_names()) >= {
        "eight",
        "eight_constrained",
        "eight_robot",
        "eight_heading",
        "eight_robot_paper_weights",
    }
    assert listed["solvers"] == available_solvers()
    assert {"rcprop", "rprop", "ipopt", "active_set"} <= set(listed["solvers"])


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


def test_a_short_run_writes_every_table(tmp_path):
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "eight",
                "--solver",
                "rcprop",
                "--solver",
                "ipopt",
                "--set",
                "duration=0.5",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    from benchmarks.store import schema

    steps = pd.read_csv(out / "steps.csv")
    summary = pd.read_csv(out / "summary.csv")
    iters = pd.read_csv(out / "iterations.csv")
    assert list(steps.columns) == schema.STEP_COLUMNS and len(steps) == 20
    assert list(summary.columns) == schema.SUMMARY_COLUMNS and len(summary) == 2
    assert list(iters.columns) == schema.ITERATION_COLUMNS
    assert set(iters["solver"]) == {"rcprop", "ipopt"}
    s = summary.set_index("solver")
    for stat in ("mean", "median", "max"):  # each ratio is over RCPROP's time of the same run
        assert s.loc["ipopt", f"ratio_{stat}"] == pytest.approx(
            s.loc["ipopt", f"time_{stat}_s"] / s.loc["rcprop", f"time_{stat}_s"]
        )
        assert s.loc["ipopt", f"time_{stat}_s"] != s.loc["rcprop", f"time_{stat}_s"]
    import json

    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and len(meta["done"]) == 2
    for key in schema.RUN_JSON_KEYS:
        assert key in meta, key
    assert meta["scenarios"]["eight"]["duration=0.5"]["duration"] == 0.5


def test_trace_pass_fills_iteration_times_without_changing_the_loop(tmp_path):
    base = ["run", "eight", "--set", "duration=0.3", "--quiet", "--no-suboptimality"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--trace", "--out", str(tmp_path / "b")]) == 0
    a, b = (pd.read_csv(tmp_path / d / "iterations.csv") for d in "ab")
    assert a["time_s"].isna().all()  # the timed run never carries timestamps
    assert b["time_s"].notna().all() and (b["time_s"] > 0).all()
    assert set(b["solver"]) == {"rcprop", "ipopt", "active_set"}
    cols = ["x", "y", "ax", "ay", "iterations"]
    sa, sb = (pd.read_csv(tmp_path / d / "steps.csv") for d in "ab")
    pd.testing.assert_frame_equal(sa[cols], sb[cols])


def test_module_entry_point_with_reference_workers(tmp_path):
    """``python -m benchmarks`` with spawned reference workers (they must not rerun the command)."""
    out = tmp_path / "m"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "benchmarks",
            "run",
            "eight",
            "--solver",
            "rcprop",
            "--set",
            "duration=0.3",
            "--jobs",
            "2",
            "--quiet",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    steps = pd.read_csv(out / "steps.csv")
    assert len(steps) == 6 and steps["reference_cost"].notna().all()
