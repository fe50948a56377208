"""The performance profile of the work-precision section (Dolan and Moré, 2002): its text, its
tables (pooled over every replayed step, and by study) and its figure (drawn elsewhere)."""

from __future__ import annotations

import math

import pandas as pd

from benchmarks.report.figures import Figure
from benchmarks.report.fmt import fmt_pct, md_table
from benchmarks.report.names import display_name
from benchmarks.report.precision import STUDY_KEY, profile_curve


def profile_section(ratios: pd.DataFrame, threshold: float) -> tuple[list[str], Figure]:
    """The profile's heading, rule, tables and figure, from :func:`~benchmarks.report.precision.
    profile_ratios` at ``threshold``."""
    lines = ["### Performance profile (Dolan and Moré, 2002)", ""]
    lines += [
        (
            "Over every replayed step of every scenario, each solver at its default setup: "
            "for each τ ≥ 1, the fraction of steps on which the solver's time is at most τ "
            "times the best solver's on that step. A step counts as solved only where the "
            f"solver succeeded with suboptimality at most {threshold:.0e}; a step no solver "
            "solved counts against all."
        ),
        "",
    ]
    lines += _profile_table(ratios)
    lines += _profile_by_study(ratios)
    figure = Figure(
        "performance-profile",
        f"Performance profile over {len(ratios)} replayed steps, default setups: the "
        f"fraction of steps solved to suboptimality ≤ {threshold:.0e} within τ times the "
        "best solver's time on the step (log τ).",
        "performance_profile",
        (ratios,),
        {"threshold": threshold},
    )
    return lines, figure


def _profile_table(ratios: pd.DataFrame) -> list[str]:
    rows = []
    for solver in ratios.columns:
        r = ratios[solver].to_numpy(float)
        rho = profile_curve(r, [1.0, 2.0, 10.0, math.inf])
        rows.append([display_name(solver), *(fmt_pct(v) for v in rho)])
    return md_table(
        f"Performance profile, {len(ratios)} replayed steps: the fraction each solver solves "
        "within τ times the best solver's time",
        ["solver", "fastest (τ = 1)", "τ ≤ 2", "τ ≤ 10", "solved at all"],
        rows,
    )


def _profile_by_study(ratios: pd.DataFrame) -> list[str]:
    """Per study, each solver's share of its steps on which it was the fastest (τ = 1) and the
    share it solved at all: the pooled profile weighs a study by its number of steps, so a short
    study's result could hide behind a long one's. Empty for a single study."""
    studies = ratios.index.droplevel("step").unique()
    if len(studies) < 2:
        return []
    rows = []
    for key in studies:
        part = ratios.xs(key, level=STUDY_KEY, drop_level=True)
        cells = []
        for solver in ratios.columns:
            rho = profile_curve(part[solver].to_numpy(float), [1.0, math.inf])
            cells.append(f"{fmt_pct(rho[0])} / {fmt_pct(rho[1])}")
        rows.append([key[0] + (f" ({key[1]})" if key[1] else ""), len(part), *cells])
    return md_table(
        "Performance profile by study: the share of its steps on which each solver was the fastest "
        "solver that solved the step / the share it solved at all",
        ["study", "steps", *(display_name(s) for s in ratios.columns)],
        rows,
    )
