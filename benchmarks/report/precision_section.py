"""The report's work-precision section: what a point is, the rules, per study the table of setups,
the ratios at equal accuracy, the fastest setup at each accuracy level, and the figures (not drawn).

:func:`section_precision` returns the Markdown and the :class:`~benchmarks.report.figures.Figure`
list; both are empty when the run has no replayed steps, so a closed-loop run's report is unchanged.
The numbers come from :mod:`benchmarks.report.precision`; the drawers are in
:mod:`benchmarks.report.precision_plots`. The equal-accuracy sentences are shared with the verdict.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from benchmarks.report.figures import Figure, figure_name
from benchmarks.report.fmt import (
    bullets,
    escaped,
    fmt_ms,
    fmt_ms_ci,
    fmt_pct,
    fmt_ratio_ci,
    fmt_sig,
    interval_of,
    md_table,
)
from benchmarks.report.model import Run
from benchmarks.report.names import display_name
from benchmarks.report.outcomes import CLOSED_LOOP_HEADER, closed_loop_cells, drawn
from benchmarks.report.precision import (
    ACCURACY_LEVELS,
    BASE_SOLVER,
    PRECISION_FLOOR,
    PROFILE_THRESHOLD,
    REPLAY,
    EqualAccuracy,
    closed_loop_points,
    equal_accuracy,
    fastest_at,
    has_replay,
    one_study,
    precision_steps,
    profile_ratios,
    studies,
    with_fit,
    work_precision,
)
from benchmarks.report.profile_section import profile_section
from benchmarks.report.publish import FIGURES_DIR

TITLE = "## Work-precision and performance profiles"
#: How a replayed run's status begins when its source's closed loop could not be recorded
#: (:func:`benchmarks.harness.closed_loop.run_closed_loop`).
REPLAY_FAILED = "replay failed"


def fmt_subopt(value: float | None) -> str:
    """A suboptimality (a fraction) as the section prints it: the floor and infinity by name."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if math.isinf(value):
        return "∞ (failed)"
    if value <= PRECISION_FLOOR:
        return f"≤ {PRECISION_FLOOR:.0e} (floor)"
    return f"{value:.1e}"


def fmt_times(ratio: float) -> str:
    """A ratio of times: one decimal from 1 up, two significant figures below."""
    return f"{ratio:.1f}x" if ratio >= 1 else f"{fmt_sig(ratio, 2)}x"


def where(scenario: str, study: str, source: str = "") -> str:
    """A study as the report names it: ``eight (Np=20), replaying IPOPT (IP)'s closed loop at its
    default options`` (what the source ran: :mod:`benchmarks.harness.replay`, whatever options the
    scenario gives that solver's own runs)."""
    text = scenario + (f" ({study})" if study else "")
    shown = f", replaying {display_name(source)}'s closed loop at its default options"
    return text + (shown if source else "")


def _failed_sources(run: Run, frame: pd.DataFrame) -> list[str]:
    """One bullet per scenario where a replay's source failed (its replayed runs have no steps),
    or where every run of the source solver at the scenario's options failed while its replayed
    loop, at its default options, ran: neither may read as a study of that solver that ran."""
    failed: dict[tuple[str, str], int] = {}
    for r in run.results.records:
        if r.run_status.startswith(REPLAY_FAILED):
            key = (r.key.scenario, r.run_status)
            failed[key] = failed.get(key, 0) + 1
    out = [
        f"- {scenario}: the replay source failed, so its {n} replayed runs have no steps "
        f"({escaped(status)})."
        for (scenario, status), n in failed.items()
    ]
    replayed = frame[frame["mode"] == REPLAY][["scenario", "source"]].drop_duplicates()
    for scenario, source in replayed.itertuples(index=False):
        if not source:  # replay set in a scenario file: the label does not name the source
            continue
        own = [r for r in run.results.records if r.key[::2] == (scenario, source)]
        if own and all(r.run_status != "done" for r in own):
            name = display_name(source)
            out.append(
                f"- {scenario}: every run of {name} at the scenario's options failed "
                f"({escaped(own[0].run_status)}); the closed loop replayed is {name}'s at its "
                "default options."
            )
    return out


