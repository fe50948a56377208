"""The sweep point: a run's overrides kept as data, its ``settings`` label made from them for display
and never read back.

A text value holding the label's own syntax (``;``, ``=``, quotes, commas, brackets, a backslash,
unicode) goes through run, resume and report; any text at all round-trips exactly through a run's
mark and run.json, and the base settings of a run are its point's.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
import unicodedata
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmarks.cli import main
from benchmarks.harness.plan import parse_set, plan
from benchmarks.store import ResultsFolder, RunKey, RunMeta, SweepPoint, schema
from solvers.checks import CONTROL_CATEGORIES
from solvers.errors import ConfigError

#: The issue's reproduction: a description swept over two values, one holding a ``;``.
REPRO = [
    "run",
    "eight",
    "--solver",
    "rcprop",
    "--solver",
    "ipopt",
    "--set",
    "duration=0.5",
    "--set",
    'description="a;b","c"',
    "--no-suboptimality",
    "--quiet",
]
A_B = 'duration=0.5;description="a;b"'
C = "duration=0.5;description=c"


def _cli(argv: list[str | Path]) -> tuple[int, str, str]:
    """``nmpcbench ARGV`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _marks(out: Path) -> dict[tuple[str, str], dict]:
    """Every mark of a results folder by (settings, solver)."""
    marks = [json.loads(f.read_text(encoding="utf-8")) for f in (out / "runs").glob("*.json")]
    return {(m["settings"], m["solver"]): m for m in marks}


def _toml(text: str) -> str:
    """``text`` as a TOML basic string (the value of a ``--set``)."""
    special = {'"': '\\"', "\\": "\\\\"}
    body = "".join(
        special.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c) for c in text
    )
    return f'"{body}"'


def test_the_reproduction_runs_resumes_and_reports_the_description(tmp_path, monkeypatch) -> None:
    out = tmp_path / "out"
    code, _, err = _cli([*REPRO, "--out", out])
    assert code == 0, err
    marks = _marks(out)
    points = {
        A_B: {"duration": 0.5, "description": "a;b"},
        C: {"duration": 0.5, "description": "c"},
    }
    assert {k: m["point"] for k, m in marks.items()} == {
        (s, solver): p for s, p in points.items() for solver in ("rcprop", "ipopt")
    }
    assert [list(m) for m in marks.values()] == [schema.RUN_MARK_KEYS] * 4
    meta = json.loads((out / "run.json").read_text(encoding="utf-8"))
    assert meta["schema_version"] == schema.SCHEMA_VERSION == 7
    assert meta["points"] == points
    summary = pd.read_csv(out / "summary.csv", dtype=str)
    assert list(summary["settings"]) == [A_B, A_B, C, C]
    assert (summary.loc[summary["solver"] == "rcprop", "ratio_median"].astype(float) == 1).all()

    runs = {f.name: f.read_bytes() for f in (out / "runs").iterdir()}
    code, _, err = _cli([*REPRO, "--out", out, "--resume"])
    assert code == 0, err
    assert f"resuming {out}: 4 of 4 runs already done" in err
    assert {f.name: f.read_bytes() for f in (out / "runs").iterdir()} == runs

    code, md, err = _cli(["report", out, "--print-markdown"])
    assert code == 0, err
    lines = md.splitlines()
    i = lines.index("**Setups of eight: each sweep point once, and how it ran.**")
    assert lines[i + 2 : i + 6] == [
        "| setup | duration | description | ran |",
        "| --- | --- | --- | --- |",
        f"| {A_B} | 0.5 | a;b | closed loop |",
        f"| {C} | 0.5 | c | closed loop |",
    ]
    # the sweep figure: the description on its axis as the labels spell it, drawn
    from benchmarks.report import canvas
    from benchmarks.report.draw import draw_figures
    from benchmarks.report.figures import sweep_figures, swept_parameters
    from benchmarks.report.model import Run, load_paper

    run = Run(ResultsFolder(out).read(), load_paper())
    assert swept_parameters(run, "eight") == {"description": {A_B: '"a;b"', C: "c"}}
    (figure,) = sweep_figures(run, "eight")
    assert f"![Figure 8]({figure.rel})" in lines
    monkeypatch.setattr(canvas, "DPI", 40)  # the same drawing, fewer pixels
    draw_figures([figure], tmp_path, workers=1)
    assert (tmp_path / figure.rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_refuses_a_folder_whose_points_are_not_the_plans(tmp_path) -> None:
    """The label matches, the point it was made from does not: in run.json, then in a mark."""
    out = tmp_path / "out"
    argv = ["run", "eight", "--solver", "rcprop", "--set", "duration=0.2", "--set", "description=c"]
    argv += ["--no-suboptimality", "--quiet"]
    assert _cli([*argv, "--out", out])[0] == 0
    label = "duration=0.2;description=c"
    meta_file = out / "run.json"
    meta = json.loads(meta_file.read_text(encoding="utf-8"))
    good = meta_file.read_text(encoding="utf-8")
    meta["points"][label]["description"] = "d"
    meta_file.write_text(json.dumps(meta), encoding="utf-8")
    code, _, err = _cli([*argv, "--out", out, "--resume"])
    assert code == 2 and len(err.splitlines()) == 1
    assert err == (
        f"nmpcbench: error: --resume with another plan: settings {label} are the point "
        '{"duration": 0.2, "description": "c"} here and the point {"duration": 0.2, '
        f'"description": "d"}} in {out}\'s run.json\n'
    )
    meta_file.write_text(good, encoding="utf-8")
    (mark,) = (out / "runs").glob("*.json")
    data = json.loads(mark.read_text(encoding="utf-8"))
    data["point"] = {"description": "c", "duration": 0.2}  # another order: another point
    mark.write_text(json.dumps(data), encoding="utf-8")
    code, _, err = _cli([*argv, "--out", out, "--resume"])
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"nmpcbench: error: {mark}: eight {label} rcprop ran at the point ")


#: A description holding every character of the label's syntax, quotes, a backslash and unicode.
NASTY = " x;y=1,\"q\" 'r' [a] {b} \\ ü😀"


def test_a_text_value_with_the_labels_syntax_round_trips(tmp_path) -> None:
    out = tmp_path / "out"
    argv = ["run", "eight", "--solver", "rcprop", "--set", "duration=0.2"]
    argv += ["--set", f"description={_toml(NASTY)},plain", "--no-suboptimality", "--quiet"]
    assert _cli([*argv, "--out", out])[0] == 0
    nasty = SweepPoint({"duration": 0.2, "description": NASTY})
    assert nasty.label == (
        'duration=0.2;description=" x;y=1,\\"q\\" \'r\' [a] {b} \\\\ \\u00fc\\ud83d\\ude00"'
    )
    marks = _marks(out)
    assert marks[(nasty.label, "rcprop")]["point"] == {"duration": 0.2, "description": NASTY}
    assert set(marks) == {(nasty.label, "rcprop"), ("duration=0.2;description=plain", "rcprop")}
    runs = {f.name: f.read_bytes() for f in (out / "runs").iterdir()}
    code, _, err = _cli([*argv, "--out", out, "--resume"])
    assert code == 0 and f"resuming {out}: 2 of 2 runs already done" in err
    assert {f.name: f.read_bytes() for f in (out / "runs").iterdir()} == runs
    code, md, err = _cli(["report", out, "--print-markdown"])
    assert code == 0, err
    lines = md.splitlines()
    i = lines.index("**Setups of eight: each sweep point once, and how it ran.**")
    assert lines[i + 4 : i + 6] == [
        f"| {nasty.label} | 0.2 | {NASTY} | closed loop |",
        "| duration=0.2;description=plain | 0.2 | plain | closed loop |",
    ]


def test_a_set_value_may_hold_an_escaped_quote_and_commas() -> None:
    assert parse_set('description="a\\"b,c","d"') == [{"description": 'a"b,c'}, {"description": "d"}]
    assert parse_set("description='a,\\',b") == [{"description": "a,\\"}, {"description": "b"}]


def _steps(key: RunKey, seconds: float) -> pd.DataFrame:
    """One step of a run: every column zero but its time (no own clock), the step a success."""
    d = pd.DataFrame({c: [0.0] for c in schema.STEP_COLUMNS})
    d["scenario"], d["settings"], d["solver"] = key
    d["solve_time_s"], d["solver_time_s"] = seconds, math.nan
    d["success"], d["converged"], d["status"], d["mode"] = True, True, "converged", "closed_loop"
    return d


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text())
def test_any_text_round_trips_through_the_plan_a_mark_and_run_json(text: str) -> None:
    sets = [f"description={_toml(text)}", "rcprop.I_max=10"]
    if any(unicodedata.category(c) in CONTROL_CATEGORIES for c in text):
        # the scenario layer refuses it (a title or description goes into one-line messages);
        # the store still keeps such a value exactly, as a solver's native options may hold one
        with pytest.raises(ConfigError, match="description must hold no control character"):
            plan(["eight"], ["rcprop", "ipopt"], sets)
        own = SweepPoint({"description": text})
        rung = SweepPoint({"description": text, "rcprop.I_max": 10})
        planned = [(own, "rcprop"), (rung, "rcprop"), (own, "ipopt")]
    else:
        runs = plan(["eight"], ["rcprop", "ipopt"], sets)
        planned = [(r.point, r.solver) for r in runs]
        assert [(dict(p), s) for p, s in planned] == [
            ({"description": text}, "rcprop"),
            ({"description": text, "rcprop.I_max": 10}, "rcprop"),
            ({"description": text}, "ipopt"),
        ]
    base = SweepPoint({"description": text}).label
    assert [p.base().label for p, _ in planned] == [base] * 3
    times = [1e-3, 2e-3, 4e-3]
    keys = [RunKey("eight", p.label, s) for p, s in planned]
    with tempfile.TemporaryDirectory() as d:
        folder = ResultsFolder(d)
        points = {p.label: p for p, _ in planned}
        folder.write_meta(RunMeta(command=None, started="now", planned=keys, points=points))
        for i, ((p, _), key, t) in enumerate(zip(planned, keys, times, strict=True)):
            steps = _steps(key, t)
            iters = pd.DataFrame(columns=schema.ITERATION_COLUMNS)
            folder.write_run(key, i, steps, iters, point=p, run_status="done", build_time_s=0)
        res = ResultsFolder(d).read()
    assert [r.point for r in res.records] == [p for p, _ in planned]
    assert [r.key.settings for r in res.records] == [p.label for p, _ in planned]
    assert all(res.points[p.label] == p and res.meta.points[p.label] == p for p, _ in planned)
    assert [r.point["description"] for r in res.records] == [text] * 3
    assert [r.point.base().label for r in res.records] == [base] * 3
    # the ratios are over the base run the points name: the option's run 2x, IPOPT 4x
    assert list(res.summary["ratio_median"]) == [1.0, 2.0, 4.0]


def test_a_point_keeps_every_toml_type_and_its_label() -> None:
    point = SweepPoint(
        {"Np": 20, "T": 0.05, "ipopt.jit": True, "noise_std": [0.1, 0, 2], "ipopt.native": {"a": 1}}
    )
    assert point.label == (
        "Np=20;T=0.05;ipopt.jit=true;noise_std=[0.1,0,2];ipopt.native={'a': 1}"
    )
    assert point.base() == SweepPoint({"Np": 20, "T": 0.05, "noise_std": [0.1, 0, 2]})
    back = SweepPoint.from_json(json.loads(json.dumps(point.to_json())))
    assert back == point and back.label == point.label
    assert SweepPoint({"a": 1, "b": 2}) != SweepPoint({"b": 2, "a": 1})
    assert SweepPoint().label == "default" and SweepPoint({"rcprop.I_max": 5}).base().label == (
        "default"
    )
    assert SweepPoint({"x.tol": math.inf}).to_json() == {"x.tol": None}  # strict JSON, as elsewhere
