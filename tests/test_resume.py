"""A killed sweep keeps every finished run; --resume finishes the rest, redoing and duplicating none."""

import json
import time
from pathlib import Path

import pandas as pd
from guarantees_helpers import Child

from benchmarks.cli import main

#: 2 s of eight and eight_constrained (40 steps a run): a run lasts long enough for the kill to
#: come between the first finished run and the last.
STEPS = 40

SWEEP = [
    "run",
    "eight",
    "eight_constrained",
    "--solver",
    "rcprop",
    "--solver",
    "ipopt",
    "--set",
    "duration=2",
    "--quiet",
]
DETERMINISTIC = [
    "scenario",
    "settings",
    "solver",
    "step",
    "x",
    "y",
    "theta",
    "vx",
    "vy",
    "omega",
    "ax",
    "ay",
    "atheta",
    "iterations",
    "status",
]


def children(pid):
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_kill_and_resume(tmp_path):
    out = tmp_path / "swept"
    # the sweep in a forked copy of this process, a real separate process as an `nmpcbench run`
    # is (`python -m benchmarks` itself: test_cli), without a fresh interpreter's imports;
    # --jobs 2: reference workers, which must die with the killed sweep
    proc = Child([*SWEEP, "--jobs", "2", "--out", out], tmp_path / "stderr")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / "runs").glob("*.json")):
        assert proc.poll() is None, f"the sweep ended before it was killed: {proc.err}"
        time.sleep(0.01)
    workers = children(proc.pid)
    proc.kill()
    # its reference workers do not outlive it
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(w) for w in workers):
        time.sleep(0.05)
    assert workers and not any(alive(w) for w in workers)
    done_before = {p.name for p in (out / "runs").glob("*.json")}
    assert 1 <= len(done_before) < 4, "the kill came too late to test anything"
    mtimes = {
        p.name: p.stat().st_mtime_ns
        for p in (out / "runs").iterdir()
        if p.name.split(".")[0] + ".json" in done_before
    }

    assert main([*SWEEP, "--out", str(out), "--resume"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and len(meta["invocations"]) == 2
    for name, mtime in mtimes.items():  # finished runs were not redone
        assert (out / "runs" / name).stat().st_mtime_ns == mtime
    steps = pd.read_csv(out / "steps.csv")
    counts = steps.groupby(["scenario", "solver"]).size()
    assert len(counts) == 4 and (counts == STEPS).all()  # every run once, no duplicate rows
    assert len(pd.read_csv(out / "summary.csv")) == 4

    fresh = tmp_path / "fresh"  # compared on deterministic columns only: no reference needed
    assert main([*SWEEP, "--out", str(fresh), "--no-suboptimality"]) == 0
    a = steps[DETERMINISTIC].sort_values(["scenario", "solver", "step"]).reset_index(drop=True)
    b = (
        pd.read_csv(fresh / "steps.csv")[DETERMINISTIC]
        .sort_values(["scenario", "solver", "step"])
        .reset_index(drop=True)
    )
    pd.testing.assert_frame_equal(a, b)
