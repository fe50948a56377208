"""Section 2 of the report: one line per claim of the paper, its words quoted, its own figure (from
its tables) and this run's, with whether the claim holds here.

The claims and how each kind is judged are declared in :file:`paper_figures.toml`. A speed claim is
judged by the 95% interval of the measured ratio against the range the paper's truncated whole
ratio stands for (:func:`speed_words`), never by one number; a ratio over failed steps decides
nothing.
Where the run has replayed (work-precision) steps, each speed claim also gets the ratio at equal
accuracy (:mod:`benchmarks.report.precision`) and each study the fastest setup at each accuracy
level; where it has none, the verdict says its ratios compare unequal accuracies.
"""

from __future__ import annotations

import math
from typing import Any

from benchmarks.report.fmt import (
    Interval,
    fmt_factor,
    fmt_ratio,
    fmt_ratio_ci,
    fmt_rms,
    num,
    truncated,
)
from benchmarks.report.model import INTERVAL_COLUMNS, Run
from benchmarks.report.names import BENCHMARKS, PAPER_SOLVERS, display_name, paper_name
from benchmarks.report.precision import (
    equal_accuracy,
    one_study,
    precision_steps,
    studies,
    work_precision,
)
from benchmarks.report.precision_section import TITLE, describe_equal_accuracy, describe_fastest
from benchmarks.report.precision_section import where as study_name
from benchmarks.store.schema import LOST_TRACK

_AXIS_UNIT = {"x": "m", "y": "m", "theta": "rad"}
_AXIS_SYM = {"x": "Mx", "y": "My", "theta": "Mθ"}

RMS = dict[str, float | None]  # axis -> RMS error (None: not measured)

UNEQUAL = (
    "This run has no replayed (work-precision) steps, so its ratios compare RCPROP stopped at its "
    "iteration budget with benchmarks run to their own tolerances: unequal accuracies."
)


def section_verdict(run: Run) -> list[str]:
    """One generated line per claim of the paper, its words quoted, the measured figure beside;
    for a run without a scenario of the paper's robot, one line saying so."""
    if not run.has_robot:
        return _no_robot_verdict(run)
    lines = [
        "## 2. Verdict",
        "",
        (
            "One line per claim of the paper: its words, the paper's figure (a truncated whole "
            "ratio N stands for [N, N+1)), this run's ratio with its 95% interval, and the "
            'verdict: "reproduced" (the interval overlaps the paper\'s range), "larger" or '
            '"smaller than the paper\'s" (with the factor), "contradicted" (RCPROP not faster), '
            'or "not decided" (no interval, or failed steps). An average claim is judged by the '
            "median ratio's interval; a max claim, one step, has none. The rules in full: the "
            "repository's `docs/report.md`."
        ),
        "",
    ]
    external = run.precision is not None
    source = run.precision if external else run
    wp = work_precision(precision_steps(source), source.summary)
    if wp.empty:
        lines += [UNEQUAL, ""]
    else:
        rules = (
            f"the report of the work-precision study {run.precision.path.name} (same commit and "
            "machine), which has its rules and figures"
            if external
            else f'"{TITLE.lstrip("# ")}"'
        )
        lines += [
            (
                "Under each average claim, the ratio at equal accuracy on replayed states: the "
                "benchmark's median time at the median suboptimality of RCPROP's default, from a "
                "fit of its setups' times monotone in accuracy, over RCPROP's, with the same fit "
                f"of the intervals (the rule and the figures: {rules})."
            ),
            "",
        ]
    for claim in run.paper["claims"]:
        lines.append("- " + verdict_line(run, claim, wp))
    lines.append("")
    for key in studies(wp):
        fastest = describe_fastest(one_study(wp, key))
        lines += [f"Fastest at each accuracy level, {study_name(*key)}: {fastest}.", ""]
    return lines


