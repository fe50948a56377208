"""Section 4 of the report: every scenario parameter, every solver option that differs from its
default, the choices the paper left open, and the timing rules, all as run.json records them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks.report.fmt import (
    DASH,
    NOT_RECORDED,
    bullets,
    escaped,
    fmt_ms,
    fmt_sig,
    fmt_value,
    md_table,
    num,
)
from benchmarks.report.model import Run, flatten
from benchmarks.store.keys import value_text

#: Parameters printed as text above the scenario table rather than in a cell of it.
_PROSE_KEYS = ("title", "description")


def section_settings(run: Run) -> list[str]:
    """Every scenario parameter, non-default solver option, open choice and the timing rules."""
    lines = ["## 4. Settings", "", "### Scenarios", ""]
    lines += scenario_settings(run)
    lines += ["### Solver options that differ from their defaults", ""]
    lines += solver_options(run)
    lines += ["### Choices the paper left open", ""]
    lines += md_table(
        "Choices the paper left open, with this run's values (reasons in section 6).",
        ["choice", "value"],
        [[k, fmt_value(v["value"])] for k, v in run.meta.choices.items()],
    )
    lines += ["### Timing", ""]
    lines += [f"- {k}: {fmt_value(v)}" for k, v in run.meta.timing.items()]
    if run.meta.timing_blas:
        blas = fmt_value(run.meta.timing_blas)
        lines.append(f"- BLAS/OpenMP pools seen during the sweep: {blas}")
    lines += [""] + timed_regions(run)
    return lines + [""]


def _median_of(run: Run, solver: str, column: str) -> float | None:
    """The median over the scenarios of ``solver``'s summary ``column`` at each scenario's main
    settings (the tables' closed loop; None: not recorded)."""
    rows = [run.row(sc, run.main_settings(sc) or "", solver) for sc in run.scenarios]
    values = [r[column] for r in rows if r is not None and num(r.get(column)) is not None]
    return float(np.median(values)) if values else None


def timed_regions(run: Run) -> list[str]:
    """Per solver: what its timed call holds, its fixed per-call cost, and its median step on the
    harness's clock and on its own."""
    body = []
    for name in run.solvers:
        info = run.solver_info(name)
        call = _median_of(run, name, "call_cost_s")
        body.append(
            [
                name,
                escaped(info.get("timed_region") or NOT_RECORDED),
                DASH if call is None else fmt_sig(call * 1e6),
                fmt_ms(_median_of(run, name, "time_median_s")),
                fmt_ms(_median_of(run, name, "solver_time_median_s")),
            ]
        )
    return [
        "### What each solver's timer holds",
        "",
        (
            "The timer is the same call for every solver; what that call holds is each call "
            "path's own. The fixed per-call cost is the median of timed solves of a trivial step "
            "(at rest on a reference at rest, the start already optimal: the solver returns after "
            "its first optimality test), taken over the scenarios at their main settings (those "
            "of the tables); what a step costs beyond it is the solver's work. The last two "
            "columns are the median step, likewise, on the harness's clock and on the solver's "
            "own (CasADi's t_wall_total; none for the compiled loops)."
        ),
        "",
        *md_table(
            "What the timed call holds, per solver.",
            [
                "solver",
                "timed region",
                "fixed per-call cost (µs)",
                "median step (ms)",
                "median step, own clock (ms)",
            ],
            body,
        ),
    ]


def solver_options(run: Run) -> list[str]:
    """The table of options that differ from their defaults, per solver and settings, then each
    solver's notes and defaults."""
    body: list[list[str]] = []
    notes = []
    for name in run.solvers:
        info = run.solver_info(name)
        rows = [
            [name, settings, k, fmt_value(v)]
            for settings, opts in info["non_default"].items()
            for k, v in flatten(opts).items()
        ]
        by_settings = info.get("native_by_settings") or {}
        rows += [
            [
                name,
                "every other settings" if by_settings else "every settings",
                f"native {k}",
                fmt_value(v),
            ]
            for k, v in flatten(info["native"]).items()
        ]
        rows += [
            [name, settings, f"native {k}", fmt_value(v)]
            for settings, native in by_settings.items()
            for k, v in flatten(native).items()
            if flatten(info["native"]).get(k) != v
        ]
        body += rows or [[name, "every settings", "(none: every option at its default)", ""]]
        if info["notes"]:
            notes.append(f"{name}: {info['notes']}")
        if info["defaults"]:
            notes.append(f"{name} defaults: {fmt_value(flatten(info['defaults']))}")
    lines = md_table(
        "Solver options that differ from their defaults (native: passed to the backend as is).",
        ["solver", "settings", "option", "value"],
        body,
    )
    return lines + (bullets(notes) if notes else [])


def _shared(run: Run, scenario: str) -> tuple[dict[str, str], list[str]]:
    """A scenario's parameters as printed (the same in every settings, else "varies (below)"),
    and the parameters that vary."""
    dicts = [flatten(run.params(scenario, s)) for s in run.settings_of(scenario)]
    keys: list[str] = list(dict.fromkeys(k for d in dicts for k in d))
    common: dict[str, str] = {}
    varying = []
    for k in keys:
        values = {fmt_value(d.get(k, NOT_RECORDED)) for d in dicts}  # a nested key may be absent
        if len(values) == 1:
            common[k] = next(iter(values))
        else:
            common[k] = "varies (below)"
            varying.append(k)
    return common, varying


def scenario_settings(run: Run) -> list[str]:
    """One table of every parameter (rows) of every scenario (columns), then what varies."""
    shared: dict[str, dict[str, str]] = {}
    varying: dict[str, list[str]] = {}
    for scenario in run.scenarios:
        shared[scenario], varying[scenario] = _shared(run, scenario)
    lines = bullets(
        f"{s}: {escaped(shared[s]['title'])} ({escaped(shared[s]['description'])})"
        for s in run.scenarios
    )
    keys = list(dict.fromkeys(k for c in shared.values() for k in c if k not in _PROSE_KEYS))
    if keys:
        lines += md_table(
            "Scenario parameters (every settings of a scenario, unless marked as varying).",
            ["parameter", *run.scenarios],
            [[k] + [shared[s].get(k, DASH) for s in run.scenarios] for k in keys],
        )
    for scenario in run.scenarios:
        lines += _varying_table(run, scenario, shared[scenario], varying[scenario])
    return lines


def _varying_table(
    run: Run, scenario: str, shared: dict[str, Any], varying: list[str]
) -> list[str]:
    settings = run.settings_of(scenario)
    override_keys = list(dict.fromkeys(k for s in settings for k in run.point(s)))
    cols = varying + [k for k in override_keys if k not in varying and k not in shared]
    if len(settings) < 2 or not cols:
        return []
    body = []
    for s in settings:
        d = flatten(run.params(scenario, s))
        over = run.point(s)
        cells = [
            fmt_value(d[k]) if k in d else value_text(over[k]) if k in over else "default"
            for k in cols
        ]
        body.append([s, *cells])
    return md_table(
        f"Scenario {scenario}: parameters that vary between settings.", ["settings", *cols], body
    )
