"""How the report prints how a run ended and what it broke, in every table and figure alike.

A run whose status is not ``done`` is a failed run (:data:`~benchmarks.store.schema.LOST_TRACK`: its
tracking error passed the scenario's bound ``lost_track``, and it stopped there): its tracking
figures are marked, its closed-loop table row says so instead of a share of failed steps, and it is
never drawn on an RMS panel nor taken as the best of a comparison (the verdict leaves it out). A
breach is printed per group of the model's limits, in the group's unit; where the run's problem has
no limits (``constraints = "none"``) it is "not imposed", whatever the model's limits are.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import pandas as pd

from benchmarks.report.fmt import NOT_IMPOSED, escaped, fmt_pct, fmt_sig, num
from benchmarks.report.model import Run
from benchmarks.store.schema import LOST_TRACK, MAX_VIOLATION_PREFIX, RUN_DONE

Row = Mapping[str, Any]
#: A table cell of a solver's summary row: ``(solver, row) -> text``.
Cell = Callable[[str, Row], str]
#: The closed-loop table's columns of :func:`closed_loop_cells`, and its cells of a row.
CLOSED_LOOP_HEADER = ["largest breaches", "failed"]
Ends = Callable[[Row], list[str]]


def tracking(fn: Cell) -> Cell:
    """A tracking figure's cell, marked where its run lost the track (a failed run: its figures
    are over the steps before it stopped)."""
    return lambda s, r: fn(s, r) + (" (lost track)" if r["run_status"] == LOST_TRACK else "")


def outcome(run: Run, scenario: str, settings: str) -> Cell:
    """How a run ended: ``done``, the step where it lost the track, or why it failed."""
    step_s = float(run.params(scenario, settings)["T"])

    def cell(s: str, r: Row) -> str:
        status = str(r["run_status"])
        if status == LOST_TRACK:
            n = int(r["steps"])
            return f"failed: lost the track at step {n - 1} (t = {(n - 1) * step_s:g} s)"
        return status if status == RUN_DONE else f"failed: {escaped(status)}"

    return cell


def any_failed(run: Run, scenario: str, settings: str) -> bool:
    """Whether a finished run of ``scenario`` at ``settings`` failed (its status not ``done``)."""
    rows = [run.row(scenario, settings, s) for s in run.solvers]
    return any(r is not None and r["run_status"] != RUN_DONE for r in rows)


def breach(run: Run, scenario: str, settings: str, group: str) -> Cell:
    """The largest breach of the limits of ``group`` by a solver's run, in the group's unit, or
    "not imposed" where the problem that solver solved had no limits."""

    def cell(s: str, r: Row) -> str:
        if run.formulation(scenario, settings, s) == "none":
            return NOT_IMPOSED
        return fmt_sig(r.get(MAX_VIOLATION_PREFIX + group), 2)

    return cell


def broken_limits(limits: Mapping[str, str], r: Row) -> str:
    """The groups of ``limits`` (group -> unit) a run's summary row ``r`` broke, each by its
    largest breach in its unit: ``atmax 8.6 m/s²``; empty where it broke none."""
    broken = []
    for g, unit in limits.items():
        v = num(r.get(MAX_VIOLATION_PREFIX + g))
        if v is not None and v > 0:
            broken.append(f"{g} {fmt_sig(v, 2)} {unit}")
    return ", ".join(broken)


def closed_loop_cells(run: Run, scenario: str) -> Ends:
    """The :data:`CLOSED_LOOP_HEADER` cells of a row of a closed-loop table of ``scenario``
    (:func:`~benchmarks.report.precision.closed_loop_points`): the groups of limits its run broke,
    each by its largest breach in its unit (``atmax 8.6 m/s²``; ``0``: none; "not imposed" where
    the scenario has no limits), and its share of failed steps, or that its run failed."""
    main = run.main_settings(scenario)
    imposed = main is None or run.params(scenario, main)["constraints"] != "none"
    limits = run.view(scenario).limits

    def cells(r: Row) -> list[str]:
        breaches = (broken_limits(limits, r) or "0") if imposed else NOT_IMPOSED
        status = r["run_status"]
        if status == RUN_DONE:
            return [breaches, fmt_pct(r["failure_rate"])]
        failed = "run lost the track" if status == LOST_TRACK else f"run failed ({escaped(status)})"
        return [breaches, failed]

    return cells


def drawn(cl: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """The setups of a closed-loop table an RMS panel draws (those whose run is ``done``: a failed
    run never wins it) and the caption's sentence on those left out (empty: none)."""
    done = cl[cl["run_status"] == RUN_DONE]
    n = len(cl) - len(done)
    if not n:
        return done, ""
    setups = "1 setup" if n == 1 else f"{n} setups"
    return done, f" {setups} whose run failed (lost the track) not drawn: the table lists them."