def _no_robot_verdict(run: Run) -> list[str]:
    """The verdict of a run of other models than the paper's robot: none of its claims is
    measured; where the run has replayed steps, the fastest setup at each accuracy level."""
    models = ", ".join(dict.fromkeys(run.view(s).model for s in run.scenarios)) or "none"
    lines = [
        "## 2. Verdict",
        "",
        (
            f"No scenario of this run is of the paper's robot (its models: {models}), so none of "
            "the paper's claims is measured here."
        ),
        "",
    ]
    wp = work_precision(precision_steps(run.precision or run), (run.precision or run).summary)
    for key in studies(wp):
        fastest = describe_fastest(one_study(wp, key))
        lines += [f"Fastest at each accuracy level, {study_name(*key)}: {fastest}.", ""]
    return lines


def verdict_line(run: Run, claim: dict[str, Any], wp: Any = None) -> str:
    """The verdict line of one claim of paper_figures.toml: label, quote, paper's and measured;
    for a speed claim, where ``wp`` (:func:`~benchmarks.report.precision.work_precision` of the
    run) has replayed steps of its scenarios, the ratio at equal accuracy beside it."""
    table = str(claim["table"])
    label = claim["label"]
    if claim["kind"] == "speed":
        label = f"{paper_name(claim['solver'])} / {paper_name('rcprop')} {label}"
    head = f'**Table {table}, {label}.** Paper: "{claim["quote"]}", {_paper_figure(run, claim)}.'
    scenarios = run.scenarios_of_table(table)
    if not scenarios:
        planned = ", ".join(run.paper["tables"][table]["scenarios"])
        return f"{head} Not measured: {planned} did not run."
    parts = []
    for scen in scenarios:
        settings = run.main_settings(scen)
        assert settings is not None  # scenarios_of_table keeps only scenarios that ran
        where = scen + ("" if settings == "default" else f" ({settings})")
        parts.append(f"Measured on {where}: {_measured(run, claim, scen, settings)}.")
    if _answers_equal_accuracy(claim) and wp is not None and not wp.empty:
        parts += [_equal_accuracy(wp, claim["solver"], scen) for scen in scenarios]
    return head + " " + " ".join(parts)


def _answers_equal_accuracy(claim: dict[str, Any]) -> bool:
    """Whether the equal-accuracy sentence answers ``claim``: it compares median times, so it
    stands under the claims judged by a median ratio (the average claims), once each, and not
    under a max claim."""
    return claim["kind"] == "speed" and claim.get("judged_by", claim["metric"]) == "ratio_median"


def _equal_accuracy(wp: Any, solver: str, scenario: str) -> str:
    """The equal-accuracy sentence(s) of one speed claim on one scenario's replayed studies."""
    keys = [k for k in studies(wp) if k[0] == scenario]
    if not keys:
        return f"No replayed steps of {scenario}: its ratio compares unequal accuracies."
    return " ".join(
        f"At equal accuracy on {study_name(*k)}: "
        f"{describe_equal_accuracy(equal_accuracy(one_study(wp, k), solver))}."
        for k in keys
    )


def _paper_figure(run: Run, claim: dict[str, Any]) -> str:
    """The paper's own figure for a claim, computed from its table like the measured one."""
    table = run.paper["tables"][str(claim["table"])]
    if claim["kind"] == "speed":
        col = claim["metric"].replace("ratio_", "time_") + "_s"
        exact = table[col][claim["solver"]] / table[col]["rcprop"]
        return f"printed {claim['paper']} ({exact:.1f} from its times)"
    rms = {s: {a: table[f"rms_{a}"][s] for a in _AXIS_UNIT} for s in PAPER_SOLVERS}
    text, _ = rms_judgement(claim, rms["rcprop"], {s: rms[s] for s in BENCHMARKS})
    return f"its tables give {text}"


