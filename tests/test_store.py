"""What the results store guarantees a results folder, through the command line.

One writer at a time (two commands on one folder: one of them gets it, the other is one line
naming it); every table a run writes, with its columns; strict JSON in every file the harness
writes; run.json written at the start and at the end of a command, never per run; a full disk that
keeps the finished runs; an ``--out`` that cannot be a results folder, and a working directory
that no longer exists, refused in one line with nothing written. What ``--resume`` checks:
``test_resume.py``. Concurrent writers are forked children calling the command line (see
``guarantees_helpers.Child``).
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from guarantees_helpers import (
    ERROR_PREFIX,
    QUICK_RUN,
    TINY_RUN,
    Child,
    assert_one_line_error,
    assert_unchanged,
    cli,
    names_folder,
    snapshot,
    steps_key_duplicates,
    strict_json,
    wait_for,
)

from benchmarks.cli import main
from benchmarks.store import ResultsFolder, RunRecord, schema, write_json
from benchmarks.store import folder as folder_mod
from benchmarks.store.schema import LOCK_FILE

#: Four runs of 20 steps: long enough for a second writer to arrive while the first one works.
SWEEP = [*QUICK_RUN, "--set", "duration=1", "--set", "seed=0,1,2,3"]
SWEEP_RUNS, SWEEP_STEPS = 4, 20
#: RCPROP and IPOPT on eight, no reference solves; TWO: 10 steps each.
PAIR = ["run", "eight", "--solver", "rcprop", "--solver", "ipopt", "--no-suboptimality", "--quiet"]
TWO = [*PAIR, "--set", "duration=0.5"]

@pytest.fixture(autouse=True)
def cwd(tmp_path, monkeypatch):
    """Every test runs in its own empty working folder (the default results/ would land here)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(argv) -> None:
    res = cli(argv)
    assert res.code == 0, f"nmpcbench {' '.join(map(str, argv))} failed:\n{res.err[-3000:]}"


# -- one writer at a time --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """One tiny run in this process first, so that forked writers start warm (RCPROP's compiled
    loop loaded), as a second command would be a second or two after the first."""
    _run([*TINY_RUN, "--out", tmp_path_factory.mktemp("warm") / "out"])


def _assert_whole_sweep(out: Path) -> None:
    steps = pd.read_csv(out / "steps.csv", dtype={"scenario": str, "settings": str, "solver": str})
    dup = steps_key_duplicates(out / "steps.csv")
    assert dup == 0, f"steps.csv holds {dup} duplicate (scenario, settings, solver, step) rows"
    assert len(steps) == SWEEP_RUNS * SWEEP_STEPS, f"{len(steps)} step rows"
    assert steps.groupby(["scenario", "settings", "solver"]).ngroups == SWEEP_RUNS


def _one_line_naming(err: str, folder: Path) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, err[-3000:]
    assert len(lines) == 1 and lines[0].startswith(ERROR_PREFIX), err[-3000:]
    assert names_folder(lines[0], folder), f"the line does not name {folder}: {lines[0]}"


def test_two_runs_started_at_once_on_one_new_out(warm, cwd):
    """Exactly one of two simultaneous writers gets the folder; the other is one line naming it."""
    out = cwd / "out"
    gate_r, gate_w = os.pipe()
    a = Child([*SWEEP, "--out", out], cwd.parent / f"{cwd.name}-a.err", gate=gate_r)
    b = Child([*SWEEP, "--out", out], cwd.parent / f"{cwd.name}-b.err", gate=gate_r)
    os.close(gate_r)
    os.write(gate_w, b"go")  # both start at the same instant
    os.close(gate_w)
    try:
        codes = sorted([a.wait(90), b.wait(90)])
    finally:
        a.kill()
        b.kill()
    assert codes == [0, 2], f"exit codes {codes}\nA: {a.err[-2000:]}\nB: {b.err[-2000:]}"
    loser = a if a.code == 2 else b
    _one_line_naming(loser.err, out)
    _assert_whole_sweep(out)


def test_a_second_writer_is_refused_while_the_first_runs(warm, cwd):
    """A --resume of a folder another nmpcbench is writing is refused, naming the folder; the first
    writer's sweep is whole, without duplicate rows."""
    out = cwd / "out"
    a = Child([*SWEEP, "--out", out], cwd.parent / f"{cwd.name}-a.err")
    try:
        started = lambda: out.is_dir() and any(out.iterdir())
        assert wait_for(lambda: started() or a.poll() is not None, 90)
        assert a.poll() is None, f"the first writer ended before the test could start:\n{a.err}"
        res = cli([*SWEEP, "--out", out, "--resume"])
        assert_one_line_error(res)
        _one_line_naming(res.err, out)
        assert a.wait(90) == 0, a.err[-3000:]
    finally:
        a.kill()
    _assert_whole_sweep(out)
    meta = json.loads((out / "run.json").read_text())
    assert len(meta["invocations"]) == 1, "one command wrote this folder"


