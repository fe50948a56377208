"""The report's hosts: where the runs ran (each run's mark records its group's host, CPU and worker).

A group (a scenario and settings with all of its solvers) runs in one process on one machine, so
every ratio is taken on one host; absolute times are not comparable across hosts. With one host
(in-process, or a local cluster) this is one line naming it. With several it is a table of
absolute times per host, a statement that only ratios are pooled across hosts, and a warning when
the CPU models differ.
"""

from __future__ import annotations

import numpy as np

from benchmarks.report.fmt import escaped, fmt_ms, md_table
from benchmarks.report.model import Run

UNKNOWN = "unknown"


def _workers(workers: set[str]) -> str:
    dask = sorted(w for w in workers if w != "in-process")
    if not dask:
        return "in-process"
    return f"{len(dask)} Dask worker{'s' if len(dask) > 1 else ''}" + (
        " and in-process" if len(dask) < len(workers) else ""
    )


def section_hosts(run: Run) -> list[str]:
    """One line naming the host; or, for runs on several hosts, times per host (Markdown)."""
    where = {r.key: r.where for r in run.results.records if r.where}  # failed groups: no where
    if not where:  # a folder written before marks recorded where they ran
        return []
    hosts: dict[str, dict[str, set[str]]] = {}
    for w in where.values():
        h = hosts.setdefault(w.get("host") or UNKNOWN, {"cpu": set(), "workers": set()})
        h["cpu"].add(w.get("cpu") or UNKNOWN)
        h["workers"].add(w.get("worker") or UNKNOWN)
    if len(hosts) == 1:
        ((name, h),) = hosts.items()
        cpu = escaped(", ".join(sorted(h["cpu"])))
        return [f"Host: every run on {escaped(name)} ({cpu}; {_workers(h['workers'])}).", ""]
    cpus = sorted({c for h in hosts.values() for c in h["cpu"]})
    lines = [
        "**Hosts.**",
        "",
        (
            f"The runs ran on {len(hosts)} hosts. Each ratio is taken within one group (a scenario "
            "and settings with all of its solvers, in one worker process), so ratios are pooled "
            "across hosts; absolute times are not, and the absolute times in the other tables of "
            "this report mix hosts: read them from the table below."
        ),
        "",
    ]
    if len(cpus) > 1:
        lines += [
            "CPU models are mixed ("
            + "; ".join(
                f"{escaped(c)}: {', '.join(escaped(n) for n, h in hosts.items() if c in h['cpu'])}"
                for c in cpus
            )
            + "): absolute times of different hosts do not compare.",
            "",
        ]
    summary = run.summary
    host_of = {k: w.get("host") or UNKNOWN for k, w in where.items()}
    rows = []
    for name, h in sorted(hosts.items()):
        cells = [escaped(name), escaped(", ".join(sorted(h["cpu"]))), _workers(h["workers"])]
        mine = summary[
            [
                host_of.get((s, st, so)) == name
                for s, st, so in zip(summary["scenario"], summary["settings"], summary["solver"])
            ]
        ]
        cells.append(str(len(mine)))
        for solver in run.solvers:
            t = mine.loc[mine["solver"] == solver, "time_median_s"].to_numpy(float)
            t = t[np.isfinite(t)]
            cells.append(fmt_ms(np.median(t)) if len(t) else "—")
        rows.append(cells)
    return lines + md_table(
        "Median time / step (ms) per host: the median over the host's runs of each run's median",
        ["host", "CPU", "workers", "runs", *run.solvers],
        rows,
    )