def _measured(run: Run, claim: dict[str, Any], scenario: str, settings: str) -> str:
    if claim["kind"] == "speed":
        return _measured_speed(run, claim, scenario, settings)
    rc = run.row(scenario, settings, "rcprop")
    peers = {s: run.row(scenario, settings, s) for s in BENCHMARKS}
    peers = {s: p for s, p in peers.items() if p is not None}
    if rc is None or not peers:
        return "not measured (RCPROP and a benchmark must both run)"
    # a run that lost the track is a failed run: never the best benchmark, never RCPROP's figure
    lost = [s for s, p in peers.items() if p["run_status"] == LOST_TRACK]
    if rc["run_status"] == LOST_TRACK:
        return "does not hold: RCPROP lost the track"
    peers = {s: p for s, p in peers.items() if s not in lost}
    if not peers:
        return f"not measured (every benchmark lost the track: {', '.join(lost)})"

    def as_rms(row: dict[str, Any]) -> RMS:
        return {a: num(row[f"rms_{a}"]) for a in _AXIS_UNIT}

    text, verdict = rms_judgement(claim, as_rms(rc), {s: as_rms(p) for s, p in peers.items()})
    missing = [s for s in BENCHMARKS if s not in peers and s not in lost]
    if missing:
        text += f" ({', '.join(missing)} did not run)"
    if lost:
        text += f" ({', '.join(lost)} lost the track: left out)"
    return f"{text}: {verdict}"


def rms_judgement(claim: dict[str, Any], rc: RMS, peers: dict[str, RMS]) -> tuple[str, str]:
    """The figure a tracking claim is about, and whether it holds, for RCPROP against ``peers``."""
    kind = claim["kind"]
    axes = claim["axes"]

    def best(a: str) -> float:
        values = [v for p in peers.values() if (v := p[a]) is not None]
        return min(values) if values else math.nan

    def mine(a: str) -> float:
        v = rc[a]
        return math.nan if v is None else v

    if kind == "rms_close":
        diffs = {a: mine(a) - best(a) for a in axes}
        text = "RCPROP minus the best benchmark " + ", ".join(
            f"{_AXIS_SYM[a]} {diffs[a]:+.4f} {_AXIS_UNIT[a]}" for a in axes
        )
        tol = float(claim["tolerance"])
        if not all(d <= tol for d in diffs.values()):
            return text, f"does not hold (read as: at most {tol:g} higher)"
        if any(d > 0 for d in diffs.values()):
            return text, f"holds (read as: at most {tol:g} higher)"
        return text, "holds: RCPROP is not higher at all"
    if kind == "rms_better":
        text = (
            "RCPROP "
            + ", ".join(
                f"{_AXIS_SYM[a]} {fmt_rms(mine(a))} against {fmt_rms(best(a))} {_AXIS_UNIT[a]}"
                for a in axes
            )
            + " (best benchmark)"
        )
        return text, "holds" if all(mine(a) < best(a) for a in axes) else "does not hold"
    reductions: list[float] = []
    texts = []
    for name, p in peers.items():
        red = []
        for a in axes:
            theirs = p[a]
            r = 1 - mine(a) / theirs if theirs else math.nan
            reductions.append(r)
            red.append(f"{a} {-r * 100:+.1f}%")
        texts.append(f"against {display_name(name)}: {', '.join(red)}")
    text = "RCPROP's RMS " + "; ".join(texts)
    finite = [r for r in reductions if math.isfinite(r)]
    if kind == "rms_reduction":
        target = float(claim["paper"])
        if finite and min(finite) >= 0.8 * target:
            return text, f"holds (read as: every reduction at least {0.8 * target:.0%})"
        if finite and min(finite) > 0:
            return text, "RCPROP lower, by less than the paper's"
        return text, "does not hold"
    if kind != "rms_comparable":
        raise ValueError(f"paper_figures.toml: unknown claim kind {kind!r}")
    tol = float(claim["tolerance"])
    ok = bool(finite) and all(abs(r) <= tol for r in finite)
    return text, f"{'holds' if ok else 'does not hold'} (comparable read as: within {tol:.0%})"


#: How a verdict line names a ratio column.
_STATISTIC = {"ratio_mean": "mean", "ratio_median": "median", "ratio_max": "max"}


