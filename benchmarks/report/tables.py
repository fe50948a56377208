"""Section 3 of the report: each of the paper's tables beside the measured figures of the scenario
that reproduces it, in the paper's rows; a measured-only table of each scenario no paper table
has; then one table of what neither the summary nor the paper's rows give, every scenario's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarks.report.fmt import (
    DASH,
    fmt_int,
    fmt_ms,
    fmt_paper_rms,
    fmt_ratio,
    fmt_rms,
    fmt_sig,
    md_table,
    truncated,
)
from benchmarks.report.model import Run
from benchmarks.report.names import PAPER_SOLVERS, display_name
from benchmarks.report.outcomes import outcome, tracking
from benchmarks.store.schema import CATEGORY_COLUMNS, RUN_DONE, SETTLED_PREFIX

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
        return lines + detail_table(run)
    lines = [
        "## 3. The paper's tables beside this run's",
        "",
        (
            "The paper's absolute times are MATLAB on its authors' computer; this run's are the "
            "harness's on the machine above: only the ratios compare. Times are milliseconds "
            'per NMPC step (the paper\'s "time per iteration"); RMS errors follow eq. 22 (Mx, My '
            'in m, Mθ in rad). "here" columns are this run\'s; what the paper does not have is in '
            "the summary (section 1) and the last table here."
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
    return lines + detail_table(run)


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
        ("Mx (m)", paper("rms_x", fmt_paper_rms), tracking(col("rms_x", fmt_rms))),
        ("My (m)", paper("rms_y", fmt_paper_rms), tracking(col("rms_y", fmt_rms))),
        ("Mθ (rad)", paper("rms_theta", fmt_paper_rms), tracking(col("rms_theta", fmt_rms))),
    ]


def detail_table(run: Run) -> list[str]:
    """What the summary and the paper's rows leave out, one row per scenario (at its main
    settings) and solver: the time's spread and first step, the solver's own clock, the fixed
    per-call cost, the iterations, every step's category, the tracking after the start-up
    transient, how the run ended where one failed, and the build time."""
    body = []
    settled_head = set()
    for scenario in run.scenarios:
        settings = run.main_settings(scenario)
        if settings is None:
            continue
        view = run.view(scenario, settings)
        settle = float(run.params(scenario, settings)["settle_s"])
        ended = outcome(run, scenario, settings)
        for s in run.solvers:
            r = run.row(scenario, settings, s)
            if r is None:
                continue
            counts = " / ".join(fmt_int(r[c]) for c in CATEGORY_COLUMNS.values())
            settled = tracking(
                lambda _s, row, v=view: ", ".join(
                    f"{v.symbol(c)} {fmt_rms(row.get(SETTLED_PREFIX + c))}" for c in v.tracked
                )
            )
            settled_head.add(f"{settle:g}")
            body.append(
                [
                    scenario + ("" if settings == "default" else f" ({settings})"),
                    display_name(s),
                    fmt_ms(r["time_p95_s"]),
                    fmt_ms(r["time_shgeom_s"]),
                    fmt_ms(r["time_cold_s"]),
                    fmt_ms(r["solver_time_median_s"]),
                    fmt_ms(r["call_cost_s"]),
                    fmt_sig(r["iterations_mean"]),
                    f"{counts} of {fmt_int(r['steps'])}",
                    settled(s, r),
                    ended(s, r),
                    fmt_sig(r["build_time_s"]),
                ]
            )
    if not body:
        return []
    named = " / ".join(c.replace("_", " ") for c in CATEGORY_COLUMNS)
    after = " or ".join(sorted(settled_head)) or "?"
    header = [
        "scenario",
        "solver",
        "p95",
        "shifted geo. mean",
        "cold step",
        "own clock",
        "per call",
        "iterations",
        "steps by category",
        f"RMS from t = {after} s",
        "run",
        "build (s)",
    ]
    if all(row[10] == RUN_DONE for row in body):  # how each run ended: said where one failed
        header.pop(10)
        body = [row[:10] + row[11:] for row in body]
    return md_table(
        "Beyond the summary, per scenario and solver: times in ms (p95 and shifted geometric mean "
        "of a step, its first, cold step, the median on the solver's own clock, the fixed cost of "
        f"a call), iterations a step, the steps {named}, the RMS errors from t = {after} s (past "
        "the start-up transient), how the run ended where one failed, and the build time in s.",
        header,
        body,
    )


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
        *((view.rms_label(c), tracking(col(f"rms_{c}", fmt_rms))) for c in view.tracked),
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
        (
            f"Scenario {scenario} (model {view.model}): no table of the paper has it. RMS errors of the model's tracked states "
            f"({view.names(view.tracked)}) are summary.csv's, each in its state's unit. The "
            f"scenario's constraints are `{constraints}`{forms}."
        ),
        "",
        *md_table(
            f"Measured figures, scenario {where}.",
            ["figure", *(f"{display_name(s)} here" for s in rows_of)],
            body,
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
    where = scenario + ("" if settings == "default" else f", settings {settings}")
    title = f"{table['title']}, beside scenario {where}."
    notes = []
    if not table["simulation"]:
        notes.append("The paper's figures here are the physical robot's; this run is a simulation.")
    weights = run.params(scenario, settings)["weights"]
    if weights:  # per-solver weights: the paper's own, for its three methods
        notes.append("This scenario gives each method the paper's own weights (Table 3).")
        others = [display_name(s) for s in run.solvers if s != "rcprop" and s not in weights]
        if others:
            notes.append(
                f"The paper gave none to {', '.join(others)}: they run with the scenario's own "
                "weights, RCPROP's."
            )
    elif key in ("3", "4"):
        notes.append(
            "This scenario gives every solver the paper's RCPROP weights (the fair default); the "
            "paper gave IP and AS their own."
        )
    return md_table(title, header, body, note=" ".join(notes) or None)
