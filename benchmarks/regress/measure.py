"""``nmpcbench measure``: the short, repeated measurement that ``nmpcbench check`` compares.

A measurement folder (``--out DIR``) holds ordinary results folders (each readable by
``nmpcbench report``) and a ``measure.json`` describing them:

- ``deterministic/``: one closed loop per (scenario, solver) with the tight IPOPT reference on; its
  iteration counts, success and convergence counts, RMS and suboptimality are the deterministic
  figures;
- ``timing-01/`` .. ``timing-R/``: the same loops again, reference off (nothing but the loop runs
  between two timed solves), one folder per repeat. Within a repeat the solvers of each scenario run
  back to back, in an order rotated by one every repeat, so that a slow spell of the machine (another
  job, a frequency change) falls on every solver alike. ``nmpcbench check`` takes each step's best
  time over the repeats and the ratios of those to RCPROP's.

Everything runs in one process with BLAS/OpenMP pools at one thread, as ``nmpcbench run`` does.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from benchmarks.harness.executor import Executor, now
from benchmarks.harness.plan import PlanLimits, plan
from benchmarks.regress import CHECK_DURATION_S, CHECK_REPEATS
from benchmarks.store import ResultsFolder, write_json
from benchmarks.store.provenance import blas_info, git_commit, machine, packages
from benchmarks.store.schema import DETERMINISTIC_DIR, MEASURE_JSON, SCHEMA_VERSION, TIMING_PREFIX
from solvers.errors import ConfigError


def rotated(names: list[str], k: int) -> list[str]:
    """``names`` rotated left by ``k``: the solver order of repeat ``k``."""
    k %= len(names)
    return names[k:] + names[:k]


def measure(
    scenarios: list[str],
    out: Path,
    *,
    repeats: int = CHECK_REPEATS,
    duration: float = CHECK_DURATION_S,
    solvers: list[str] | None = None,
    quiet: bool = True,
    jobs: int = 1,
    limits: PlanLimits = PlanLimits(),
    command: list[str] | None = None,
) -> Path:
    """Run the deterministic pass and ``repeats`` timing repeats into the measurement folder ``out``.

    Raises:
        ConfigError: a bad scenario, solver or count, or ``out`` exists and is not empty.
    """
    if repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    if duration <= 0:
        raise ConfigError(f"--duration must be > 0, got {duration}")
    runs = plan(scenarios, solvers, [f"duration={duration:g}"], limits)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"--out {out} exists and is not an empty folder")
    names = list(dict.fromkeys(r.solver for r in runs))
    started, t0 = now(), time.perf_counter()
    by_key = {r.key: r for r in runs}
    groups = list(dict.fromkeys((r.scenario.name, r.settings) for r in runs))
    labels = [DETERMINISTIC_DIR] + [f"{TIMING_PREFIX}{i:02d}" for i in range(1, repeats + 1)]
    orders = {label: rotated(names, k) for k, label in enumerate(labels)}
    with Executor(jobs=jobs) as ex:  # one executor: the problems are built once for every folder
        for label, order in orders.items():
            todo = [by_key[(s, st, n)] for s, st in groups for n in order]
            ex.run(
                todo,
                ResultsFolder(out / label),
                command=command,
                reference=label == DETERMINISTIC_DIR,
            )
            if not quiet:
                print(
                    f"  {label}: {', '.join(order)} ({time.perf_counter() - t0:.1f} s)",
                    file=sys.stderr,
                )
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        blas = blas_info()
    write_json(
        out / MEASURE_JSON,
        {
            "kind": "nmpcbench-measure",
            "schema_version": SCHEMA_VERSION,
            "command": command,
            "started": started,
            "finished": now(),
            "elapsed_s": round(time.perf_counter() - t0, 3),
            "scenarios": list(scenarios),
            "settings": runs[0].settings,
            "duration_s": duration,
            "solvers": names,
            "repeats": repeats,
            "deterministic": DETERMINISTIC_DIR,
            "timing": labels[1:],
            "orders": orders,
            "machine": machine(),
            "packages": packages(),
            "git_commit": git_commit(),
            "timing_blas": blas,
        },
    )
    return out
