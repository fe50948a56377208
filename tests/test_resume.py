"""``--resume``: a killed sweep keeps every finished run, and --resume finishes the rest, redoing and
duplicating none; it resumes only the sweep the folder holds (the same arguments, scenario and
reference files, commit, machine and schema), and a corrupt folder is one line, nothing written.
"""

from __future__ import annotations

import json
import re
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest
from guarantees_helpers import (
    QUICK,
    ROOT,
    TINY,
    TINY_RUN,
    Child,
    assert_one_line_error,
    assert_unchanged,
    cli,
    cut_mid_row,
    cut_to_rows,
    snapshot,
    steps_key_duplicates,
)

from benchmarks.cli import main
from benchmarks.store import provenance
from benchmarks.store.schema import LOCK_FILE, SCHEMA_VERSION


@pytest.fixture(autouse=True)
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(argv) -> None:
    res = cli(argv)
    assert res.code == 0, f"nmpcbench {' '.join(map(str, argv))} failed:\n{res.err[-3000:]}"


# -- a killed sweep resumes ----------------------------------------------------------------------
#: 1 s of eight and eight_constrained (20 steps a run), RCPROP and IPOPT with their reference
#: solves: the kill comes as the first run is marked done, long before the last.
STEPS = 20
SWEEP = [
    "run",
    "eight",
    "eight_constrained",
    "--solver",
    "rcprop",
    "--solver",
    "ipopt",
    "--set",
    "duration=1",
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


# -- --resume checks what it resumes -------------------------------------------------------------
def _resume_refused(out: Path, argv, *needles) -> str:
    before = snapshot(out)
    res = cli([*argv, "--out", out, "--resume"])
    line = assert_one_line_error(res, *needles)
    assert_unchanged(before, out, "the resumed folder")
    return line


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """A finished run of RCPROP on eight, four steps (``TINY_RUN``)."""
    out = tmp_path_factory.mktemp("tiny") / "out"
    _run([*TINY_RUN, "--out", out])
    return out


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
def test_resume_with_other_arguments_is_refused(argv, needle, tiny, cwd):
    out = cwd / "out"
    shutil.copytree(tiny, out)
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
    """The fingerprint does not refuse an honest resume."""
    f = _scenario_copy(cwd / "mine")
    out = cwd / "out"
    _run(["run", f, *TINY, "--out", out])
    res = cli(["run", f, *TINY, "--out", out, "--resume"])
    assert res.code == 0, res.err[-3000:]
    assert steps_key_duplicates(out / "steps.csv") == 0


#: RCPROP and IPOPT on eight for 0.2 s, no reference solves.
TWO = [*TINY_RUN, "--solver", "ipopt"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished two-run sweep (RCPROP, IPOPT)."""
    out = tmp_path_factory.mktemp("finished") / "D"
    _run([*TWO, "--out", out])
    return out


@pytest.fixture
def unfinished(finished, cwd) -> Path:
    """A copy of the finished sweep whose IPOPT run is unfinished (its mark deleted)."""
    d = cwd / "D"
    shutil.copytree(finished, d)
    (mark,) = (d / "runs").glob("*ipopt*.json")
    mark.unlink()
    return d


@pytest.mark.parametrize(
    "field,patch,message",
    [
        ("git_commit", lambda: "0123abc", "git commit was "),
        ("cpu_model", lambda: "Another CPU", "CPU was "),
        ("packages", lambda: {"numpy": "0.1"}, "package casadi was "),
    ],
)
def test_resume_on_another_commit_or_machine_is_refused(
    unfinished, monkeypatch, field, patch, message
):
    monkeypatch.setattr(provenance, field, patch)
    line = _resume_refused(unfinished, TWO)
    assert message in line and "eight duration=0.2 rcprop" in line, line


def test_a_schema_1_folder_is_refused(unfinished):
    meta = json.loads((unfinished / "run.json").read_text())
    meta["schema_version"] = 1
    (unfinished / "run.json").write_text(json.dumps(meta))
    line = _resume_refused(unfinished, TWO)
    assert f"schema_version 1, this nmpcbench reads {SCHEMA_VERSION}; start a new folder" in line


# -- a corrupt folder given to --resume: one line naming the file, nothing written ----------------
def _rcprop(suffix: str):
    """The rcprop run's file ending in ``suffix``, in a folder."""
    return lambda d: next((d / "runs").glob(f"*rcprop*{suffix}"))


def _run_json(d: Path) -> Path:
    return d / "run.json"


def _with(**changes):
    """A corruption: the JSON file with ``changes`` to its top-level keys."""
    return lambda f: f.write_text(json.dumps({**json.loads(f.read_text()), **changes}))


#: (the file, how it is spoilt, what the line says of it)
CORRUPT = {
    "run.json holds a list": (_run_json, lambda f: f.write_text("[1, 2]"), "no schema_version"),
    "run.json is garbage": (_run_json, lambda f: f.write_text("{oops"), "unreadable"),
    "planned is no list": (_run_json, _with(planned=3), "malformed run.json"),
    "a mark lacks keys": (
        _rcprop(".json"),
        lambda f: f.write_text('{"scenario": "eight"}\n'),
        "malformed run mark (KeyError: 'settings')",
    ),
    "a mark holds a list": (
        _rcprop(".json"),
        lambda f: f.write_text("[]"),
        "malformed run mark (TypeError: not a JSON object)",
    ),
    "a mark's number is text": (
        _rcprop(".json"),
        _with(build_time_s="fast"),
        "malformed run mark (ValueError: not a number: 'fast')",
    ),
    "a run's steps file missing": (_rcprop(".steps.csv"), lambda f: f.unlink(), ": missing"),
    "a run's steps file lacks columns": (
        _rcprop(".steps.csv"),
        lambda f: f.write_text("garbage\n\x00\x01,,\n"),
        "not a results table",
    ),
    "garbage in a run's steps file": (
        _rcprop(".steps.csv"),
        lambda f: f.write_text('garbage,\x00\n1,2,3\n"unterminated\n'),
        "unreadable",
    ),
    "a run's steps file is binary": (
        _rcprop(".steps.csv"),
        lambda f: f.write_bytes(b"\xff\xfe\x00"),
        "unreadable",
    ),
    "a run's steps cut mid-row": (_rcprop(".steps.csv"), cut_mid_row, "its last row is cut"),
    "a run's steps short of its mark": (
        _rcprop(".steps.csv"),
        cut_to_rows,
        "2 rows, but its mark",
    ),
    "a run's iterations lack columns": (
        _rcprop(".iterations.csv"),
        lambda f: f.write_text("a,b\n1,2\n"),
        "not a results table",
    ),
    "a run's iterations cut mid-row": (
        _rcprop(".iterations.csv"),
        cut_mid_row,
        "its last row is cut",
    ),
}


@pytest.mark.parametrize("case", list(CORRUPT.values()), ids=list(CORRUPT))
def test_resume_of_a_corrupt_folder_is_one_line(case, tiny, cwd):
    where, corrupt, says = case
    out = cwd / "out"
    shutil.copytree(tiny, out)
    f = where(out)
    corrupt(f)
    line = _resume_refused(out, TINY_RUN)
    assert f"{f}: " in line and says in line, line


# last: the sweep it forks starts from a process whose earlier tests loaded the solvers' kernels
def test_kill_and_resume(cwd):
    """``nmpcbench run`` with spawned reference workers (``--jobs 2``), in a forked copy of this
    process (a real separate process, as the command is, without a fresh interpreter's imports),
    SIGKILLed after its first finished run: the workers solved that run's references (they do not
    rerun the command) and die with it; it cannot release anything (its lock file stays). --resume
    then finishes the sweep as a fresh run would have run it, redoing no finished run."""
    out = cwd / "swept"
    proc = Child([*SWEEP, "--jobs", "2", "--out", out], cwd.parent / f"{cwd.name}.err")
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
    assert (out / LOCK_FILE).is_file()  # left behind by the killed writer
    done_before = {p.name for p in (out / "runs").glob("*.json")}
    assert 1 <= len(done_before) < 4, "the kill came too late to test anything"
    for mark in done_before:  # every step of a finished run has its reference cost
        steps = pd.read_csv(out / "runs" / mark.replace(".json", ".steps.csv"))
        assert len(steps) == STEPS and steps["reference_cost"].notna().all()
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

    fresh = cwd / "fresh"  # compared on deterministic columns only: no reference needed
    assert main([*SWEEP, "--out", str(fresh), "--no-suboptimality"]) == 0
    a = steps[DETERMINISTIC].sort_values(["scenario", "solver", "step"]).reset_index(drop=True)
    b = (
        pd.read_csv(fresh / "steps.csv")[DETERMINISTIC]
        .sort_values(["scenario", "solver", "step"])
        .reset_index(drop=True)
    )
    pd.testing.assert_frame_equal(a, b)
