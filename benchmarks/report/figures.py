"""Section 5 of the report: which figures it has, their captions and file names, without drawing.

:func:`section_figures` returns the section's Markdown and a list of :class:`Figure` (what to draw,
from which rows, into which file); :mod:`benchmarks.report.draw` draws them afterwards, so a
report's text never waits for matplotlib.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.report.fmt import fmt_value
from benchmarks.report.model import Run
from benchmarks.report.names import display_name
from benchmarks.report.publish import FIGURES_DIR
from benchmarks.report.signals import ModelView
from benchmarks.report.style import SUBOPT_FLOOR, solver_style
from benchmarks.store.keys import value_text
from benchmarks.store.schema import RUN_DONE


@dataclass
class Figure:
    """One figure: ``plots.<drawer>(*args, path, **kwargs)`` draws it to ``figures/<name>.png``."""

    name: str
    caption: str
    drawer: str
    args: tuple[Any, ...]
    kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def rel(self) -> str:
        """Its path relative to the results folder, as the Markdown links it."""
        return f"{FIGURES_DIR}/{self.name}.png"


def figure_name(kind: str, *parts: str) -> str:
    """The file name (without ``.png``) of the figure ``kind`` (a fixed word of the code) of the
    scenario, settings or study ``parts``: the kind and a digest of the parts, so that no user's
    text (a long description, a slash, a scenario file's name) ever reaches a file name, and one
    figure keeps its name from one report to the next."""
    digest = hashlib.sha1("\x1f".join(parts).encode()).hexdigest()[:10]
    return f"{kind}-{digest}" if parts else kind


def section_figures(run: Run) -> tuple[list[str], list[Figure]]:
    """The figures section, numbered in order, and the figures it embeds."""
    lines = [
        "## 5. Figures",
        "",
        "One colour and line style per solver in every figure: "
        + ", ".join(f"{display_name(s)} {solver_style(s)['color']}" for s in run.solvers)
        + "; the reference is a black dotted line, limits grey dashed lines.",
        "",
    ]
    figures: list[Figure] = []
    for scenario in run.scenarios:
        settings = run.main_settings(scenario)
        if settings is None:
            continue
        figs = scenario_figures(run, scenario, settings) + sweep_figures(run, scenario)
        if not figs:
            continue
        lines += [f"### Scenario {scenario}", ""]
        for fig in figs:
            n = len(figures) + 1
            lines += [f"![Figure {n}]({fig.rel})", "", f"*Figure {n}. {fig.caption}*", ""]
            figures.append(fig)
    if not figures:
        lines += ["No run finished, so there is nothing to draw.", ""]
    return lines, figures


def _paper_fig(run: Run, scenario: str, kind: str) -> str:
    ref = run.paper["figures"].get(scenario, {}).get(kind)
    return f"; cf. the paper's {ref}" if ref else "; no counterpart in the paper"


def _limits(params: dict[str, Any]) -> tuple[dict[str, float], dict[str, float]]:
    """The state and input limits to draw: none for an unconstrained scenario."""
    if params["constraints"] == "none":
        return {}, {}
    states = {c: float(params[k]) for c, k in (("vx", "vmax"), ("vy", "vmax"), ("omega", "wmax"))}
    inputs = {
        c: float(params[k]) for c, k in (("ax", "atmax"), ("ay", "atmax"), ("atheta", "anmax"))
    }
    return states, inputs


def scenario_figures(run: Run, scenario: str, settings: str) -> list[Figure]:
    """The trajectory, timing, suboptimality and convergence figures of one scenario's settings."""
    steps = run.steps
    d = steps[(steps["scenario"] == scenario) & (steps["settings"] == settings)]
    if d.empty:
        return []
    d = d.sort_values(["solver", "step"])
    order = run.solvers
    where = scenario + ("" if settings == "default" else f" ({settings})")

    def fig(kind: str, drawer: str, caption: str, *args: Any, **kw: Any) -> Figure:
        name = figure_name(kind, scenario, settings)
        return Figure(name, caption, drawer, args or (d, order), kw)

    view = run.view(scenario, settings)
    if view.is_robot:
        out = _robot_trajectories(run, scenario, settings, fig, where)
    else:
        out = _model_trajectories(view, fig, where)
    out += [
        fig(
            "time-distribution",
            "step_time_distribution",
            f"Distribution of the time per step per solver on a log axis, {where}, failed steps "
            "included; beyond the paper.",
        ),
        fig(
            "time-along-run",
            "step_time_along_run",
            f"Time per step along the run, {where}: the start-up transient's cost; beyond the "
            "paper.",
        ),
    ]
    if np.isfinite(d["suboptimality"].to_numpy(dtype=float)).any():
        out.append(
            fig(
                "suboptimality",
                "suboptimality_along_run",
                f"Suboptimality against the tight reference along the run, {where} "
                f"(values at or below {SUBOPT_FLOOR * 100:g}% drawn at that floor); beyond the "
                "paper.",
                floor=SUBOPT_FLOOR,
            )
        )
    it = run.iterations
    it = it[(it["scenario"] == scenario) & (it["settings"] == settings)]
    chosen = representative_steps(d, it)
    if chosen:
        ran, traced = set(d["solver"]), set(it["solver"])
        untraced = [display_name(s) for s in order if s in ran and s not in traced]
        absent = (
            f" Without a per-iteration trace (the solver reports none): {', '.join(untraced)}."
            if untraced
            else ""
        )
        out.append(
            fig(
                "convergence",
                "convergence_traces",
                f"Convergence within representative steps of {where}: cost above the step's best "
                f"and each solver's own optimality measure against iteration; beyond the paper."
                f"{absent}",
                it,
                order,
                chosen,
            )
        )
    return out


def _robot_trajectories(
    run: Run, scenario: str, settings: str, fig: Callable[..., Figure], where: str
) -> list[Figure]:
    """The robot's path in the plane, states, inputs with their limits and tracking errors."""
    state_lim, input_lim = _limits(run.params(scenario, settings))
    return [
        fig(
            "path",
            "path_plane",
            f"Reference and closed-loop paths in the x-y plane, {where}: every solver together, "
            "then each alone beside the reference (solvers that reach the same optimum draw "
            "the same path)"
            + _paper_fig(run, scenario, "path")
            + ".",
        ),
        fig(
            "states",
            "states_time",
            f"Positions (left) and robot-frame velocities (right) against time, {where}"
            + (", limits dashed" if state_lim else "")
            + _paper_fig(run, scenario, "states")
            + ".",
            limits=state_lim,
        ),
        fig(
            "inputs",
            "inputs_time",
            f"Applied inputs against time, {where}"
            + (", limits dashed" if input_lim else ", unconstrained (no limits)")
            + _paper_fig(run, scenario, "inputs")
            + ".",
            limits=input_lim,
        ),
        fig(
            "errors",
            "errors_time",
            f"Tracking errors (system minus reference) against time, {where}"
            + _paper_fig(run, scenario, "errors")
            + ".",
        ),
    ]


def _model_trajectories(view: ModelView, fig: Callable[..., Figure], where: str) -> list[Figure]:
    """Another model's tracked states with their references and its inputs, every state, and the
    tracking errors, against time; no limits (a results folder does not say which signal a limit
    key bounds)."""
    tracked = [_panel(view, s, "state") for s in view.tracked]
    inputs = [_panel(view, u, "input") for u in view.inputs]
    out = []
    if tracked or inputs:
        out.append(
            fig(
                "trajectory",
                "time_panels",
                f"Tracked states ({view.names(view.tracked)}) with their references, and the "
                f"inputs ({view.names(view.inputs)}) applied, against time, {where}, every "
                f"solver; model {view.model}, no counterpart in the paper.",
                panels=tracked + inputs,
            )
        )
    if view.states:
        out.append(
            fig(
                "states",
                "time_panels",
                f"Every state of model {view.model} with its reference against time, {where}; no "
                "counterpart in the paper.",
                panels=[_panel(view, s, "state") for s in view.states],
            )
        )
    if view.tracked:
        out.append(
            fig(
                "errors",
                "time_panels",
                f"Tracking errors (system minus reference) of {view.names(view.tracked)} "
                f"against time, {where}; no counterpart in the paper.",
                panels=[_panel(view, s, "error") for s in view.tracked],
            )
        )
    return out


def _panel(view: ModelView, name: str, kind: str) -> tuple[str, str, str]:
    """One panel of :func:`~benchmarks.report.trajectory_plots.time_panels`: the column, its axis
    label and how it is drawn (``state`` with its reference, ``input`` held over each step,
    ``error``)."""
    return name, view.label(name, "error " if kind == "error" else ""), kind


def representative_steps(steps: pd.DataFrame, it: pd.DataFrame) -> list[tuple[int, str]]:
    """The first step, the slowest later step and the middle step, where iterations were kept."""
    have = sorted(int(s) for s in it["step"].unique())
    if not have:
        return []
    chosen: list[tuple[int, str]] = [(have[0], f"step {have[0]} (first)")]
    later = steps[steps["step"].isin(have[1:])]
    if not later.empty:
        slow = int(later.loc[later["solve_time_s"].idxmax(), "step"])
        chosen.append((slow, f"step {slow} (slowest)"))
    mid = have[len(have) // 2]
    if mid not in [c[0] for c in chosen]:
        chosen.append((mid, f"step {mid} (mid-run)"))
    return sorted(chosen)


#: Settings keys that make a run part of a replay or work-precision study, not of a sweep.
_STUDY_KEYS = frozenset({"replay", "suboptimality"})


def swept_parameters(run: Run, scenario: str) -> dict[str, dict[str, Any]]:
    """Parameters whose value varies across the settings of ``scenario`` that ran.

    Returns ``{parameter: {settings: value}}``; a settings key that does not name the parameter
    takes the scenario's or the solver's recorded value (the default it ran with).
    """
    # replayed runs and a work-precision study's closed-loop rungs have their own section
    ran = [s for s in run.ran_settings(scenario) if not _STUDY_KEYS & run.point(s).keys()]
    if len(ran) < 2:
        return {}
    # a sweep over seeds is a Monte Carlo study: its distributions are the robustness section's
    keys = [k for k in dict.fromkeys(k for s in ran for k in run.point(s)) if k != "seed"]
    swept = {}
    for k in keys:
        values = {}
        for s in ran:
            over = run.point(s)
            p = run.params(scenario, s)
            if k in over:
                values[s] = _axis_value(over[k])
            elif k in p:
                if isinstance(p[k], (int, float, str)):
                    values[s] = p[k]
            else:  # SOLVER.OPTION
                solver, opt = k.split(".", 1)
                value = run.option(solver, opt, s)
                if value is not None:
                    values[s] = value
        if len({fmt_value(v) for v in values.values()}) >= 2:
            swept[k] = values
    return _merge_covarying(swept)


def _axis_value(v: Any) -> Any:
    """An override's value on a sweep figure's axis: a number as itself, anything else as the
    settings label spells it (:func:`~benchmarks.store.keys.value_text`)."""
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) else value_text(v)


def _merge_covarying(swept: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Keys swept in step (``Np:Nc=6:3,20:10``) become one, named ``Np (with Nc)``."""

    def groups(v: dict[str, Any]) -> set[frozenset[str]]:
        by: dict[str, set[str]] = {}
        for settings, value in v.items():
            by.setdefault(fmt_value(value), set()).add(settings)
        return {frozenset(g) for g in by.values()}

    merged: dict[str, dict[str, Any]] = {}
    partners: dict[str, list[str]] = {}
    for k, values in swept.items():
        lead = next(
            (
                m
                for m in merged
                if merged[m].keys() == values.keys() and groups(merged[m]) == groups(values)
            ),
            None,
        )
        if lead is None:
            merged[k] = values
            partners[k] = []
        else:
            partners[lead].append(k)
    return {
        (k if not partners[k] else f"{k} (with {', '.join(partners[k])})"): v
        for k, v in merged.items()
    }


def sweep_figures(run: Run, scenario: str) -> list[Figure]:
    """One figure per swept parameter: median time and RMS errors against it, per solver; a failed
    run (lost the track, aborted) has no RMS point, so that it never wins the panel."""
    s = run.summary[run.summary["scenario"] == scenario]
    view = run.view(scenario)
    # the robot's Mx, My are the drawer's own; another model's tracked states by name
    rms = [(f"rms_{c}", view.rms_label(c)) for c in view.rms_states]
    kw = {} if view.is_robot else {"rms": rms}
    done = s["run_status"] == RUN_DONE
    s = s.assign(**{c: s[c].where(done) for c, _ in rms})
    failed = "" if done.all() else " A run that failed (lost the track) has no RMS point."
    return [
        Figure(
            figure_name("sweep", scenario, param.split(" ")[0]),
            f"Median time per step and {view.rms_errors} against {param}, scenario "
            f"{scenario}, per solver; beyond the paper.{failed}",
            "sweep",
            (s, run.solvers, param, values),
            kw,
        )
        for param, values in swept_parameters(run, scenario).items()
    ]
