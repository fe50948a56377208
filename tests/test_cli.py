"""The command line end to end: ``list``, the trace pass, and a machine that differs from the usual
(no home folder, a compiler that fails). ``python -m benchmarks`` with reference workers:
``test_resume.py``; its one-line errors: ``test_input.py``."""

from pathlib import Path

import pandas as pd
from guarantees_helpers import TINY_RUN

from benchmarks.cli import main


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


def test_no_home_folder_caches_in_a_temporary_folder_and_says_so(tmp_path, monkeypatch, capsys):
    home = tmp_path / "nonexistent" / "home"
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.delenv("NMPCBENCH_CACHE", raising=False)
    assert main([*TINY_RUN, "--out", str(tmp_path / "out")]) == 0
    assert not home.parent.exists()  # nothing created beneath a home that does not exist
    assert "does not exist; caching compiled code in" in capsys.readouterr().err
    assert pd.read_csv(tmp_path / "out" / "summary.csv")["failures"].tolist() == [0]


def test_a_failing_compiler_is_named_with_its_exit_status(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NMPCBENCH_CACHE", str(tmp_path / "cache"))  # nothing compiled yet
    monkeypatch.setenv("CC", "/bin/false")
    assert main([*TINY_RUN, "--out", str(tmp_path / "out")]) == 0  # a failed build is a failed run
    err = capsys.readouterr().err
    assert "build failed" in err and "with /bin/false failed (exit status 1): no output" in err
    status = pd.read_csv(Path(tmp_path / "out" / "summary.csv"))["run_status"].iloc[0]
    assert status.startswith("build failed")


def test_a_run_without_quiet_draws_its_progress_bar(tmp_path, capsys):
    """Every other test runs quiet: this one draws the bar, which counts the steps of every round
    (3 rounds of 4 steps, more when a disturbed block is timed again) and then the group done."""
    argv = [a for a in TINY_RUN if a != "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err.replace("\r", "\n")
    assert "/12 [" in err and "step/s" in err and "group 1/1 done" in err, err
