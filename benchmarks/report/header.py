"""The report's title, and its last section: the run's provenance (run.json), its measurement and
its completeness (the summary, section 1, lists what is missing).

The measurement says how each step was timed (run.json's ``timing`` entries ``rounds``, ``block``,
``probe`` and ``interval``), how noisy the runs were (``noise_rel`` and ``disturbed_share`` of
summary.csv) and warns where a run's ratios should not be trusted: more than
:data:`DISTURBED_WARN` of its steps without a solve in a calm spell of the machine, or a re-solved
step whose input differs from the closed loop's by more than :data:`RESOLVE_WARN`. Completeness names everything a
reader must know before trusting a figure: planned runs not on disk, top-level tables that disagree
with ``runs/``, the paper's solvers that did not run, runs that did not end "done", and failed steps
per run.
"""

from __future__ import annotations

import shlex

from benchmarks.report.fmt import NOT_RECORDED, bullets, escaped, fmt_pct, fmt_sig, num
from benchmarks.report.model import Run
from benchmarks.report.names import PAPER_SOLVERS
from benchmarks.store.schema import KEY_COLUMNS, LOST_TRACK, RUN_DONE, RUNS_DIR

#: A run more of whose steps than this had no solve between two calm readings of the machine's probe
#: is flagged: its fastest solves may all be disturbed ones (pyperf warns at 10% noise alike).
DISTURBED_WARN = 0.10
#: A re-solved step whose input differs from the closed loop's by more than this (the largest
#: absolute difference of any input) was another computation than the one assessed.
RESOLVE_WARN = 1e-6
#: The entries of run.json's ``timing`` that describe the repeated measurement, in print order.
MEASUREMENT_KEYS = ("rounds", "block", "probe", "interval")


#: The run section's heading: the last of the report (the summary comes first).
RUN_TITLE = "## 7. Run"


def section_title(run: Run) -> list[str]:
    """The report's title and the paper it reproduces."""
    paper = run.paper["paper"]
    return [
        f"# NMPC solver benchmark: report of {run.name}",
        "",
        (
            f'Reproduction of {paper["authors"]}, "{paper["title"]}", {paper["venue"]}, '
            f"doi {paper['doi']}."
        ),
        "",
    ]


def section_run(run: Run, generated: str) -> list[str]:
    """The run's provenance (run.json), how it was measured and whether it is complete."""
    meta = run.meta
    lines = [RUN_TITLE, ""]
    machine = meta.machine
    mem = num(machine["memory_gib"])  # NaN where the OS does not tell
    cores = machine["cores"]  # None where the OS does not tell
    items = [
        f"Report generated: {generated}",
        f"Run started: {meta.started}; finished: {meta.finished or 'not finished'}",
        (
            f"Machine: {machine['cpu']}, {cores if cores is not None else '? '} cores, "
            f"{fmt_sig(mem) + ' GiB' if mem is not None else 'memory ' + NOT_RECORDED}"
        ),
        f"OS: {machine['os']}",
        f"Python: {machine['python']}",
        "Packages: " + ", ".join(f"{k} {v}" for k, v in meta.packages.items()),
        f"Git commit: {meta.git_commit}",
        f"Command: {_command(meta.command)}",
    ]
    if len(meta.invocations) > 1:
        for k, inv in enumerate(meta.invocations, 1):
            items.append(
                f"Invocation {k}: {_command(inv['command'])} ({inv['started']} to "
                f"{inv['finished'] or 'interrupted'})"
            )
    return lines + bullets(items) + measurement(run) + completeness(run)


def _command(command: list[str] | None) -> str:
    return f"`{shlex.join(command)}`" if command else NOT_RECORDED


def _run_name(row: dict) -> str:
    return "/".join(str(row[c]) for c in KEY_COLUMNS)


def _column(run: Run, name: str) -> list[tuple[float, dict]]:
    """The finite values of summary column ``name`` with their rows (none: the column is absent
    or empty, as in a folder whose steps were timed once)."""
    out = []
    for row in run.summary.to_dict("records"):
        v = num(row.get(name))
        if v is not None:
            out.append((v, row))
    return out


def measurement(run: Run) -> list[str]:
    """How the steps were timed and how noisy the runs were, with a warning line for each reason
    not to trust a run's ratios: disturbed steps above :data:`DISTURBED_WARN`, a re-solve above
    :data:`RESOLVE_WARN`."""
    timing = run.meta.timing
    items = [f"Timing, {k}: {escaped(timing[k])}" for k in MEASUREMENT_KEYS if timing.get(k)]
    rounds = [v for v, _ in _column(run, "rounds")]
    if rounds:
        lo, hi = min(rounds), max(rounds)
        each = f"{lo:.3g}" if lo == hi else f"{lo:.3g} to {hi:.3g}"
        items.append(f"Timed solves of a step (mean per run): {each}")
    else:
        items.append("Timed solves of a step: not recorded (no interval)")
    noise = _column(run, "noise_rel")
    if noise:
        lo, hi = min(v for v, _ in noise), max(v for v, _ in noise)
        items.append(
            f"Measurement noise: {fmt_pct(lo)} to {fmt_pct(hi)} over {len(noise)} runs (each "
            "run's median over steps of the relative spread, 1.4826 MAD / median, of a step's "
            "repeated identical solves; a step's time is the fastest of them)"
        )
    else:
        items.append("Measurement noise: not recorded (no interval)")
    disturbed = _column(run, "disturbed_share")
    if disturbed:
        worst = max(v for v, _ in disturbed)
        items.append(
            f"Steps without an undisturbed solve: at most {fmt_pct(worst)} of a run's steps "
            f"(over {len(disturbed)} runs)"
        )
    lines = ["**Measurement.**", "", *bullets(items)]
    warnings = noise_warnings(run)
    if warnings:
        lines += ["The summary's warnings about this measurement: section 1.", ""]
    return lines