def setup_name(solver: str, setup: str) -> str:
    return f"{display_name(solver)} {setup}"


def describe_equal_accuracy(ea: EqualAccuracy, base: str = BASE_SOLVER) -> str:
    """One sentence: the peer's fitted time at ``base``'s default's accuracy (its least accurate
    setup that reaches it) and its ratio to ``base``'s, with their intervals; or why there is
    none."""
    peer = display_name(ea.peer)
    if ea.s_star is None:
        return (
            f"{display_name(base)}'s default setup has no replayed median suboptimality here, so "
            f"{peer} has no equal-accuracy ratio"
        )
    if not ea.peer_ran:
        return f"{peer} has no replayed steps here"
    base_name = display_name(base)
    if not ea.reached:
        return (
            f"no setup of {peer} reaches {base_name}'s median suboptimality "
            f"{fmt_subopt(ea.s_star)} (its most accurate median: {fmt_subopt(ea.best_subopt)})"
        )
    assert ea.time_s is not None and ea.ratio is not None and ea.base_time_s is not None
    return (
        f"{peer} at {ea.setup} (median suboptimality {fmt_subopt(ea.subopt)}; {base_name}'s: "
        f"{fmt_subopt(ea.s_star)}) takes {fmt_ms_ci(ea.time_s, ea.time_ci, ' ms')} per step by "
        f"the monotone fit (its own median {fmt_ms(ea.measured_s)} ms), "
        f"{fmt_ratio_ci(ea.ratio, ea.ratio_ci)} {base_name}'s "
        f"{fmt_ms_ci(ea.base_time_s, ea.base_ci, ' ms')}"
    )


def describe_fastest(wp: pd.DataFrame, levels: tuple[float, ...] = ACCURACY_LEVELS) -> str:
    """The fastest setup at each accuracy level of one study by the fitted times, as one clause
    per level."""
    parts = []
    for level in levels:
        found = fastest_at(wp, level)
        if found is None:
            parts.append(f"at {level:.0e}, no setup")
        else:
            solver, at = found
            parts.append(
                f"at {level:.0e}, {setup_name(solver, at.setup)}, "
                f"{fmt_ms_ci(at.time_s, at.time_ci, ' ms')}"
            )
    return "; ".join(parts)


def _figure(name: str, caption: str, drawer: str, *args: object, **kw: object) -> Figure:
    return Figure(name, caption, drawer, tuple(args), dict(kw))


def _embed(fig: Figure, n: int) -> list[str]:
    return [f"![Figure {n}]({FIGURES_DIR}/{fig.name}.png)", "", f"*Figure {n}. {fig.caption}*", ""]


def _intro(frame: pd.DataFrame, errors: str = "RMS position errors") -> list[str]:
    return [
        TITLE,
        "",
        (
            "In closed loop each solver visits its own states, so step k of two solvers is two "
            "problems. Here every solver also solved the same recorded sequence of states and "
            "reference windows, taken from one solver's closed loop (*replay*), warm-started "
            "alike, with the same timer and reference solves; each solver ran at every rung of "
            "its own accuracy knob (a *setup*: the knob and its value, or `default`, the "
            "solver's own options). A point of the work-precision diagram is one setup: its "
            "median time per replayed step against its median suboptimality (J − J_ref) / J_ref "
            "against the tight IPOPT reference, with whiskers to the p95 of each. Closed loop "
            f"stays the measure of tracking: its panel plots each setup's {errors} against its "
            "median time. Brackets in the tables are 95% intervals, as in the summary "
            "(section 1)."
        ),
        "",
        "Rules, the same in every table, figure and ratio here:",
        "",
        *bullets(_rules()),
    ]


