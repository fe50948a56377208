"""Replay of common states: every solver solves the same recorded sequence of problems.

In closed loop each solver visits its own states, so step k of two solvers is two different
problems. A scenario with ``replay = "ipopt"`` (any solver's name) instead replays the closed loop
of that solver (the *source*, at its default options) on the same scenario: at step k every solver
solves from the source's measured state k with the source's reference window k, warm-started from
the source's plan of step k-1 shifted by one stage (zeros at step 0), with the same timer as a
closed loop. Nothing is applied to a plant: the rows keep the source's states.

The recording is made once per scenario and source in a process, and so is the tight reference of
its steps (the best of a warm start from the source's answer and a cold start): every replayed
run of one problem is measured against the same reference costs.

Closed loop stays the measure of tracking; replay is the measure of speed against accuracy.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from benchmarks.store.schema import MEAS_COLUMNS, STATE_COLUMNS

if TYPE_CHECKING:
    from benchmarks.harness.optimum import Optima
    from scenarios import Scenario
    from solvers.problem.ocp import OCP


@dataclass(frozen=True)
class Recording:
    """The source's closed loop, step by step: what every replaying solver is given."""

    source: str
    states: np.ndarray  # (n, NX) the plant's true state at each step (kept in the rows)
    meas: np.ndarray  # (n, NX) the state the source solved from: every replay solves from it
    plans: np.ndarray  # (n, n_u) the plan the source applied (its answer, or its fallback)
    answers: np.ndarray  # (n, n_u) the source's returned inputs (NaN where it failed)

    @property
    def n_steps(self) -> int:
        return len(self.meas)

    def warm(self, ocp: OCP, j: int) -> np.ndarray | None:
        """The warm start of replayed step ``j``: the source's plan of step ``j - 1``, shifted."""
        return None if j == 0 else ocp.shift(self.plans[j - 1])


_RECORDINGS: dict[str, Recording] = {}
_OCPS: dict[Any, OCP] = {}
_REF_COSTS: dict[tuple[str, Any], np.ndarray] = {}


def _key(sc: Scenario) -> str:
    """What a recording depends on: the scenario with neither its solvers' options nor the
    reference check (the source runs at its defaults, and without the reference)."""
    d = sc.as_dict()
    for k in ("solvers", "suboptimality"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=str)


def recording(sc: Scenario) -> Recording:
    """The source closed loop of ``sc`` (``sc.replay`` names the source), recorded once."""
    from benchmarks.harness.closed_loop import run_closed_loop
    from solvers.problem.ocp import OCP

    key = _key(sc)
    if key in _RECORDINGS:
        return _RECORDINGS[key]
    src = dataclasses.replace(sc, replay="", solvers={}, suboptimality=False)
    spec = src.problem(sc.replay)
    if spec not in _OCPS:
        _OCPS[spec] = OCP(spec)
    out = run_closed_loop(src, sc.replay, "source", _OCPS[spec], None, call_cost_too=False)
    steps = out.steps
    if out.run_status.startswith("build failed") or steps.empty:
        raise RuntimeError(f"replay source {sc.replay}: {out.run_status}")
    answers = np.array(out.returned, dtype=float)
    ok = steps["success"].to_numpy(bool)
    plans = np.empty_like(answers)
    for j in range(len(answers)):  # what the source applied: its answer, else its shifted plan
        if ok[j]:
            plans[j] = answers[j]
        else:
            plans[j] = _OCPS[spec].shift(plans[j - 1]) if j else np.zeros(answers.shape[1])
    rec = Recording(
        sc.replay,
        steps[list(STATE_COLUMNS)].to_numpy(float),
        steps[list(MEAS_COLUMNS)].to_numpy(float),
        plans,
        answers,
    )
    _RECORDINGS[key] = rec
    return rec


def reference_costs(
    sc: Scenario, rec: Recording, ocp: OCP, windows: list, reference: Optima
) -> np.ndarray:
    """The tight reference cost of every replayed step of ``ocp``'s problem, solved once."""
    key = (_key(sc), ocp.spec)
    if key not in _REF_COSTS:
        candidates = [a if np.all(np.isfinite(a)) else None for a in rec.answers]
        _REF_COSTS[key] = reference.costs(rec.meas, windows, candidates)
    return _REF_COSTS[key]


def clear() -> None:
    """Forget every recording and reference (tests)."""
    _RECORDINGS.clear()
    _OCPS.clear()
    _REF_COSTS.clear()
