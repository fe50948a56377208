"""``nmpcbench check`` tells a broken baseline from a regression (issue "Nothing lost, nothing
mixed", case 8): every unusable baseline is one line and exit 2 (a regression is exit 1), and a
baseline with no figures checks nothing, so it cannot pass."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from guarantees_helpers import TINY_RUN, assert_one_line_error, cli

KIND = "nmpcbench-baseline"
GOOD_FIGURE = {
    "scenario": "eight",
    "settings": "duration=0.2",
    "solver": "rcprop",
    "figure": "steps",
    "kind": "deterministic",
    "value": 4,
    "band": {"atol": 0.0, "rtol": 0.0},
}


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("check") / "out"
    res = cli([*TINY_RUN, "--out", out])
    assert res.code == 0, res.err
    return out


def _baseline(**figure_changes):
    fig = {**GOOD_FIGURE, **figure_changes}
    return {"kind": KIND, "version": 1, "figures": [{k: v for k, v in fig.items() if v is not ...}]}


UNUSABLE = {
    "a list": [],
    "a string": "baseline",
    "a number": 3,
    "figures is a string": {"kind": KIND, "version": 1, "figures": "abc"},
    "figures is a table": {"kind": KIND, "version": 1, "figures": {"a": 1}},
    "a figure is a string": {"kind": KIND, "version": 1, "figures": ["steps"]},
    "a figure lacks keys": {"kind": KIND, "version": 1, "figures": [{"scenario": "eight"}]},
    "a value that is no number": _baseline(value="abc"),
    "a band that is no table": _baseline(band=3),
    "a band of text": _baseline(band={"factor": "wide"}),
    "no band": _baseline(band=...),
}


@pytest.mark.parametrize("content", list(UNUSABLE.values()), ids=list(UNUSABLE))
def test_an_unusable_baseline_is_one_line_and_exit_2(content, results, tmp_path):
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps(content))
    res = cli(["check", results, "--baseline", f])
    assert_one_line_error(res, (str(f), "baseline"))


def test_a_baseline_with_no_figures_fails(results, tmp_path):
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps({"kind": KIND, "version": 1, "figures": []}))
    res = cli(["check", results, "--baseline", f])
    assert "Traceback" not in res.err, res.err
    assert res.code not in (0, None), f"an empty baseline passed: {res.out.strip()}"
    assert "all 0 figures" not in res.out


def test_a_usable_baseline_still_checks(results, tmp_path):
    """The control: one good figure, within its band (holds today)."""
    f = tmp_path / "baseline.json"
    f.write_text(json.dumps(_baseline()))
    res = cli(["check", results, "--baseline", f])
    assert res.code == 0 and "Traceback" not in res.err, res.out + res.err