def _rules() -> list[str]:
    levels = ", ".join(f"{lv:.0e}" for lv in ACCURACY_LEVELS)
    return [
        (
            "A failed step counts as infinitely suboptimal, so a p95 (or a median) that reaches "
            "into failures reads ∞; the failure rate is printed beside each point and in the "
            "tables."
        ),
        (
            f"A suboptimality below {PRECISION_FLOOR:.0e}, or negative (the reference is no "
            "more accurate than that), counts and is drawn as that one floor (the along-run "
            "figure of section 5 has its own floor, for its own scale)."
        ),
        (
            "Times are the harness's wall clock around the solve call, over every step, failed "
            "ones with the time they took."
        ),
        (
            "Times are fitted monotone in accuracy, so that a setup timed lucky-low cannot win: "
            "per solver, an isotonic regression of log median time on its setups ordered by "
            "median suboptimality, time non-increasing as suboptimality grows (setups of equal "
            "suboptimality, at the floor, slower first; a setup whose median is ∞ left out). The ratio at equal "
            "accuracy: s* is RCPROP's default setup's median suboptimality on the replayed "
            "steps; a peer's time at s* is the fitted time at its least accurate setup whose "
            "median suboptimality is at most s*, and its ratio to RCPROP's default the same fit "
            "of its setups' ratios and of their interval ends. The fastest at a level is the "
            f"solver with the lowest fitted time there ({levels})."
        ),
        (
            "A performance profile counts a step as solved by a solver only where it succeeded "
            f"with suboptimality at most {PROFILE_THRESHOLD:.0e}."
        ),
    ]


def _ci(row: object, lo: str, hi: str):
    return interval_of(row._asdict(), lo, hi)  # type: ignore[attr-defined]


def _wp_table(title: str, wp: pd.DataFrame) -> list[str]:
    rows = [
        [
            display_name(r.solver),
            r.setup,
            fmt_ms_ci(r.time_median_s, _ci(r, "time_median_lo_s", "time_median_hi_s")),
            fmt_ms(r.time_fit_s),
            fmt_ms(r.time_p95_s),
            fmt_subopt(r.subopt_median),
            fmt_subopt(r.subopt_p95),
            fmt_pct(r.failure_rate),
            int(r.steps),
        ]
        for r in with_fit(wp).itertuples()
    ]
    header = ["solver", "setup", "median (ms)", "fitted (ms)", "p95 (ms)", "median subopt."]
    return md_table(title, [*header, "p95 subopt.", "failed", "steps"], rows)


def _cl_table(title: str, cl: pd.DataFrame, run: Run, scenario: str) -> list[str]:
    rms, ends = run.view(scenario).rms_columns(), closed_loop_cells(run, scenario)
    rows = [
        [
            display_name(r["solver"]),
            r["setup"],
            fmt_ms_ci(r["time_median_s"], interval_of(r, "time_median_lo_s", "time_median_hi_s")),
            *(f"{r[col]:.4f}" for col, _ in rms),
            *ends(r),
            int(r["steps"]),
        ]
        for r in cl.to_dict("records")
    ]
    header = ["solver", "setup", "median (ms)", *(name for _, name in rms)]
    return md_table(title, [*header, *CLOSED_LOOP_HEADER, "steps"], rows)


#: Said instead of a diagram, the equal-accuracy lines and a profile where no replayed step has a
#: finite suboptimality: every one of them places a setup by its accuracy.
NO_ACCURACY_AXIS = (
    "No replayed step here has a finite suboptimality (the sweep ran with `--no-suboptimality`, "
    "the scenario sets `suboptimality = false`, or every step failed), so there is no accuracy "
    "axis: no work-precision diagram, ratio at equal accuracy, fastest setup per accuracy level "
    "or performance profile; the table's times stand."
)


def _measured(wp: pd.DataFrame) -> bool:
    """Whether any setup of ``wp`` has a finite median or p95 suboptimality (a study whose steps
    all failed has only infinities; one without the reference only NaN)."""
    values = wp[["subopt_median", "subopt_p95"]].to_numpy(dtype=float)
    return bool(np.isfinite(values).any())


