"""Section 4 of the report: what differs between the runs, as run.json records it.

The scenarios' parameters that differ between scenarios (and a few that say what a problem is),
each scenario's setups (the sweep points of its runs, a precision study's rungs once each, however
many ways they ran), and every solver option that differs from its default. What is the same in
every run stays in ``run.json``; the fixed rules live in the repository's docs.
"""

from __future__ import annotations

from typing import Any

from benchmarks.report.fmt import (
    DASH,
    NOT_RECORDED,
    bullets,
    escaped,
    fmt_value,
    md_table,
)
from benchmarks.report.model import Run, flatten
from benchmarks.store.keys import option_owner, value_text

#: Parameters printed as text above the scenario table rather than in a cell of it.
_PROSE_KEYS = ("title", "description")


def section_settings(run: Run) -> list[str]:
    """What differs between the runs: the scenarios' parameters that differ (and the headline
    ones), each scenario's setups, every solver option that differs from its default; the fixed
    rules (timing, the timed regions, the choices) are the repository's docs and section 6."""
    lines = ["## 4. Settings", "", "### Scenarios", ""]
    lines += scenario_settings(run)
    lines += solver_options(run)
    blas = (
        f" BLAS/OpenMP pools seen during the sweep: {fmt_value(run.meta.timing_blas)}."
        if run.meta.timing_blas
        else ""
    )
    lines += [
        (
            "How every step was timed (the timer, threads, garbage collection, rounds, blocks, "
            "the probe, the intervals) and what each solver's timed call holds is the "
            "repository's `docs/timing.md`, this run's figures of it section 7 (the fixed cost "
            "of a call, per run: section 3's last table); every parameter of every run is in "
            f"the folder's `run.json`.{blas}"
        ),
        "",
    ]
    return lines


def solver_options(run: Run) -> list[str]:
    """The table of options that differ from their defaults, per solver and setup (a rung's own
    option is its setup's name, so it is not repeated), then each solver's notes and defaults."""
    body: list[list[str]] = []
    notes = []
    for name in run.solvers:
        info = run.solver_info(name)
        rows = []
        for settings, opts in info["non_default"].items():
            point = run.point(settings) if settings in run.points else {}
            for k, v in flatten(opts).items():
                if f"{name}.{k}" in point:  # the setup's own override: its label says it
                    continue
                row = [name, setup_of(point), k, fmt_value(v)]
                if row not in rows:
                    rows.append(row)
        by_settings = info.get("native_by_settings") or {}
        own: list[list[str]] = []
        for settings, native in by_settings.items():
            if any(k.startswith(f"{name}.") for k in run.points.get(settings, {})):
                continue  # a rung of this solver: its native options follow from its option
            setup = setup_of(run.point(settings)) if settings in run.points else settings
            for k, v in flatten(native).items():
                row = [name, setup, f"native {k}", fmt_value(v)]
                if flatten(info["native"]).get(k) != v and row not in own:
                    own.append(row)
        every = "every other setup" if own else "every setup"
        rows += [
            [name, every, f"native {k}", fmt_value(v)] for k, v in flatten(info["native"]).items()
        ]
        rows += own
        body += rows or [[name, "every setup", "(none: every option at its default)", ""]]
        if info["notes"]:
            notes.append(f"{name}: {info['notes']}")
        if info["defaults"]:
            notes.append(f"{name} defaults: {fmt_value(flatten(info['defaults']))}")
    lines = md_table(
        "Solver options that differ from their defaults (native: passed to the backend as is; "
        "a setup's own option is in its name).",
        ["solver", "setup", "option", "value"],
        body,
    )
    return lines + (bullets(notes) if notes else [])


def _shared(run: Run, scenario: str) -> dict[str, str]:
    """A scenario's parameters as printed: the same in every settings of it, else "varies"."""
    dicts = [flatten(run.params(scenario, s)) for s in run.settings_of(scenario)]
    keys: list[str] = list(dict.fromkeys(k for d in dicts for k in d))
    common: dict[str, str] = {}
    for k in keys:
        values = {fmt_value(d.get(k, NOT_RECORDED)) for d in dicts}  # a nested key may be absent
        common[k] = next(iter(values)) if len(values) == 1 else VARIES
    return common