# -- an --out that cannot be a results folder ------------------------------------------------------
def test_only_a_lock_file_is_an_empty_out_and_anything_else_is_refused(cwd):
    """A folder holding nothing but a lock file (a killed writer's) is empty: the run writes into
    it. A folder holding anything else is refused, and not even a lock file is added to it."""
    out = cwd / "o"
    out.mkdir()
    (out / LOCK_FILE).touch()
    _run([*TINY_RUN, "--out", out])
    res = ResultsFolder(out).read()  # readers ignore the lock
    assert res.problems == [] and len(res.records) == 1
    kept = cwd / "kept"
    kept.mkdir()
    (kept / "keep.txt").write_text("mine")
    before = snapshot(kept)
    line = assert_one_line_error(cli([*TINY_RUN, "--out", "kept"]))
    assert line == (
        f"{ERROR_PREFIX} --out kept exists and is not empty: use --resume, or another --out"
    )
    assert_unchanged(before, kept)


def test_an_empty_out_is_refused(cwd):
    before = snapshot(cwd)
    line = assert_one_line_error(cli([*TINY_RUN, "--out", ""]))
    assert line == f"{ERROR_PREFIX} --out needs a folder name, got an empty one"
    assert_unchanged(before, cwd, "the working folder")


def _immutable_folder(cwd: Path) -> str | None:
    """An empty folder ``readonly`` that even root cannot write into (``chattr +i``), or None
    where the file system has no such attribute."""
    d = cwd / "readonly"
    d.mkdir()
    if (
        shutil.which("chattr")
        and subprocess.run(["chattr", "+i", str(d)], capture_output=True, check=False).returncode
        == 0
    ):
        return d.name
    d.rmdir()
    return None


#: --out, and what the one line says after it.
OUTS = {
    "a file": ("afile", " is not a folder"),
    "/dev/null": ("/dev/null", " is not a folder"),
    "below a file": ("afile/sub", ": cannot create the folder (Not a directory)"),
    "/proc/self/foo": ("/proc/self/foo", ": cannot create the folder (No such file or directory)"),
    "a read-only folder": ("readonly", ": cannot lock the folder (Operation not permitted)"),
}


@pytest.mark.parametrize("kind", list(OUTS))
def test_an_out_that_cannot_be_written_is_one_line(kind, cwd):
    (cwd / "afile").write_text("mine\n")
    out, says = OUTS[kind]
    if kind == "a read-only folder" and _immutable_folder(cwd) is None:
        out, says = OUTS["/proc/self/foo"]  # a path that cannot be created either
    before = snapshot(cwd)
    try:
        line = assert_one_line_error(cli([*TINY_RUN, "--out", out]))
    finally:
        if kind == "a read-only folder":
            subprocess.run(["chattr", "-i", str(cwd / "readonly")], check=False)
    assert line == f"{ERROR_PREFIX} --out {out}{says}"
    assert_unchanged(before, cwd, "the working folder")


@pytest.mark.parametrize("out", [None, "absolute"], ids=["default-out", "absolute-out"])
def test_a_deleted_working_directory_is_one_line(out, cwd, monkeypatch):
    """Refused up front, whether the results folder would go under the working directory (the
    default) or elsewhere (an absolute --out, which is not created)."""
    gone = cwd / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    argv = TINY_RUN if out is None else [*TINY_RUN, "--out", cwd / "out"]
    line = assert_one_line_error(cli(argv))
    assert line == f"{ERROR_PREFIX} the working directory no longer exists; cd to one that does"
    assert sorted(p.name for p in cwd.iterdir()) == []


