"""Section 1 of the report: one screen that says what was measured, before any claim is judged.

Per scenario (and per value of a swept scenario key) and solver: the median time per step and the
ratio to RCPROP, each with its 95% interval; suboptimality (median, p95, max over the successful
steps); the converged share and the failed steps; the largest limit breach; the tracking errors.
Above the table, where the run was made and what a reader must know before trusting a figure
(missing runs, failed steps, a noisy machine: :func:`~benchmarks.report.header.completeness` and
:func:`~benchmarks.report.header.measurement` say it in full in the run section).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from benchmarks.report.fmt import (
    DASH,
    NOT_IMPOSED,
    fmt_fraction,
    fmt_ms_ci,
    fmt_pct,
    fmt_ratio_ci,
    fmt_rms,
    fmt_sig,
    md_table,
)
from benchmarks.report.header import completeness_problems, noise_warnings
from benchmarks.report.model import Run
from benchmarks.report.names import display_name
from benchmarks.report.outcomes import broken_limits
from benchmarks.report.robust.seeds import median_row, seed_studies
from benchmarks.store.keys import option_owner
from benchmarks.store.schema import LOST_TRACK, RUN_DONE

TITLE = "## 1. Summary"
#: Scenario keys whose sweep points are not a scenario's own settings in the summary: a study's
#: replayed and reference-free twins (their tables are the work-precision section's).
_STUDY_KEYS = ("replay", "suboptimality")
#: The note's sentence on a seed study's row (:func:`~benchmarks.report.robust.seeds.median_row`).
SEED_NOTE = (
    ' A row "median over N seeds" is a seed study (its distributions are in the robustness '
    "section): each figure the median over its seeds' runs, the p95 over all their steps, the "
    "failed steps added up, no interval."
)


def summary_settings(run: Run, scenario: str) -> list[str]:
    """The settings of ``scenario`` the summary shows: its main settings, and every point of a
    sweep of scenario keys (``Np=20``); not a solver option's rung nor a study's replayed twin."""
    main = run.main_settings(scenario)
    out = [] if main is None else [main]
    for settings in run.ran_settings(scenario):
        point = run.point(settings)
        own = all(option_owner(k) is None and k not in _STUDY_KEYS for k in point)
        if own and settings not in out:
            out.append(settings)
    return out


def _subopt_p95(run: Run, scenario: str, settings: list[str], solver: str) -> float:
    """The p95 suboptimality over the successful closed-loop steps that have one of the runs of
    ``solver`` at ``settings``."""
    d = run.steps
    sel = (d["scenario"] == scenario) & d["settings"].isin(settings) & (d["solver"] == solver)
    sel &= d["success"].astype(bool)
    if "mode" in d:
        sel &= d["mode"] != "replay"
    v = d.loc[sel, "suboptimality"].to_numpy(float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, 95)) if len(v) else math.nan


def _breach(run: Run, scenario: str, settings: str, solver: str, row: dict[str, Any]) -> str:
    """The groups of limits the run broke, each by its largest breach in its unit (``0``: none);
    "not imposed" where the problem the solver solved had no limits."""
    if run.formulation(scenario, settings, solver) == "none":
        return NOT_IMPOSED
    limits = run.view(scenario, settings).limits
    if not limits:  # a mark that records no groups: the largest breach of any limit
        return fmt_sig(row["max_violation"], 2)
    return broken_limits(limits, row) or "0"


def _tracking(run: Run, scenario: str, settings: str, row: dict[str, Any]) -> str:
    view = run.view(scenario, settings)
    parts = []
    for c in view.tracked:
        unit = view.units.get(c)
        value = fmt_rms(row.get(f"rms_{c}"))
        parts.append(f"{view.symbol(c)} {value}" + (f" {unit}" if unit else ""))
    lost = " (lost track)" if row["run_status"] == LOST_TRACK else ""
    return (", ".join(parts) or DASH) + lost


def _failed(row: dict[str, Any]) -> str:
    """The failed steps, and a run that did not end ``done`` (a failed run)."""
    failed = int(row["failures"])
    steps = f"{failed} of {int(row['steps'])}" if failed else "0"
    status = str(row["run_status"])
    if status == RUN_DONE:
        return steps
    return f"{steps}; run {'lost the track' if status == LOST_TRACK else 'failed'}"


def _share(count: Any, steps: Any) -> str:
    return fmt_pct(float(count) / float(steps)) if steps else DASH


def _no_interval(*_: Any) -> None:
    return None


def summary_rows(run: Run) -> list[list[str]]:
    """One row per (scenario, settings, solver) of :func:`summary_settings`."""
    rows = []
    # a seed study is one row per solver, at its first settings: the medians over its seeds
    studies = {(st.scenario, next(iter(st.settings.values()))): st for st in seed_studies(run)}
    seeded = {(st.scenario, s) for st in studies.values() for s in st.settings.values()}
    for scenario in run.scenarios:
        for settings in summary_settings(run, scenario):
            study = studies.get((scenario, settings))
            if study is None and (scenario, settings) in seeded:
                continue  # a later seed of a study, in its first settings' row
            where = scenario + ("" if settings == "default" else f" ({settings})")
            runs = [settings] if study is None else list(study.settings.values())
            if study is not None:
                where = f"{study.where}, median over {len(runs)} seeds"
            for solver in run.solvers:
                row = run.row(scenario, settings, solver)
                if study is not None:
                    row = median_row(run, study, solver)
                if row is None:
                    continue
                iv = run.interval if study is None else _no_interval
                subopt = " / ".join(
                    fmt_fraction(v)
                    for v in (
                        row["subopt_median"],
                        _subopt_p95(run, scenario, runs, solver),
                        row["subopt_max"],
                    )
                )
                rows.append(
                    [
                        where,
                        display_name(solver),
                        fmt_ms_ci(
                            row["time_median_s"], iv(scenario, settings, solver, "time_median_s")
                        ),
                        fmt_ratio_ci(
                            row["ratio_median"], iv(scenario, settings, solver, "ratio_median")
                        ),
                        subopt,
                        _share(row["converged_steps"], row["steps"]),
                        _failed(row),
                        _breach(run, scenario, settings, solver, row),
                        _tracking(run, scenario, settings, row),
                    ]
                )
    return rows


def section_summary(run: Run) -> list[str]:
    """The summary: where and when, what to know first, and the table of every solver's figures."""
    meta = run.meta
    machine = meta.machine
    commit = (meta.git_commit or "")[:10] or "not recorded"
    n_runs = len(run.results.records)
    lines = [
        TITLE,
        "",
        (
            f"{n_runs} runs of {len(run.scenarios)} scenarios and {len(run.solvers)} solvers, "
            f"measured on {machine['cpu']} ({machine['cores']} cores) at commit {commit}, "
            f"{meta.started[:10] if meta.started else 'date not recorded'}; the run's provenance "
            "and measurement are in its last section, the timing rules in the repository's "
            "`docs/timing.md`."
        ),
        "",
    ]
    problems = completeness_problems(run) + noise_warnings(run)
    if problems:
        lines += ["**Before trusting a figure.**", ""]
        lines += [f"- {p}" for p in problems] + [""]
    lines += md_table(
        "Every solver at a glance: median time per step and its ratio to RCPROP's in the same "
        "scenario, with 95% intervals; suboptimality (J - J_ref) / J_ref against the tight "
        "reference; the largest breach of each group of limits it broke, in the group's unit; "
        "the RMS tracking errors (eq. 22).",
        [
            "scenario",
            "solver",
            "median (ms)",
            "ratio to RCPROP",
            "suboptimality median / p95 / max",
            "converged",
            "failed",
            "largest breach",
            "RMS error",
        ],
        summary_rows(run),
        note=run.interval_note + (SEED_NOTE if seed_studies(run) else ""),
    )
    return lines
