"""What the results store guarantees a results folder, through the command line.

One writer at a time (a lock a killed process does not leave behind); ``--resume`` finishes only
the sweep it started, with what it started with; strict JSON; a broken baseline is not a
regression; an ``--out`` that cannot be a folder, a corrupt folder or a full disk is one line on
stderr, exit 2, and nothing written.
"""

from __future__ import annotations

import errno
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks.cli import main
from benchmarks.store import ResultsFolder, RunRecord, provenance, write_json
from benchmarks.store import folder as folder_mod
from benchmarks.store.schema import LOCK_FILE, SCHEMA_VERSION

REPO = Path(__file__).resolve().parent.parent
QUICK = ["--set", "duration=0.5", "--no-suboptimality", "--quiet"]
TWO = ["--solver", "rcprop", "--solver", "ipopt"]


def _main(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:  # argparse's own errors
        return int(e.code)


def one_error(capsys) -> str:
    """The single line on stderr, checked to be nmpcbench's error line."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("nmpcbench: error: ") and "Traceback" not in err, err
    return err


def snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def strict_load(path: Path):
    def refuse(name):
        raise AssertionError(f"{path}: {name} is not strict JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("scenario") / "mine.toml"
    shutil.copy(REPO / "scenarios" / "eight.toml", f)
    return f


@pytest.fixture(scope="module")
def finished(tmp_path_factory, scenario_file) -> Path:
    """A finished two-run sweep of a scenario file (rcprop, ipopt; 10 steps each)."""
    out = tmp_path_factory.mktemp("finished") / "D"
    assert main(["run", str(scenario_file), *TWO, *QUICK, "--out", str(out)]) == 0
    return out


@pytest.fixture
def folder(finished, tmp_path) -> Path:
    """A copy of the finished sweep whose ipopt run is unfinished (its mark deleted)."""
    d = tmp_path / "D"
    shutil.copytree(finished, d)
    (marks := list((d / "runs").glob("*ipopt*.json")))[0].unlink()
    assert len(marks) == 1
    return d


@pytest.fixture
def mine(scenario_file, tmp_path) -> Path:
    f = tmp_path / "mine.toml"
    shutil.copy(scenario_file, f)
    return f


# -- 1. one writer at a time -----------------------------------------------------------------------
def test_only_the_lock_file_does_not_make_out_non_empty(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / LOCK_FILE).touch()
    assert _main(["run", "eight", "--solver", "rcprop", *QUICK, "--out", str(out)]) == 0
    res = ResultsFolder(out).read()  # readers ignore the lock
    assert res.problems == [] and len(res.records) == 1
    capsys.readouterr()
    empty = tmp_path / "e"
    empty.mkdir()
    (empty / "x.txt").write_text("mine")
    assert _main(["run", "eight", "--solver", "rcprop", *QUICK, "--out", str(empty)]) == 2
    assert "exists and is not empty" in one_error(capsys)
    assert sorted(p.name for p in empty.iterdir()) == ["x.txt"]  # not even a lock file


# -- 2. resume checks what it resumes --------------------------------------------------------------
@pytest.mark.parametrize(
    "field,patch,message",
    [
        ("git_commit", lambda: "0123abc", "git commit was "),
        ("cpu_model", lambda: "Another CPU", "CPU was "),
        ("packages", lambda: {"numpy": "0.1"}, "package casadi was "),
    ],
)
def test_resume_on_another_commit_or_machine_is_refused(
    folder, mine, monkeypatch, capsys, field, patch, message
):
    before = snapshot(folder)
    monkeypatch.setattr(provenance, field, patch)
    code = _main(["run", str(mine), *TWO, *QUICK, "--out", str(folder), "--resume"])
    err = one_error(capsys)
    assert code == 2 and message in err and "mine duration=0.5 rcprop" in err, err
    assert snapshot(folder) == before


# -- 3. strict JSON, schema 2 ----------------------------------------------------------------------
def test_every_json_file_is_strict_and_null_reads_as_nan(finished, tmp_path):
    for f in [finished / "run.json", *(finished / "runs").glob("*.json")]:
        strict_load(f)
    rec = next(r for r in ResultsFolder(finished).records() if r.key.solver == "ipopt")
    assert rec.summary["subopt_median"] is not None and math.isnan(rec.summary["subopt_median"])
    mark = strict_load(finished / "runs" / f"{rec.id}.json")
    assert mark["summary"]["subopt_median"] is None
    assert RunRecord.from_json({**mark, "build_time_s": None}, "x").build_time_s != 0
    f = tmp_path / "x.json"
    write_json(
        f,
        {
            "a": math.nan,
            "b": [np.float32(np.inf), -math.inf, np.int64(3)],
            "c": (1.5, np.nan),
            "d": np.array([1.0, np.nan]),
        },
    )
    assert strict_load(f) == {"a": None, "b": [None, None, 3], "c": [1.5, None], "d": [1.0, None]}


def test_a_schema_1_folder_is_refused(folder, mine, capsys):
    meta = json.loads((folder / "run.json").read_text())
    meta["schema_version"] = 1
    (folder / "run.json").write_text(json.dumps(meta))
    before = snapshot(folder)
    assert _main(["run", str(mine), *TWO, *QUICK, "--out", str(folder), "--resume"]) == 2
    expected = f"schema_version 1, this nmpcbench reads {SCHEMA_VERSION}; start a new folder"
    assert expected in one_error(capsys)
    assert snapshot(folder) == before


# -- 4. a broken baseline is not a regression ------------------------------------------------------
GOOD_FIGURE = {
    "scenario": "eight",
    "settings": "duration=6",
    "solver": "ipopt",
    "figure": "steps",
    "kind": "deterministic",
    "value": 120.0,
    "band": {"atol": 0.0, "rtol": 0.0},
}


def _baseline(**figure):
    return {"kind": "nmpcbench-baseline", "version": 1, "figures": [{**GOOD_FIGURE, **figure}]}


BROKEN_BASELINES = [
    ("list", [1, 2], "not an nmpcbench baseline"),
    ("string", "baseline", "not an nmpcbench baseline"),
    ("no-kind", {"figures": []}, "not an nmpcbench baseline"),
    ("no-figures", {"kind": "nmpcbench-baseline", "version": 1}, "figures is not a list"),
    (
        "figures-dict",
        {"kind": "nmpcbench-baseline", "version": 1, "figures": {}},
        "figures is not a list",
    ),
    (
        "empty",
        {"kind": "nmpcbench-baseline", "version": 1, "figures": []},
        "baseline has no figures",
    ),
    ("version", {**_baseline(), "version": 7}, "baseline version 7"),
    ("entry-not-table", {**_baseline(), "figures": ["steps"]}, "figures[0]: not a table"),
    ("missing-key", {**_baseline(), "figures": [{"scenario": "eight"}]}, "figures[0]: no settings"),
    ("value-text", _baseline(value="fast"), "value must be a number or null"),
    ("value-bool", _baseline(value=True), "value must be a number or null"),
    ("band-text", _baseline(band="x2"), "band must hold factor"),
    ("band-empty", _baseline(band={}), "band must hold factor"),
    ("band-negative", _baseline(band={"atol": -1}), "band atol must be a number >= 0"),
    ("band-factor", _baseline(band={"factor": 0.5}), "band factor must be >= 1"),
    ("unknown-figure", _baseline(figure="speed"), "unknown figure 'speed'"),
    (
        "duplicate",
        {**_baseline(), "figures": [GOOD_FIGURE, GOOD_FIGURE]},
        "a second entry for this figure",
    ),
]


@pytest.mark.parametrize(
    "data,message", [b[1:] for b in BROKEN_BASELINES], ids=[b[0] for b in BROKEN_BASELINES]
)
def test_a_broken_baseline_is_exit_2(finished, tmp_path, capsys, data, message):
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps(data))
    assert _main(["check", str(finished), "--baseline", str(f)]) == 2
    err = one_error(capsys)
    assert str(f) in err and message in err, err
    assert capsys.readouterr().out == ""


def test_the_committed_baseline_loads():
    from benchmarks.regress.baseline import BASELINE_PATH, load_baseline

    assert len(load_baseline(BASELINE_PATH)["figures"]) > 0


# -- 5. an --out that cannot be a folder, a full disk ----------------------------------------------
@pytest.mark.parametrize("out", ["afile", "/dev/null", "afile/sub", "/proc/self/foo"])
def test_an_out_that_cannot_be_a_folder(tmp_path, capsys, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("mine")
    code = _main(["run", "eight", "--solver", "rcprop", *QUICK, "--out", out])
    err = one_error(capsys)
    assert code == 2 and f"--out {out}" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
    assert (tmp_path / "afile").read_text() == "mine"


def test_a_full_disk_is_one_line_and_keeps_finished_runs(tmp_path, capsys, monkeypatch):
    real = folder_mod.write_text
    calls = []

    def full(path, text):
        if path.name.endswith(".steps.csv"):
            calls.append(path)
        if len(calls) > 1:  # the second run's first file
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, text)

    monkeypatch.setattr(folder_mod, "write_text", full)
    out = tmp_path / "full"
    code = _main(["run", "eight", *TWO, *QUICK, "--out", str(out)])
    err = one_error(capsys)
    assert code == 2 and "No space left on device" in err and str(out) in err, err
    assert [r.key.solver for r in ResultsFolder(out).records()] == ["rcprop"]
    monkeypatch.setattr(folder_mod, "write_text", real)
    assert _main(["run", "eight", *TWO, *QUICK, "--out", str(out), "--resume"]) == 0
    assert len(ResultsFolder(out).records()) == 2


# -- 6. corrupt folders on resume ------------------------------------------------------------------
def _rcprop(d: Path, suffix: str) -> Path:
    return next((d / "runs").glob(f"*rcprop*{suffix}"))


CORRUPTIONS = [
    ("run-json-list", lambda d: d / "run.json", lambda f: f.write_text("[1, 2]"), "run.json"),
    ("run-json-garbage", lambda d: d / "run.json", lambda f: f.write_text("{oops"), "unreadable"),
    (
        "planned-not-list",
        lambda d: d / "run.json",
        lambda f: f.write_text(json.dumps({**json.loads(f.read_text()), "planned": 3})),
        "malformed run.json",
    ),
    (
        "mark-lacks-keys",
        lambda d: _rcprop(d, ".json"),
        lambda f: f.write_text(json.dumps({"scenario": "mine"})),
        "malformed run mark",
    ),
    (
        "mark-list",
        lambda d: _rcprop(d, ".json"),
        lambda f: f.write_text("[]"),
        "malformed run mark",
    ),
    (
        "mark-bad-number",
        lambda d: _rcprop(d, ".json"),
        lambda f: f.write_text(json.dumps({**json.loads(f.read_text()), "build_time_s": "fast"})),
        "malformed run mark",
    ),
    ("steps-missing", lambda d: _rcprop(d, ".steps.csv"), lambda f: f.unlink(), "missing"),
    (
        "steps-garbage",
        lambda d: _rcprop(d, ".steps.csv"),
        lambda f: f.write_text("garbage\n\x00\x01,,\n"),
        ".steps.csv",
    ),
    (
        "steps-binary",
        lambda d: _rcprop(d, ".steps.csv"),
        lambda f: f.write_bytes(b"\xff\xfe\x00"),
        "unreadable",
    ),
    (
        "iterations-garbage",
        lambda d: _rcprop(d, ".iterations.csv"),
        lambda f: f.write_text("a,b\n1,2\n"),
        "not a results table",
    ),
]


# -- 7. the per-run write does not grow with the folder --------------------------------------------
def test_run_json_is_written_once_per_invocation_end(tmp_path, monkeypatch):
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
    out = tmp_path / "s"
    argv = [
        "run",
        "eight",
        *TWO,
        "--set",
        "duration=0.2",
        "--set",
        "Np=6,7",
        "--no-suboptimality",
        "--quiet",
        "--out",
        str(out),
    ]
    assert _main(argv) == 0
    assert [len(d) for d in metas] == [0, 4]  # at the start and at the end, never per run
    assert reads == []  # no mark is read back while the sweep runs
    # readers take done from the marks, whatever run.json says (a kill before its last write)
    meta = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**meta, "done": [], "complete": False}))
    res = ResultsFolder(out).read()
    assert res.meta.done == res.meta.planned and len(res.meta.done) == 4
    summary = pd.read_csv(out / "summary.csv")
    assert summary["ratio_mean"].notna().sum() == 4  # every ratio, rewritten at the end