def speed_words(ci: Interval, paper: int) -> str:
    """The verdict on a speed claim printed ``paper`` (a truncated whole ratio: the range
    [paper, paper + 1)) from the 95% interval ``ci`` of the measured ratio.

    "contradicted" when the interval lies at or below 1; "reproduced" when it overlaps the range;
    "larger than the paper's" or "smaller than the paper's" when it lies above or below it, with
    the interval's midpoint over the range's nearest end; without an interval, not decided.
    """
    if ci is None:
        return "no interval: not decided"
    lo, hi = ci
    top = paper + 1
    if hi <= 1:
        return "contradicted: RCPROP is not faster"
    if lo < top and hi >= paper:
        return "reproduced"
    mid = (lo + hi) / 2
    if lo >= top:
        return f"larger than the paper's, {fmt_factor(mid / top)} the top of its range [{paper}, {top})"
    return (
        f"smaller than the paper's, {fmt_factor(mid / paper)} the bottom of its range "
        f"[{paper}, {top})"
    )


def _measured_speed(run: Run, claim: dict[str, Any], scenario: str, settings: str) -> str:
    solver = claim["solver"]
    rows = {s: run.row(scenario, settings, s) for s in ("rcprop", solver)}
    for s, row in rows.items():
        if row is None:
            return f"not measured ({s} did not run)"
    metric = claim["metric"]
    v = run.ratio(scenario, settings, solver, metric)
    if v is None:
        return "not measured (no times)"
    # the ratio whose interval judges the claim: its own, or the one paper_figures.toml names
    judge = claim.get("judged_by", metric)
    ci = run.interval(scenario, settings, solver, judge)
    if judge == metric:
        text = f"{truncated(v)} ({fmt_ratio(v) if ci is None else fmt_ratio_ci(v, ci)})"
    else:
        judged = run.ratio(scenario, settings, solver, judge)
        text = (
            f"{_STATISTIC.get(metric, metric)} {truncated(v)} ({fmt_ratio(v)}), judged by the "
            f"{_STATISTIC.get(judge, judge)} ratio "
            + (f"{fmt_ratio(judged)}×" if ci is None else fmt_ratio_ci(judged, ci))
        )
    ended = {s: row["run_status"] for s, row in rows.items()}  # type: ignore[index]
    lost = [display_name(s) for s, status in ended.items() if status == LOST_TRACK]
    if lost:  # a failed run's times are over the steps before it stopped
        return f"{text}: not decided, lost the track ({', '.join(lost)})"
    failed = {s: int(row["failures"]) for s, row in rows.items()}  # type: ignore[index]
    if any(failed.values()):
        # a failed solve is never counted as a fast one: a ratio over failed steps decides nothing
        which = ", ".join(f"{display_name(s)} {n}" for s, n in failed.items() if n)
        return f"{text}: not decided, failed steps ({which})"
    words = speed_words(ci, int(claim["paper"]))
    if judge not in INTERVAL_COLUMNS:
        words += f" (a {_STATISTIC.get(judge, judge)} ratio has no interval)"
    if metric == "ratio_max":
        words += _cold_max(run, scenario, settings, solver)
    return f"{text}: {words}"


def _warm_max(run: Run, scenario: str, settings: str, solver: str) -> float:
    """The largest step time of a run's closed loop after its first (cold) step, in s."""
    d = run.steps
    sel = (d["scenario"] == scenario) & (d["settings"] == settings) & (d["solver"] == solver)
    if "mode" in d:
        sel &= d["mode"] != "replay"
    t = d.loc[sel & (d["step"] > 0), "solve_time_s"].to_numpy(float)
    return float(t.max()) if len(t) else math.nan


def _cold_max(run: Run, scenario: str, settings: str, solver: str) -> str:
    """For a max claim: which of the two runs' maxima is its cold first step, and the max ratio
    over the warm steps (from the second on) beside it."""
    cold = []
    for s in (solver, "rcprop"):
        row = run.row(scenario, settings, s)
        if row is not None and float(row["time_cold_s"]) >= float(row["time_max_s"]):
            cold.append(display_name(s))
    warm = _warm_max(run, scenario, settings, solver) / _warm_max(run, scenario, settings, "rcprop")
    if not math.isfinite(warm):
        return ""
    if len(cold) == 2:
        which = "; both maxima are the runs' cold first steps"
    elif cold:
        which = f"; the max of {cold[0]} is its cold first step"
    else:
        which = "; neither max is a cold first step"
    return f"{which}, and over the warm steps (the second on) the max ratio is {fmt_ratio(warm)}"
