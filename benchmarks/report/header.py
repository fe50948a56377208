"""Section 1 of the report: the title, the run's provenance (run.json) and its completeness.

Completeness names everything a reader must know before trusting a figure: planned runs not on
disk, top-level tables that disagree with ``runs/``, the paper's solvers that did not run, runs that
did not end "done", and failed steps per run.
"""

from __future__ import annotations

import shlex

from benchmarks.report.fmt import NOT_RECORDED, bullets, fmt_sig, num
from benchmarks.report.model import Run
from benchmarks.report.names import PAPER_SOLVERS
from benchmarks.store.schema import KEY_COLUMNS, RUNS_DIR


def section_header(run: Run, generated: str) -> list[str]:
    """Title, the run's provenance (run.json) and what is missing from the folder."""
    meta = run.meta
    paper = run.paper["paper"]
    lines = [
        f"# NMPC solver benchmark: report of {run.name}",
        "",
        (
            f'Reproduction of {paper["authors"]}, "{paper["title"]}", {paper["venue"]}, '
            f"doi {paper['doi']}."
        ),
        "",
        "## 1. Run",
        "",
    ]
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
    return lines + bullets(items) + completeness(run)


def _command(command: list[str] | None) -> str:
    return f"`{shlex.join(command)}`" if command else NOT_RECORDED


def completeness(run: Run) -> list[str]:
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
    if absent:
        problems.append(
            "The paper's solvers absent from this run: "
            + ", ".join(absent)
            + "; their measured columns and ratios stay empty."
        )
    for scen in run.scenarios:
        if not run.ran(scen):
            problems.append(f"Scenario {scen} was planned but no run of it finished.")
    for r in run.results.records:
        if r.run_status != "done":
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
    lines = ["**Completeness.**", ""]
    if problems:
        return lines + bullets(problems)
    return lines + [
        f"Complete: every one of the {len(planned)} planned runs finished, with no failed step.",
        "",
    ]