def noise_warnings(run: Run) -> list[str]:
    """A warning for each reason not to trust a run's ratios: disturbed steps above
    :data:`DISTURBED_WARN`, a re-solve above :data:`RESOLVE_WARN`."""
    out = []
    flagged = [(v, r) for v, r in _column(run, "disturbed_share") if v > DISTURBED_WARN]
    if flagged:
        runs = ", ".join(f"{_run_name(r)} ({fmt_pct(v)})" for v, r in flagged)
        plural = "s" if len(flagged) > 1 else ""
        out.append(
            f"**Warning: more than {fmt_pct(DISTURBED_WARN)} of the steps without an undisturbed "
            f"solve** in {len(flagged)} run{plural}: {runs}. The machine stayed disturbed through "
            "every round of those blocks; their times and ratios should not be trusted: rerun "
            "them on a quieter machine, or with a larger --max-rounds."
        )
    moved = [(v, r) for v, r in _column(run, "resolve_max_du") if v > RESOLVE_WARN]
    if moved:
        runs = ", ".join(f"{_run_name(r)} ({fmt_sig(v, 2)})" for v, r in moved)
        out.append(
            "**Warning: re-solved steps differ from the closed loop's** by more than "
            f"{RESOLVE_WARN:g} in an input, in {runs}: what was re-timed was not what the closed "
            "loop solved."
        )
    return out


def completeness(run: Run) -> list[str]:
    """The run section's completeness: the count of finished runs, or where the summary lists
    what is missing."""
    planned = run.meta.planned
    lines = ["**Completeness.**", ""]
    if completeness_problems(run):
        return lines + ["Incomplete or with failed steps: the list is in section 1.", ""]
    return lines + [
        f"Complete: every one of the {len(planned)} planned runs finished, with no failed step.",
        "",
    ]


def completeness_problems(run: Run) -> list[str]:
    """What is missing: unfinished runs, disagreeing tables, absent solvers, failed steps, runs."""
    meta = run.meta
    planned = meta.planned
    on_disk = {r.key for r in run.results.records}
    missing_runs = [k for k in planned if k not in on_disk]
    problems: list[str] = []
    if not meta.complete or missing_runs:
        text = (
            f"Unfinished sweep: {len(planned) - len(missing_runs)} of {len(planned)} planned runs "
            "are on disk"
        )
        if missing_runs:
            text += "; missing: " + ", ".join("/".join(k) for k in missing_runs)
        else:
            text += " (run.json is not marked complete)"
        problems.append(text + ". Resume the sweep with its command and `--resume`.")
    if run.results.problems:
        problems.append(
            f"Tables that disagree with {RUNS_DIR}/ (this report reads {RUNS_DIR}/ alone): "
            + "; ".join(run.results.problems)
            + "."
        )
    absent = [s for s in PAPER_SOLVERS if s not in run.solvers]
    if absent and run.has_robot:  # the paper's tables' columns
        problems.append(
            "The paper's solvers absent from this run: "
            + ", ".join(absent)
            + "; their measured columns and ratios stay empty."
        )
    for scen in run.scenarios:
        if not run.ran(scen):
            problems.append(f"Scenario {scen} was planned but no run of it finished.")
    for r in run.results.records:
        if r.run_status == LOST_TRACK:
            bounds = ", ".join(f"{s} {b:g}" for s, b in r.tracking.lost_track.items())
            problems.append(
                f"Run {'/'.join(r.key)} lost the track (status {LOST_TRACK}): its tracking error "
                f"passed the scenario's bound (lost_track: {bounds}) at its last step, where it "
                "stopped; a failed run."
            )
        elif r.run_status != RUN_DONE:
            problems.append(f"Run {'/'.join(r.key)} ended with status {r.run_status}.")
    steps = run.steps
    counts = steps.groupby(KEY_COLUMNS, sort=False).size()
    failed = steps[~steps["success"].astype(bool)]  # (an empty table's column is not bool)
    for key, d in failed.groupby(KEY_COLUMNS, sort=False):
        scen, sett, solver = key
        statuses = ", ".join(f"{k} {v}" for k, v in d["status"].value_counts().sort_index().items())
        problems.append(
            f"Failed steps: {solver} on {scen}/{sett}: {len(d)} of {counts[key]} ({statuses}); "
            "they keep their measured time in every statistic."
        )
    return problems