#: Printed for a parameter that differs between the settings of one scenario (its setups say how).
VARIES = "varies (setups below)"
#: Parameters shown for every scenario even where they are the same in all: what a problem is.
HEADLINE_KEYS = ("model", "T", "Np", "Nc", "constraints", "duration")
#: Parameters the table leaves out: the column's own name, the step count (duration / T), the
#: scenario's solver options (the options table shows those that differ from a default).
_NOT_SHOWN = ("name", "n_steps", "solvers")
#: Sweep keys of a study's twins: one setup runs replayed and in closed loop under them.
_RUN_KEYS = ("replay", "suboptimality")


def scenario_settings(run: Run) -> list[str]:
    """The scenarios (title and description), a table of the parameters that differ between
    them (and :data:`HEADLINE_KEYS`), then the setups of each scenario."""
    shared = {scenario: _shared(run, scenario) for scenario in run.scenarios}
    lines = bullets(
        f"{s}: {escaped(shared[s]['title'])} ({escaped(shared[s]['description'])})"
        for s in run.scenarios
    )
    keys = list(dict.fromkeys(k for c in shared.values() for k in c if k not in _PROSE_KEYS))
    keys = [k for k in keys if k not in _NOT_SHOWN and (k in HEADLINE_KEYS or _differs(shared, k))]
    keys = [k for k in keys if not k.startswith("solvers.")]  # the options table has them
    # what varies with the setups (a study's ways of running, a solver's rungs) the setups say
    keys = [
        k
        for k in keys
        if not (
            (k in _RUN_KEYS or k.startswith("solvers."))
            and any(shared[s].get(k) == VARIES for s in run.scenarios)
        )
    ]
    if keys:
        lines += md_table(
            "Scenario parameters that differ between the scenarios, and what each problem is "
            "(every other parameter is the same in every scenario: run.json).",
            ["parameter", *run.scenarios],
            [[k] + [shared[s].get(k, DASH) for s in run.scenarios] for k in keys],
        )
    lines += _setups(run)
    return lines


def _differs(shared: dict[str, dict[str, str]], key: str) -> bool:
    values = {c.get(key, DASH) for c in shared.values()}
    return len(values) > 1 or VARIES in values


def setup_of(point: Any) -> str:
    """A sweep point's setup: its overrides without those that only say how a setup ran
    (:data:`_RUN_KEYS`), as its label prints them; "default" for none."""
    over = {k: v for k, v in point.items() if k not in _RUN_KEYS}
    return ";".join(f"{k}={value_text(v)}" for k, v in over.items()) or "default"


def _ways(point: Any) -> str:
    if point.get("replay"):
        return "replayed"
    if point.get("suboptimality") is False:
        return "closed loop without the reference"
    return "closed loop"


def _scenario_keys(run: Run, scenario: str) -> list[str]:
    """The scenario keys (no solver's option, no run key) the sweep points of ``scenario`` set."""
    keys = [k for s in run.settings_of(scenario) for k in run.point(s)]
    return [k for k in dict.fromkeys(keys) if option_owner(k) is None and k not in _RUN_KEYS]


def _setup_rows(run: Run, scenario: str) -> tuple[list[str], list[list[str]]]:
    """The setups table of ``scenario``: its header (the setup, each scenario key its points set,
    how it ran) and a row per setup."""
    keys = _scenario_keys(run, scenario)
    ways: dict[str, list[str]] = {}
    values: dict[str, list[str]] = {}
    for settings in run.settings_of(scenario):
        point = run.point(settings)
        setup = setup_of(point)
        values.setdefault(setup, [fmt_value(point[k]) if k in point else "" for k in keys])
        ways.setdefault(setup, [])
        if _ways(point) not in ways[setup]:
            ways[setup].append(_ways(point))
    rows = [[setup, *values[setup], ", ".join(w)] for setup, w in ways.items()]
    return ["setup", *keys, "ran"], rows


def _setups(run: Run) -> list[str]:
    """One row per setup of a scenario, with the scenario keys it sets and the ways it ran; one
    table for the scenarios whose setups are the same; nothing where every scenario has the
    default setup alone."""
    tables: dict[tuple[tuple[str, ...], ...], list[str]] = {}
    for scenario in run.scenarios:
        header, rows = _setup_rows(run, scenario)
        if rows != [["default", "closed loop"]]:
            key = (tuple(header), *(tuple(r) for r in rows))
            tables.setdefault(key, []).append(scenario)
    lines: list[str] = []
    for (header, *rows), scenarios in tables.items():
        lines += md_table(
            f"Setups of {', '.join(scenarios)}: each sweep point once, and how it ran.",
            list(header),
            [list(r) for r in rows],
        )
    return lines
