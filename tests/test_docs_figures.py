"""Figures stated in the docs against the files they describe: a sentence that states a measured
figure must agree with its data, so rewriting the data without the sentence fails here."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timing_spread(figure: str) -> tuple[float, float]:
    baseline = json.loads((ROOT / "benchmarks" / "baseline.json").read_text())
    d = [
        f["spread"]["max_deviation_factor"]
        for f in baseline["figures"]
        if f["kind"] == "timing" and f["figure"] == figure
    ]
    return min(d), max(d)


def test_the_timing_check_doc_states_the_baselines_own_spread_and_bands() -> None:
    text = " ".join((ROOT / "docs" / "timing-check.md").read_text().split())
    m = re.search(
        r"`d` is (\d\.\d\d)-(\d\.\d\d) for the `ratio_median` figures and (\d\.\d\d)-(\d\.\d\d) "
        r"for `ratio_p95`",
        text,
    )
    assert m, "docs/timing-check.md no longer states the baseline's spread"
    for figure, (lo, hi) in (("ratio_median", m.groups()[:2]), ("ratio_p95", m.groups()[2:])):
        d_lo, d_hi = _timing_spread(figure)
        assert (f"{d_lo:.2f}", f"{d_hi:.2f}") == (lo, hi), figure
    baseline = json.loads((ROOT / "benchmarks" / "baseline.json").read_text())
    wide = [
        f for f in baseline["figures"] if f["kind"] == "timing" and f["band"]["factor"] > 2.0
    ]
    stated = re.findall(r"`x/ (\d\.\d\d)`", text)
    assert sorted(stated) == sorted(f"{f['band']['factor']:.2f}" for f in wide)
    for f in wide:
        assert f"`{f['solver']}` `{f['figure']}` on `{f['scenario']}`" in text
