"""``nmpcbench measure``: the short measurement that ``nmpcbench check`` compares with a baseline.

A measurement folder (``--out DIR``) is an ordinary results folder (``nmpcbench report`` reads it)
with a ``measure.json`` beside its ``run.json``. It is made the way ``nmpcbench run`` makes one:
the check's scenarios with its solvers, the tight reference on (the deterministic figures: iteration
counts, success and convergence counts, RMS, suboptimality), and every step timed in interleaved
rounds (:mod:`benchmarks.harness.timing`: ``--repeats`` timed solves of every step, the solvers of
a scenario taking turns in blocks, a step's time the fastest of its solves). The reference solves
run after a group's timed rounds, never between two timed solves.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from benchmarks.harness.executor import Executor, now
from benchmarks.harness.plan import PlanLimits, plan
from benchmarks.harness.timing import TimingPlan
from benchmarks.regress import CHECK_DURATION_S, CHECK_REPEATS
from benchmarks.store import ResultsFolder, write_json
from benchmarks.store.provenance import git_commit, machine, packages
from benchmarks.store.schema import MEASURE_JSON, SCHEMA_VERSION
from solvers.errors import ConfigError


def measure(
    scenarios: list[str],
    out: Path,
    *,
    timing: TimingPlan | None = None,
    duration: float = CHECK_DURATION_S,
    solvers: list[str] | None = None,
    quiet: bool = True,
    jobs: int = 1,
    limits: PlanLimits = PlanLimits(),
    command: list[str] | None = None,
) -> Path:
    """Measure ``scenarios`` into the measurement folder ``out`` (default timing: ``CHECK_REPEATS``
    rounds).

    Raises:
        ConfigError: a bad scenario, solver or duration, or ``out`` exists and is not empty.
    """
    timing = timing if timing is not None else TimingPlan(rounds=CHECK_REPEATS)
    if duration <= 0:
        raise ConfigError(f"--duration must be > 0, got {duration}")
    runs = plan(scenarios, solvers, [f"duration={duration:g}"], limits)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"--out {out} exists and is not an empty folder")
    names = list(dict.fromkeys(r.solver for r in runs))
    started, t0 = now(), time.perf_counter()
    with Executor(jobs=jobs, timing=timing, rotate=True) as ex:
        ex.run(runs, ResultsFolder(out), command=command, reference=True)
    if not quiet:
        print(f"  measured {len(runs)} runs ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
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
            "repeats": timing.rounds,
            "block": timing.block,
            "machine": machine(),
            "packages": packages(),
            "git_commit": git_commit(),
        },
    )
    return out
