"""Which runs of a results folder form a seed study, and its table of runs.

A **seed study** is one scenario's settings that differ only in ``seed`` (``--set seed=0..31``,
perhaps crossed with other scenario keys: each value of those is its own study), with more than
one seed among them. A point that sets a solver's option or a study key of the work-precision
section (``replay``, ``suboptimality``) belongs to no seed study.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pandas as pd

from benchmarks.report.model import INTERVAL_COLUMNS, Run
from benchmarks.report.robust.stats import failed, scalar_rms
from benchmarks.store.keys import SweepPoint, option_owner
from benchmarks.store.schema import RUN_DONE

SEED = "seed"
#: Scenario keys of the work-precision section's twins, never a seed study's.
_STUDY_KEYS = ("replay", "suboptimality")


@dataclass(frozen=True)
class SeedStudy:
    """One scenario at one point (``base``: the settings label without ``seed``), over
    ``settings``: ``{seed: settings label}`` in sweep order."""

    scenario: str
    base: str
    settings: dict[int, str]

    @property
    def where(self) -> str:
        """The study as the report names it: ``robust_eight_delay`` or ``... (Np=20)``."""
        return self.scenario + ("" if self.base == "default" else f" ({self.base})")


def seed_of(run: Run, scenario: str, settings: str) -> int:
    """The seed of one settings: its sweep point's, else its scenario's."""
    point = run.point(settings)
    if SEED in point:
        return int(point[SEED])
    return int(run.params(scenario, settings).get(SEED, 0))


def base_label(run: Run, settings: str) -> str | None:
    """The label of ``settings`` without its seed; None for a point no seed study takes."""
    point = run.point(settings)
    if any(option_owner(k) is not None or k in _STUDY_KEYS for k in point):
        return None
    return SweepPoint({k: v for k, v in point.items() if k != SEED}).label


def seed_studies(run: Run) -> list[SeedStudy]:
    """Every seed study of ``run`` (settings with a finished run only), in sweep order."""
    out = []
    for scenario in run.scenarios:
        groups: dict[str, dict[int, str]] = {}
        for settings in run.ran_settings(scenario):
            base = base_label(run, settings)
            if base is not None:
                groups.setdefault(base, {}).setdefault(seed_of(run, scenario, settings), settings)
        out += [SeedStudy(scenario, b, s) for b, s in groups.items() if len(s) > 1]
    return out


def study_table(run: Run, study: SeedStudy) -> pd.DataFrame:
    """One row per finished run of ``study``: ``seed``, ``solver``, ``rms`` (the scalar RMS),
    ``failed``, ``run_status`` and each tracked state's ``rms_<s>``."""
    rows = []
    for seed, settings in study.settings.items():
        tracked = run.view(study.scenario, settings).tracked
        for solver in run.solvers:
            row = run.row(study.scenario, settings, solver)
            if row is None:
                continue
            rows.append(
                {
                    "seed": seed,
                    "solver": solver,
                    "rms": scalar_rms(row, tracked),
                    "failed": failed(row),
                    "run_status": str(row["run_status"]),
                    **{f"rms_{s}": float(row.get(f"rms_{s}", math.nan)) for s in tracked},
                }
            )
    columns = ["seed", "solver", "rms", "failed", "run_status"]
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=columns)


#: Summary columns a seed study's collapsed row adds up over its seeds instead of taking the median.
_SUMMED = ("steps", "failures", "converged_steps")


def median_row(run: Run, study: SeedStudy, solver: str) -> dict[str, Any] | None:
    """One summary row of ``solver`` over the seeds of ``study`` (the summary's one row of a seed
    study): each numeric column's median over the seeds' runs, the steps, failed and converged
    steps added up, ``run_status`` the first that is not ``done`` (else ``done``), and no 95%
    interval (the columns of ``INTERVAL_COLUMNS`` are NaN: a median over seeds is not one
    run's). None when no run of the solver finished."""
    rows = [r for s in study.settings.values() if (r := run.row(study.scenario, s, solver))]
    if not rows:
        return None
    frame = pd.DataFrame(rows)
    intervals = {c for pair in INTERVAL_COLUMNS.values() for c in pair}
    out: dict[str, Any] = dict(rows[0])
    for col in frame.columns:
        values = pd.to_numeric(frame[col], errors="coerce")
        if col in _SUMMED:
            out[col] = float(values.sum())
        elif col in intervals:
            out[col] = math.nan
        elif values.notna().any():
            out[col] = float(values.median())
    statuses = [str(r["run_status"]) for r in rows]
    out["run_status"] = next((s for s in statuses if s != RUN_DONE), RUN_DONE)
    return out
