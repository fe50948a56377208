"""A machine that differs from the usual: no home folder, a compiler that fails (through the CLI)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from benchmarks.cli import main

TINY = [
    "run",
    "eight",
    "--solver",
    "rcprop",
    "--no-suboptimality",
    "--quiet",
    "--set",
    "duration=0.2",
]


def test_no_home_folder_caches_in_a_temporary_folder_and_says_so(tmp_path, monkeypatch, capsys):
    home = tmp_path / "nonexistent" / "home"
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.delenv("NMPCBENCH_CACHE", raising=False)
    assert main([*TINY, "--out", str(tmp_path / "out")]) == 0
    assert not home.parent.exists()  # nothing created beneath a home that does not exist
    assert "does not exist; caching compiled code in" in capsys.readouterr().err
    assert pd.read_csv(tmp_path / "out" / "summary.csv")["failures"].tolist() == [0]


def test_a_failing_compiler_is_named_with_its_exit_status(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NMPCBENCH_CACHE", str(tmp_path / "cache"))  # nothing compiled yet
    monkeypatch.setenv("CC", "/bin/false")
    assert main([*TINY, "--out", str(tmp_path / "out")]) == 0  # a failed build is a failed run
    err = capsys.readouterr().err
    assert "build failed" in err and "with /bin/false failed (exit status 1): no output" in err
    status = pd.read_csv(Path(tmp_path / "out" / "summary.csv"))["run_status"].iloc[0]
    assert status.startswith("build failed")
