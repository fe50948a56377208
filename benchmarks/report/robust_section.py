"""The report's robustness section: per seed study (one scenario over many seeds), per solver the
RMS distribution, its mean with a bootstrap interval, the failure rate, and the paired tests.

:func:`section_robust` returns the Markdown and the :class:`~benchmarks.report.figures.Figure`
list; both are empty when no scenario ran over more than one seed
(:func:`~benchmarks.report.robust.seeds.seed_studies`), so another run's report is unchanged. The
numbers and their rules come from :mod:`benchmarks.report.robust.stats`; the drawer is in
:mod:`benchmarks.report.robust_plots`.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from benchmarks.report.figures import Figure, figure_name
from benchmarks.report.fmt import DASH, bullets, fmt_pct, fmt_rms, fmt_sig, fmt_value, md_table
from benchmarks.report.model import Run
from benchmarks.report.names import display_name
from benchmarks.report.robust.seeds import SeedStudy, seed_studies, study_table
from benchmarks.report.robust.stats import (
    ALPHA,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    IDENTICAL,
    NO_DIFFERENCE,
    UNTESTED,
    PairTest,
    pair_tests,
    solver_stats,
)

TITLE = "## Robustness over seeds"


def _rules(run: Run) -> list[str]:
    return [
        (
            "A run's RMS error is, for the robot, its RMS position error sqrt(Mx² + My²) (the "
            "RMS distance to the reference, eq. 22), and for any other model the RMS error of its "
            "first tracked state; the per-state medians are in the tables."
        ),
        (
            "A run failed when it had a failed step or did not end `done` (it lost the track, or "
            "stopped on an error); the failure rate is over the runs that finished. Failed runs "
            "count in every statistic of the RMS (crosses in the figures)."
        ),
        (
            "The mean RMS has a 95% bootstrap interval (BCa, scipy.stats.bootstrap, "
            f"{BOOTSTRAP_RESAMPLES} resamples, generator seeded with {BOOTSTRAP_SEED})."
        ),
        (
            "Each pair of solvers is compared over the seeds both ran by the two-sided Wilcoxon "
            "signed-rank test (scipy.stats.wilcoxon); the p-values of a scenario's pairs are "
            f"adjusted together by Holm's method, and a pair differs where that is below {ALPHA}. "
            'Two solvers with equal RMS on every seed are "identical", without a test. The '
            "difference is the first solver's RMS minus the second's."
        ),
        _timing_rule(run),
    ]


def _timing_rule(run: Run) -> str:
    rounds = set(pd.to_numeric(run.summary.get("rounds", pd.Series(dtype=float)), "coerce"))
    if rounds != {1}:
        return "This section measures tracking, not time (the times are the summary's)."
    return (
        "This section measures tracking, not time: every step was timed once (one solve a step, "
        "`--rounds 1`), so the times of these runs are not to be compared between solvers or "
        "with a timing study."
    )


def _plant(run: Run, study: SeedStudy) -> str:
    """What makes the study's plant differ from the controller's model, as its scenario says."""
    params = run.params(study.scenario, next(iter(study.settings.values())))
    keys = params.get("plant_off_nominal_keys") or []
    shown = "; ".join(
        (_plant_table(params[k]) if k == "plant" else f"`{k}` = {fmt_value(params[k])}")
        for k in keys
        if k in params
    )
    return f"The plant: {shown}." if shown else "The plant is the controller's model."


def _plant_table(table: dict[str, Any]) -> str:
    """A ``[plant]`` table as a sentence: ``M uniform [0.7, 1.3] x nominal, l = 0.75``."""
    parts = []
    for name, spec in table.items():
        if not isinstance(spec, dict):
            parts.append(f"{name} = {fmt_value(spec)}")
            continue
        rel = " × nominal" if spec.get("relative") else ""
        kind = next((k for k in spec if k != "relative"), "value")
        parts.append(f"{name} {kind} {fmt_value(spec.get(kind))}{rel}")
    return "`[plant]` " + ", ".join(parts)


def _seeds(study: SeedStudy) -> str:
    seeds = sorted(study.settings)
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}..{seeds[-1]}"
    return "seeds " + ", ".join(str(s) for s in seeds)


def fmt_p(p: float) -> str:
    """A p-value: two significant figures, ``< 1e-4`` below that."""
    return DASH if math.isnan(p) else ("< 1e-4" if p < 1e-4 else fmt_sig(p, 2))


def verdict(t: PairTest) -> str:
    """The sentence of one pair: "RCPROP (...) tracks worse than IPOPT (IP) (p = 0.003)", "no
    difference detected (p = 0.4)", "identical" or "untested"."""
    if t.outcome == IDENTICAL:
        return "identical (the same RMS on every seed)"
    if t.outcome == UNTESTED:
        return "untested (no seed both ran)"
    if t.outcome == NO_DIFFERENCE:
        return f"{NO_DIFFERENCE} (p = {fmt_p(t.p_holm)})"
    a, b = display_name(t.first), display_name(t.second)
    return f"{a} tracks {t.outcome} than {b} (p = {fmt_p(t.p_holm)})"


