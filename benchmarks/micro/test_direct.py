"""The direct-loop comparison: each solver's median step through the harness over a bare loop.

Informational: the ratios land in ``extra_info`` (and ``python -m benchmarks.micro.direct`` prints
them); no timing is asserted, only that every solve of both loops succeeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.micro import direct
from benchmarks.micro.points import SCENARIOS
from scenarios import load
from solvers.problem.ocp import OCP

PAIRS = [
    ("ipopt", "direct+readout"),
    ("active_set", "direct+readout"),
    *((s, v) for s in direct.COMPILED_SOLVERS for v in ("entry", "kernel")),
    ("rcprop", "cost_grad"),
]


@pytest.mark.parametrize(("solver", "versus"), PAIRS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_harness_over_direct(benchmark, scenario: str, solver: str, versus: str) -> None:
    sc = load(scenario).with_overrides({"duration": 3.0}, scenario)
    ocp = OCP(sc.problem())
    other = (
        (lambda: direct.cost_grad_loop(sc, ocp))
        if versus == "cost_grad"
        else (lambda: direct.direct_loop(sc, ocp, solver, readout=True, packed=versus == "kernel"))
    )
    h_med, o_med, ok = [], [], []

    def pair():
        h, o = direct.harness_loop(sc, ocp, solver), other()
        h_med.append(h.median)
        o_med.append(o.median)
        ok.append(h.ok and o.ok)

    benchmark.pedantic(pair, rounds=5, iterations=1, warmup_rounds=1)
    assert all(ok), "a solve failed in the harness or the direct loop"
    h_med, o_med = h_med[1:], o_med[1:]  # the warm-up round is not a measurement
    ratios = np.array(h_med) / np.array(o_med)
    aim = direct.AIM_RCPROP if versus == "cost_grad" else direct.AIM_PEER
    benchmark.extra_info.update(
        scenario=scenario,
        solver=solver,
        versus=versus,
        success=True,
        harness_median_us=round(float(np.median(h_med)) * 1e6, 2),
        other_median_us=round(float(np.median(o_med)) * 1e6, 2),
        ratio=round(float(np.median(ratios)), 3),
        aim=aim,
    )