def section_precision(
    run: Run, first_figure: int = 1, threshold: float = PROFILE_THRESHOLD
) -> tuple[list[str], list[Figure]]:
    """The work-precision section and its figures (numbered from ``first_figure``); both empty
    when ``run`` has no replayed steps."""
    frame = precision_steps(run)
    failed = _failed_sources(run, frame)
    if not has_replay(frame):
        return ([TITLE, "", *failed, ""], []) if failed else ([], [])
    wp_all = work_precision(frame, run.summary)
    cl_all = closed_loop_points(frame, run.summary)
    order = run.solvers
    errors = "RMS position errors" if run.robot_only else "RMS errors of the tracked states"
    lines = _intro(frame, errors) + ([""] + failed if failed else [])
    figures: list[Figure] = []

    def add(fig: Figure) -> None:
        lines.extend(_embed(fig, first_figure + len(figures)))
        figures.append(fig)

    pairs = list(dict.fromkeys((k[0], k[1]) for k in studies(wp_all)))
    pairs += [p for p in dict.fromkeys((k[0], k[1]) for k in studies(cl_all)) if p not in pairs]
    for scenario, study in pairs:
        lines += [f"### {where(scenario, study)}", ""]
        for key in [k for k in studies(wp_all) if k[:2] == (scenario, study)]:
            wp = one_study(wp_all, key)
            name = where(*key)
            lines += _wp_table(
                f"Work-precision, {name}: per setup, over the replayed steps (fitted: the "
                "monotone fit of the rules above)",
                wp,
            )
            if not _measured(wp):
                lines += [NO_ACCURACY_AXIS, ""]
                continue
            peers = [s for s in order if s != BASE_SOLVER and (wp["solver"] == s).any()]
            if (wp["solver"] == BASE_SOLVER).any() and peers:
                lines += ["At equal accuracy:", ""]
                lines += [f"- {describe_equal_accuracy(equal_accuracy(wp, p))}." for p in peers]
                lines += [""]
            lines += [f"Fastest at each accuracy level: {describe_fastest(wp)}.", ""]
            add(
                _figure(
                    figure_name("work-precision", scenario, study, key[2]),
                    f"Work-precision, {name}: median time per step against median "
                    "suboptimality, one line per solver and knob through its rungs (values "
                    "printed), whiskers to the p95 of each, default setups ringed in black, "
                    f"failure rates printed where above zero; at or below {PRECISION_FLOOR:.0e} "
                    "on the floor line, failed steps (∞) in the band at the right.",
                    "work_precision_diagram",
                    wp,
                    order,
                    floor=PRECISION_FLOOR,
                )
            )
        cl = one_study(cl_all, (scenario, study, ""))
        if not cl.empty:
            name = where(scenario, study)
            view = run.view(scenario)
            errors = view.rms_errors
            title = f"Closed loop, {name}: {errors} per setup"
            lines += _cl_table(title, cl, run, scenario)
            points, failed = drawn(cl)  # a failed run (lost the track) is not drawn
            if view.rms_states and not points.empty:  # a model that tracks no state has no panel
                panels = "Mx (left) and My (right)" if view.is_robot else "(one panel each)"
                add(
                    _figure(
                        figure_name("closed-loop-rms", scenario, study),
                        f"Closed loop, {name}: {errors} {panels} against median time per step, "
                        f"one point per setup, default setups ringed.{failed}",
                        "closed_loop_panel",
                        points,
                        order,
                        **({} if view.is_robot else {"rms": view.rms_log_axes()}),
                    )
                )
    ratios = profile_ratios(frame, threshold)
    if len(ratios.columns) and not _measured(wp_all):
        lines += ["### Performance profile (Dolan and Moré, 2002)", "", NO_ACCURACY_AXIS, ""]
    elif len(ratios.columns):
        profile, figure = profile_section(ratios, threshold)
        lines += profile
        add(figure)
    return lines, figures
