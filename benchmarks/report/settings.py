"""Section 4 of the report: every scenario parameter, every solver option that differs from its
default, the choices the paper left open, and the timing rules, all as run.json records them.
"""

from __future__ import annotations

from typing import Any

from benchmarks.report.fmt import DASH, NOT_RECORDED, bullets, escaped, fmt_value, md_table
from benchmarks.report.model import Run, flatten, parse_settings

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
    return lines + [""]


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
        rows += [
            [name, "every settings", f"native {k}", fmt_value(v)]
            for k, v in flatten(info["native"]).items()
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
    override_keys = list(dict.fromkeys(k for s in settings for k in parse_settings(s)))
    cols = varying + [k for k in override_keys if k not in varying and k not in shared]
    if len(settings) < 2 or not cols:
        return []
    body = []
    for s in settings:
        d = flatten(run.params(scenario, s))
        over = parse_settings(s)
        body.append([s] + [fmt_value(d[k]) if k in d else over.get(k, "default") for k in cols])
    return md_table(
        f"Scenario {scenario}: parameters that vary between settings.", ["settings", *cols], body
    )