# -- the tables and the JSON files a run writes ----------------------------------------------------
def test_a_short_run_writes_every_table(cwd):
    out = cwd / "r"
    argv = ["run", "eight", "--solver", "rcprop", "--solver", "ipopt", "--set", "duration=0.5"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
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
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and len(meta["done"]) == 2
    for key in schema.RUN_JSON_KEYS:
        assert key in meta, key
    assert meta["scenarios"]["eight"]["duration=0.5"]["duration"] == 0.5


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A two-run sweep without the suboptimality reference, a tiny measurement and a baseline made
    from it."""
    d = tmp_path_factory.mktemp("json")
    _run([*TWO, "--out", d / "run"])
    measure = ["measure", "eight", "--solver", "rcprop", "--repeats", "1", "--duration", "0.2"]
    _run([*measure, "--quiet", "--out", d / "measure"])
    _run(["baseline", d / "measure", "--out", d / "baseline.json"])
    return d


@pytest.mark.parametrize("what", ["run", "measure", "baseline.json"])
def test_every_json_the_harness_writes_is_strict(what, written):
    root = written / what
    files = [root] if root.is_file() else sorted(root.rglob("*.json"))
    assert files, f"no JSON file in {root}"
    bad = []
    for f in files:
        try:
            strict_json(f.read_text(encoding="utf-8"))
        except ValueError as e:
            bad.append(f"{f.relative_to(written)}: {e}")
    assert not bad, "not strict JSON:\n" + "\n".join(bad)


def test_a_number_that_is_not_finite_is_written_null_and_read_as_nan(written, cwd):
    run = written / "run"
    rec = next(r for r in ResultsFolder(run).records() if r.key.solver == "ipopt")
    assert rec.summary["subopt_median"] is not None and math.isnan(rec.summary["subopt_median"])
    mark = strict_json((run / "runs" / f"{rec.id}.json").read_text())
    assert mark["summary"]["subopt_median"] is None
    assert RunRecord.from_json({**mark, "build_time_s": None}, "x").build_time_s != 0
    f = cwd / "x.json"
    write_json(
        f,
        {
            "a": math.nan,
            "b": [np.float32(np.inf), -math.inf, np.int64(3)],
            "c": (1.5, np.nan),
            "d": np.array([1.0, np.nan]),
        },
    )
    assert strict_json(f.read_text()) == {
        "a": None,
        "b": [None, None, 3],
        "c": [1.5, None],
        "d": [1.0, None],
    }


def test_run_json_is_written_once_per_invocation_end(cwd, monkeypatch):
    metas, reads = [], []
    real_write, real_read = ResultsFolder.write_meta, RunRecord.from_json.__func__

    def write_meta(self, meta):
        metas.append(list(meta.done))
        real_write(self, meta)

    def from_json(cls, data, where):
        reads.append(where)
        return real_read(cls, data, where)

    monkeypatch.setattr(ResultsFolder, "write_meta", write_meta)
    monkeypatch.setattr(RunRecord, "from_json", classmethod(from_json))
    out = cwd / "s"
    assert main([*PAIR, "--set", "duration=0.2", "--set", "Np=6,7", "--out", str(out)]) == 0
    assert [len(d) for d in metas] == [0, 4]  # at the start and at the end, never per run
    assert reads == []  # no mark is read back while the sweep runs
    # readers take done from the marks, whatever run.json says (a kill before its last write)
    meta = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**meta, "done": [], "complete": False}))
    res = ResultsFolder(out).read()
    assert res.meta.done == res.meta.planned and len(res.meta.done) == 4
    summary = pd.read_csv(out / "summary.csv")
    assert summary["ratio_mean"].notna().sum() == 4  # every ratio, rewritten at the end


def test_a_full_disk_is_one_line_and_keeps_finished_runs(cwd, monkeypatch):
    real = folder_mod.write_text
    calls = []

    def full(path, text):
        if path.name.endswith(".steps.csv"):
            calls.append(path)
        if len(calls) > 1:  # the second run's first file
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, text)

    monkeypatch.setattr(folder_mod, "write_text", full)
    out = cwd / "full"
    line = assert_one_line_error(cli([*TWO, "--out", out]))
    assert "No space left on device" in line and str(out) in line, line
    assert [r.key.solver for r in ResultsFolder(out).records()] == ["rcprop"]
    monkeypatch.setattr(folder_mod, "write_text", real)
    assert main([*TWO, "--out", str(out), "--resume"]) == 0
    assert len(ResultsFolder(out).records()) == 2