def _solver_rows(table: pd.DataFrame, order: list[str], tracked: tuple[str, ...]) -> list[list]:
    rows = []
    for s in solver_stats(table, order):
        d = table[table["solver"] == s.solver]
        ci = DASH if math.isnan(s.low) else f"[{fmt_rms(s.low)}, {fmt_rms(s.high)}]"
        per_state = [fmt_rms(d[f"rms_{c}"].median()) for c in tracked]
        rows.append(
            [
                display_name(s.solver),
                str(s.runs),
                f"{s.failed} ({fmt_pct(s.failure_rate)})",
                f"{fmt_rms(s.mean)} {ci}",
                fmt_rms(s.median),
                *per_state,
            ]
        )
    return rows


def _pair_rows(tests: list[PairTest]) -> list[list[str]]:
    return [
        [
            f"{display_name(t.first)} − {display_name(t.second)}",
            str(t.n),
            fmt_rms(t.median_diff) if t.n else DASH,
            fmt_p(t.p),
            fmt_p(t.p_holm),
            verdict(t) + (f"; scipy: {t.note}" if t.note else ""),
        ]
        for t in tests
    ]


def study_section(run: Run, study: SeedStudy, number: int) -> tuple[list[str], Figure | None]:
    """One study's lines (its figure numbered ``number``) and its figure."""
    table = study_table(run, study)
    settings = next(iter(study.settings.values()))
    view = run.view(study.scenario, settings)
    tracked = view.tracked
    rms = "RMS position error (m)" if view.is_robot else view.rms_label(tracked[0])
    where = f"{study.where}, {_seeds(study)}"
    lines = [f"### {study.where}", "", f"{_plant(run, study)} Over {_seeds(study)}.", ""]
    lines += md_table(
        f"Robustness, {where}: per solver over the seeds, the runs, the failed runs, the mean "
        f"{rms} with its 95% bootstrap interval, its median, and each tracked state's median RMS",
        ["solver", "runs", "failed", "mean [95% CI]", "median"]
        + [view.rms_label(c) for c in tracked],
        _solver_rows(table, run.solvers, tracked),
    )
    tests = pair_tests(table, run.solvers)
    if tests:
        lines += md_table(
            f"Paired tests, {where}: per pair of solvers over their common seeds, the median "
            "difference of the RMS, the Wilcoxon p-value and Holm's adjusted one",
            ["pair", "seeds", "median difference", "p", "p (Holm)", "result"],
            _pair_rows(tests),
        )
    if table.empty:
        return lines, None
    fig = Figure(
        figure_name("robust-rms", study.scenario, study.base),
        f"Robustness, {where}: the distribution of the {rms} per solver over the seeds (box: "
        "quartiles and median, whiskers to 1.5 IQR; a point per run, a cross per failed run; "
        "diamond: the mean).",
        "rms_distribution",
        (table, run.solvers),
        {"ylabel": rms},
    )
    n = number
    lines += [f"![Figure {n}]({fig.rel})", "", f"*Figure {n}. {fig.caption}*", ""]
    return lines, fig


def section_robust(run: Run, first_figure: int) -> tuple[list[str], list[Figure]]:
    """The robustness section (its figures numbered from ``first_figure``) and its figures;
    nothing when no scenario ran over more than one seed."""
    studies = seed_studies(run)
    if not studies:
        return [], []
    lines = [
        TITLE,
        "",
        (
            "Each scenario below ran over many seeds: every seed draws its own plant (the "
            "measurement noise, disturbances, parameters and gains the scenario declares), the "
            "same for every solver (the repository's `docs/robustness.md`), so a solver's RMS "
            "errors over the seeds are a distribution and two solvers' are paired seed by seed."
        ),
        "",
        "Rules:",
        "",
        *bullets(_rules(run)),
    ]
    figures: list[Figure] = []
    for study in studies:
        part, fig = study_section(run, study, first_figure + len(figures))
        lines += part
        if fig is not None:
            figures.append(fig)
    return lines, figures
