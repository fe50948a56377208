"""Nothing lost, nothing mixed: one writer per results folder, an honest --resume, strict JSON.

Issue "Nothing lost, nothing mixed", cases 1 (no lock on a results folder), 2 (--resume never
checks what it resumes), 6 (every JSON file the harness writes is strict JSON) and 7 (a corrupt
folder given to --resume is one line, not a traceback). Concurrent and killed writers are forked
children calling the command line (see ``guarantees_helpers.Child``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
from guarantees_helpers import (
    ERROR_PREFIX,
    QUICK,
    QUICK_RUN,
    ROOT,
    TINY,
    TINY_RUN,
    Child,
    assert_one_line_error,
    assert_unchanged,
    cli,
    cut_mid_row,
    cut_to_rows,
    names_folder,
    snapshot,
    steps_key_duplicates,
    strict_json,
    wait_for,
)

#: Four runs of 20 steps: long enough for a second writer to arrive while the first one works.
SWEEP = [*QUICK_RUN, "--set", "duration=1", "--set", "seed=0,1,2,3"]
SWEEP_RUNS, SWEEP_STEPS = 4, 20


@pytest.fixture(scope="module", autouse=True)
def warm(tmp_path_factory):
    """One tiny run in this process first, so that forked writers start warm (RCPROP's compiled
    loop loaded), as a second command would be a second or two after the first."""
    _run([*TINY_RUN, "--out", tmp_path_factory.mktemp("warm") / "out"])


@pytest.fixture(autouse=True)
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(argv) -> None:
    res = cli(argv)
    assert res.code == 0, f"nmpcbench {' '.join(map(str, argv))} failed:\n{res.err[-3000:]}"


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


def _invocations(out: Path) -> int | None:
    meta = json.loads((out / "run.json").read_text())
    inv = meta.get("invocations") if isinstance(meta, dict) else None
    return len(inv) if isinstance(inv, list) else None


# -- 1. one writer per folder ---------------------------------------------------------------------
def test_two_runs_started_at_once_on_one_new_out(cwd):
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


def test_a_second_writer_is_refused_while_the_first_runs(cwd):
    """A --resume of a folder another nmpcbench is writing is refused, naming the folder; today both
    write, and steps.csv gets duplicate rows."""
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
    n = _invocations(out)
    assert n in (None, 1), f"run.json records {n} invocations; one command wrote this folder"


def test_a_lock_left_by_a_killed_writer_does_not_block_resume(cwd):
    """SIGKILL a run mid-way (it cannot release anything); --resume must then work (holds today,
    where nothing is locked at all)."""
    out = cwd / "out"
    a = Child([*SWEEP, "--out", out], cwd.parent / f"{cwd.name}-a.err")

    def one_run_done() -> bool:
        runs = out / "runs"
        return (out / "steps.csv").is_file() or (runs.is_dir() and any(runs.iterdir()))

    try:
        assert wait_for(lambda: one_run_done() or a.poll() is not None, 90)
    finally:
        a.kill()
    assert a.code is not None and a.code < 0, "the writer ended before it could be killed"
    res = cli([*SWEEP, "--out", out, "--resume"])
    assert res.code == 0, res.err[-3000:]
    _assert_whole_sweep(out)


# -- 2. --resume checks what it resumes ----------------------------------------------------------
def _resume_refused(out: Path, argv, *needles) -> None:
    before = snapshot(out)
    res = cli([*argv, "--out", out, "--resume"])
    assert_one_line_error(res, *needles)
    assert_unchanged(before, out, "the resumed folder")


OTHER_PLANS = {
    "another scenario": (["run", "eight_heading", *TINY], ("eight_heading", "scenario")),
    "another --set value": (["run", "eight", *QUICK, "--set", "duration=0.3"], "duration"),
    "another --set key": ([*TINY_RUN, "--set", "Np=8"], "Np"),
    "another solver option": ([*TINY_RUN, "--set", "rcprop.I_max=10"], "I_max"),
    "other solvers": (
        [
            "run",
            "eight",
            "--solver",
            "rprop",
            "--no-suboptimality",
            "--quiet",
            "--set",
            "duration=0.2",
        ],
        ("rprop", "solver"),
    ),
}


@pytest.mark.parametrize("argv,needle", list(OTHER_PLANS.values()), ids=list(OTHER_PLANS))
def test_resume_with_other_arguments_is_refused(argv, needle, cwd):
    out = cwd / "out"
    _run([*TINY_RUN, "--out", out])
    _resume_refused(out, argv, needle)


def _scenario_copy(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "eight.toml"
    shutil.copyfile(ROOT / "scenarios" / "eight.toml", f)
    return f


def _edit(f: Path, key: str, line: str) -> None:
    text, n = re.subn(rf"(?m)^{re.escape(key)}\s*=.*$", line, f.read_text())
    assert n == 1, f"no line {key} = ... in {f}"
    f.write_text(text)


def _write_reference(f: Path, scale: float) -> None:
    rows = ["t,x,y,theta,vx,vy,omega"]
    for i in range(11):
        t = 0.1 * i
        rows.append(f"{t:g},{scale * t:g},{0.5 * t:g},0,{scale:g},0.5,0")
    f.write_text("\n".join(rows) + "\n")


def test_resume_after_the_scenario_file_was_edited_is_refused(cwd):
    f = _scenario_copy(cwd / "mine")
    out = cwd / "out"
    _run(["run", f, *TINY, "--out", out])
    _edit(f, "Q", "Q  = [80.0, 75.0, 75.0, 5.0, 5.0, 5.0]")
    _resume_refused(out, ["run", f, *TINY], "Q")


def test_resume_with_another_file_of_the_same_name_is_refused(cwd):
    first = _scenario_copy(cwd / "a")
    other = _scenario_copy(cwd / "b")
    _edit(other, "Np", "Np = 10")
    out = cwd / "out"
    _run(["run", first, *TINY, "--out", out])
    _resume_refused(out, ["run", other, *TINY], ("Np", str(other)))


def test_resume_after_the_reference_file_changed_is_refused(cwd):
    d = cwd / "mine"
    d.mkdir()
    _write_reference(d / "ref.csv", 1.0)
    f = d / "track.toml"
    f.write_text('reference = "ref.csv"\nduration = 0.2\n')
    out = cwd / "out"
    _run(["run", f, *TINY, "--out", out])
    _write_reference(d / "ref.csv", 2.0)
    _resume_refused(out, ["run", f, *TINY], ("reference", "ref.csv"))


def test_resume_with_the_same_arguments_and_files_is_accepted(cwd):
    """The fingerprint must not refuse an honest resume (holds today)."""
    f = _scenario_copy(cwd / "mine")
    out = cwd / "out"
    _run(["run", f, *TINY, "--out", out])
    res = cli(["run", f, *TINY, "--out", out, "--resume"])
    assert res.code == 0, res.err[-3000:]
    assert steps_key_duplicates(out / "steps.csv") == 0


# -- 7. a corrupt folder given to --resume: one line, nothing written ----------------------------
def _run_files(out: Path, what: str) -> list[Path]:
    files = [p for p in (out / "runs").rglob("*") if p.is_file()]
    if what == "steps":
        found = [p for p in files if "steps" in p.name]
    else:
        found = [p for p in files if p.suffix == ".json"]
    assert found, f"no per-run {what} file under {out / 'runs'}: {[p.name for p in files]}"
    return found


def _run_json_a_list(out: Path) -> None:
    (out / "run.json").write_text("[]\n")


def _steps_missing(out: Path) -> None:
    for p in _run_files(out, "steps"):
        p.unlink()


def _json_lacking_keys(out: Path) -> None:
    for p in _run_files(out, "json"):
        p.write_text('{"scenario": "eight"}\n')


def _steps_garbage(out: Path) -> None:
    for p in _run_files(out, "steps"):
        p.write_text('garbage,\x00\n1,2,3\n"unterminated\n')


CORRUPT = {
    "run.json holds a list": _run_json_a_list,
    "a run's steps file missing": _steps_missing,
    "a run's json lacks keys": _json_lacking_keys,
    "garbage in a run's steps file": _steps_garbage,
    "a run's steps cut mid-row": lambda out: cut_mid_row(_run_files(out, "steps")[0]),
    "a run's steps short of its mark": lambda out: cut_to_rows(_run_files(out, "steps")[0]),
    "a run's iterations cut mid-row": lambda out: cut_mid_row(
        next((out / "runs").glob("*.iterations.csv"))
    ),
}


@pytest.mark.parametrize("corrupt", list(CORRUPT.values()), ids=list(CORRUPT))
def test_resume_of_a_corrupt_folder_is_one_line(corrupt, cwd):
    out = cwd / "out"
    _run([*TINY_RUN, "--out", out])
    corrupt(out)
    _resume_refused(out, TINY_RUN)


# -- 6. every JSON file the harness writes is strict JSON ----------------------------------------
@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A tiny run, a tiny measurement and a baseline made from it."""
    d = tmp_path_factory.mktemp("json")
    _run([*TINY_RUN, "--out", d / "run"])
    _run(
        [
            "measure",
            "eight",
            "--solver",
            "rcprop",
            "--repeats",
            "1",
            "--duration",
            "0.2",
            "--quiet",
            "--out",
            d / "measure",
        ]
    )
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
