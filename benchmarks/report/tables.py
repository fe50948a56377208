"""Section 3 of the report: each of the paper's tables beside the measured figures of the scenario
that reproduces it, in the paper's rows, then rows the paper does not have (measured only).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarks.report.fmt import (
    DASH,
    fmt_int,
    fmt_ms,
    fmt_ms_ci,
    fmt_paper_rms,
    fmt_pct,
    fmt_ratio,
    fmt_ratio_ci,
    fmt_rms,
    fmt_sig,
    md_table,
    truncated,
)
from benchmarks.report.model import Run
from benchmarks.report.names import PAPER_SOLVERS, display_name

Row = dict[str, Any]
#: (label, the paper's figure of a solver, the measured figure of a solver and its summary row)
PaperRow = tuple[str, Callable[[str], str], Callable[[str, Row], str]]


def section_tables(run: Run) -> list[str]:
    """The paper's tables beside the measured ones, for every paper table whose scenario ran,
    then the measured figures of every scenario no paper table has."""
    if not run.has_robot:
        lines = [
            "## 3. The paper's tables beside this run's",
            "",
            (
                "No scenario of this run is of the paper's robot, so none of the paper's tables "
                "has a counterpart here. Times are milliseconds per NMPC step; each table below "
                "is this run's alone."
            ),
            "",
        ]
        for scenario in run.scenarios:
            if run.ran(scenario):
                lines += measured_table(run, scenario)
        return lines
    lines = [
        "## 3. The paper's tables beside this run's",
        "",
        (
            "The paper's absolute times are MATLAB on its authors' computer; this run's are the "
            "harness's on the machine above: only the ratios compare. Times are milliseconds "
            'per NMPC step (the paper\'s "time per iteration"); RMS errors follow eq. 22 (Mx, My '
            "in m, Mθ in "
            'rad). "here" columns are this run\'s; rows below the RMS errors are measured only.'
        ),
        "",
    ]
    any_table = False
    for key, table in sorted(run.paper["tables"].items(), key=lambda kv: int(kv[0])):
        for scenario in run.scenarios_of_table(key):
            any_table = True
            lines += side_by_side(run, key, table, scenario)
    if not any_table:
        lines += ["None of the paper's scenarios ran.", ""]
    for scenario in run.scenarios:
        if run.ran(scenario) and not run.paper_tables_of(scenario):
            lines += measured_table(run, scenario)
    return lines


def _paper_rows(run: Run, table: dict[str, Any], scenario: str, settings: str) -> list[PaperRow]:
    def paper(metric: str, fmt: Callable[[Any], str]) -> Callable[[str], str]:
        return lambda s: fmt(table[metric][s]) if metric in table else DASH

    def paper_exact(metric: str) -> Callable[[str], str]:
        col = metric.replace("ratio_", "time_") + "_s"
        return lambda s: fmt_ratio(table[col][s] / table[col]["rcprop"]) if col in table else DASH

    def ratio(metric: str, fmt: Callable[[Any], str]) -> Callable[[str, Row], str]:
        return lambda s, r: fmt(run.ratio(scenario, settings, s, metric))

    def col(name: str, fmt: Callable[[Any], str]) -> Callable[[str, Row], str]:
        return lambda s, r: fmt(r[name])

    return [
        ("Max time / step (ms)", paper("time_max_s", fmt_ms), col("time_max_s", fmt_ms)),
        (
            "Max time ratio, truncated as printed",
            paper("ratio_max", str),
            ratio("ratio_max", truncated),
        ),
        ("Max time ratio, one decimal", paper_exact("ratio_max"), ratio("ratio_max", fmt_ratio)),
        ("Average time / step (ms)", paper("time_mean_s", fmt_ms), col("time_mean_s", fmt_ms)),
        (
            "Average time ratio, truncated as printed",
            paper("ratio_mean", str),
            ratio("ratio_mean", truncated),
        ),
        (
            "Average time ratio, one decimal",
            paper_exact("ratio_mean"),
            ratio("ratio_mean", fmt_ratio),
        ),
        ("Mx (m)", paper("rms_x", fmt_paper_rms), col("rms_x", fmt_rms)),
        ("My (m)", paper("rms_y", fmt_paper_rms), col("rms_y", fmt_rms)),
        ("Mθ (rad)", paper("rms_theta", fmt_paper_rms), col("rms_theta", fmt_rms)),
    ]


def _measured_rows(
    run: Run, scenario: str, settings: str
) -> list[tuple[str, Callable[[str, Row], str]]]:
    def col(name: str, fmt: Callable[[Any], str]) -> Callable[[str, Row], str]:
        return lambda s, r: fmt(r[name])

    def of_steps(name: str) -> Callable[[str, Row], str]:
        return lambda s, r: f"{fmt_int(r[name])} of {fmt_int(r['steps'])}"

    def with_interval(metric: str, fmt: Callable[[Any, Any], str]) -> Callable[[str, Row], str]:
        return lambda s, r: fmt(r[metric], run.interval(scenario, settings, s, metric))

    return [
        ("Median time / step (ms) [95% interval]", with_interval("time_median_s", fmt_ms_ci)),
        ("p95 time / step (ms)", col("time_p95_s", fmt_ms)),
        ("Shifted geometric mean time (ms)", col("time_shgeom_s", fmt_ms)),
        ("First (cold) step (ms)", col("time_cold_s", fmt_ms)),
        ("Median time ratio [95% interval]", with_interval("ratio_median", fmt_ratio_ci)),
        ("Median time, solver's own clock (ms)", col("solver_time_median_s", fmt_ms)),
        (
            "Median time ratio, own clocks",
            lambda s, r: fmt_ratio(run.ratio(scenario, settings, s, "ratio_solver_median")),
        ),
        ("Fixed per-call cost (ms)", col("call_cost_s", fmt_ms)),
        ("Iterations / step, mean", col("iterations_mean", fmt_sig)),
        ("Suboptimality, median", col("subopt_median", fmt_pct)),
        ("Suboptimality, max", col("subopt_max", fmt_pct)),
        ("Converged steps", of_steps("converged_steps")),
        ("Budget-exhausted steps", col("budget_exhausted_steps", fmt_int)),
        ("Failed steps", of_steps("failures")),
        (
            "Largest limit breach (unit of the limit)",
            col("max_violation", lambda v: fmt_sig(v, 2)),
        ),
        ("Build time (s)", col("build_time_s", fmt_sig)),
    ]


def measured_table(run: Run, scenario: str) -> list[str]:
    """The measured figures of a scenario no table of the paper has, at its main settings: the
    time rows, the RMS errors of its model's tracked states, the rows the paper does not have,
    and which form of the limits each solver solved."""
    settings = run.main_settings(scenario)
    assert settings is not None  # only scenarios that ran
    view = run.view(scenario, settings)
    rows_of = {s: r for s in run.solvers if (r := run.row(scenario, settings, s)) is not None}

    def col(name: str, fmt: Callable[[Any], str]) -> Callable[[str, Row], str]:
        return lambda s, r: fmt(r.get(name))

    def ratio(metric: str) -> Callable[[str, Row], str]:
        return lambda s, r: fmt_ratio(run.ratio(scenario, settings, s, metric))

    spec: list[tuple[str, Callable[[str, Row], str]]] = [
        ("Max time / step (ms)", col("time_max_s", fmt_ms)),
        ("Max time ratio", ratio("ratio_max")),
        ("Average time / step (ms)", col("time_mean_s", fmt_ms)),
        ("Average time ratio", ratio("ratio_mean")),
        *((view.rms_label(c), col(f"rms_{c}", fmt_rms)) for c in view.tracked),
        *_measured_rows(run, scenario, settings),
        ("Limits solved as", lambda s, r: run.formulation(scenario, settings, s)),
    ]
    body = [[label, *(fn(s, r) for s, r in rows_of.items())] for label, fn in spec]
    where = scenario + ("" if settings == "default" else f", settings {settings}")
    constraints = run.params(scenario, settings)["constraints"]
    forms = (
        ": solvers that take constraints solve the hard form, the others the exterior-penalty "
        "form (the last row)"
        if constraints == "native"
        else ""
    )
    return [
        f"### Scenario {scenario} (model {view.model}): measured only",
        "",
        (
            "No table of the paper has this scenario. RMS errors of the model's tracked states "
            f"({view.names(view.tracked)}) are summary.csv's, each in its state's unit. The "
            f"scenario's constraints are `{constraints}`{forms}."
        ),
        "",
        *md_table(
            f"Measured figures, scenario {where}.",
            ["figure", *(f"{display_name(s)} here" for s in rows_of)],
            body,
            note=run.interval_note,
        ),
    ]


def side_by_side(run: Run, key: str, table: dict[str, Any], scenario: str) -> list[str]:
    """One paper table next to the measured figures of ``scenario``'s main settings."""
    settings = run.main_settings(scenario)
    assert settings is not None  # scenarios_of_table keeps only scenarios that ran
    extra = [s for s in run.solvers if s not in PAPER_SOLVERS]
    header = ["figure"]
    for s in PAPER_SOLVERS:
        header += [f"{display_name(s)} paper", f"{display_name(s)} here"]
    header += [f"{display_name(s)} here" for s in extra]
    rows_of = {s: run.row(scenario, settings, s) for s in run.solvers}

    def measured(s: str, fn: Callable[[str, Row], str]) -> str:
        row = rows_of.get(s)
        return DASH if row is None else fn(s, row)

    body = []
    for label, paper_fn, meas_fn in _paper_rows(run, table, scenario, settings):
        row = [label]
        for s in PAPER_SOLVERS:
            row += [paper_fn(s), measured(s, meas_fn)]
        body.append(row + [measured(s, meas_fn) for s in extra])
    for label, meas_fn in _measured_rows(run, scenario, settings):
        row = [label]
        for s in PAPER_SOLVERS:
            row += [DASH, measured(s, meas_fn)]
        body.append(row + [measured(s, meas_fn) for s in extra])
    where = scenario + ("" if settings == "default" else f", settings {settings}")
    title = f"{table['title']}, beside scenario {where}."
    notes = []
    if not table["simulation"]:
        notes.append("The paper's figures here are the physical robot's; this run is a simulation.")
    if run.params(scenario, settings)["weights"]:  # per-solver weights: the paper's own
        notes.append("This scenario gives each method the paper's own weights (Table 3).")
    elif key in ("3", "4"):
        notes.append(
            "This scenario gives every solver the paper's RCPROP weights (the fair default); the "
            "paper gave IP and AS their own."
        )
    return (
        [f"### {table['title'].split(':')[0]}: scenario {scenario}", ""]
        + ([" ".join(notes), ""] if notes else [])
        + md_table(title, header, body, note=run.interval_note)
    )
