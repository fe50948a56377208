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

import argparse
import datetime as dt
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.harness.closed_loop import run_closed_loop
from benchmarks.harness.executor import CHOICES, TIMING
from benchmarks.store.provenance import blas_info, git_commit, machine, packages
from benchmarks.harness.reference import Reference
from benchmarks.store.folder import ResultsDir, write_json
from benchmarks.store.schema import SCHEMA_VERSION
from benchmarks.harness.plan import DEFAULT_SOLVERS, RunSpec, plan
from solvers.base import non_default, solver_class
from solvers.errors import ConfigError
from solvers.problem import OCP

MEASURE_JSON = "measure.json"
DETERMINISTIC_DIR = "deterministic"
TIMING_PREFIX = "timing-"

#: The scenarios of the check: the paper's two simulation tables (unconstrained and penalised).
CHECK_SCENARIOS = ("eight", "eight_constrained")
#: Seconds of each scenario per repeat: 120 steps at T = 0.05 s, the start-up transient included.
CHECK_DURATION_S = 6.0
#: Timing repeats; the check takes the median of the per-repeat ratios.
CHECK_REPEATS = 9


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("measure", help="the short repeated measurement compared by 'check'")
    p.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help=f"scenarios (default: {' '.join(CHECK_SCENARIOS)})",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="measurement folder (must not exist or be empty)",
    )
    p.add_argument(
        "--repeats",
        type=int,
        default=CHECK_REPEATS,
        help=f"timing repeats (default {CHECK_REPEATS})",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=CHECK_DURATION_S,
        help=f"seconds of each scenario per repeat (default {CHECK_DURATION_S:g})",
    )
    p.add_argument(
        "--solver",
        action="append",
        metavar="NAME",
        help=f"a solver (repeatable; default: {', '.join(DEFAULT_SOLVERS)})",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_measure)


def cmd_measure(args: argparse.Namespace) -> int:
    out = measure(
        args.scenarios or list(CHECK_SCENARIOS),
        Path(args.out),
        repeats=args.repeats,
        duration=args.duration,
        solvers=args.solver,
        quiet=args.quiet,
        command=getattr(args, "argv", None),
    )
    print(f"measurement: {out}")
    return 0


def rotated(names: list[str], k: int) -> list[str]:
    """``names`` rotated left by ``k``: the solver order of repeat ``k``."""
    k %= len(names)
    return names[k:] + names[:k]


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def measure(
    scenarios: list[str],
    out: Path,
    *,
    repeats: int = CHECK_REPEATS,
    duration: float = CHECK_DURATION_S,
    solvers: list[str] | None = None,
    quiet: bool = True,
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
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"--out {out} exists and is not empty")
    runs = plan(scenarios, solvers, [f"duration={duration:g}"])
    names = list(dict.fromkeys(r.solver for r in runs))
    started, t0 = _now(), time.perf_counter()
    ocps: dict[Any, OCP] = {}
    refs: dict[Any, Reference] = {}
    by_key = {r.key: r for r in runs}
    groups = list(dict.fromkeys((r.scenario.name, r.settings) for r in runs))
    orders: list[list[str]] = []

    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        blas = blas_info()
        for label, k in [(DETERMINISTIC_DIR, 0)] + [
            (f"{TIMING_PREFIX}{i:02d}", i) for i in range(1, repeats + 1)
        ]:
            order = rotated(names, k)
            orders.append(order)
            todo = [by_key[(s, st, n)] for s, st in groups for n in order]
            rd = ResultsDir(out / label)
            _write_folder(rd, todo, ocps, refs if k == 0 else None, blas, command)
            if not quiet:
                print(
                    f"  {label}: {', '.join(order)} ({time.perf_counter() - t0:.1f} s)",
                    file=sys.stderr,
                )
    write_json(
        out / MEASURE_JSON,
        {
            "kind": "nmpcbench-measure",
            "schema_version": SCHEMA_VERSION,
            "command": command,
            "started": started,
            "finished": _now(),
            "elapsed_s": round(time.perf_counter() - t0, 3),
            "scenarios": list(scenarios),
            "settings": runs[0].settings,
            "duration_s": duration,
            "solvers": names,
            "repeats": repeats,
            "deterministic": DETERMINISTIC_DIR,
            "timing": [f"{TIMING_PREFIX}{i:02d}" for i in range(1, repeats + 1)],
            "orders": {
                "deterministic": orders[0],
                **{f"{TIMING_PREFIX}{i:02d}": o for i, o in enumerate(orders[1:], 1)},
            },
            "machine": machine(),
            "packages": packages(),
            "git_commit": git_commit(),
            "timing_blas": blas,
        },
    )
    return out


def _write_folder(
    rd: ResultsDir,
    todo: list[RunSpec],
    ocps: dict[Any, OCP],
    refs: dict[Any, Reference] | None,
    blas: list[dict[str, Any]],
    command: list[str] | None,
) -> None:
    """One results folder: every run of ``todo`` in order, written as ``nmpcbench run`` writes it."""
    started = _now()
    planned = [dict(zip(("scenario", "settings", "solver"), r.key)) for r in todo]
    solvers_meta: dict[str, Any] = {}
    for r in todo:
        entry = solvers_meta.setdefault(
            r.solver, {"notes": solver_class(r.solver).NOTES, "options": {}, "non_default": {}}
        )
        entry["options"][r.settings] = r.options
        entry["non_default"][r.settings] = non_default(r.solver, r.options)
    meta = {
        "schema_version": SCHEMA_VERSION,
        "command": command,
        "invocations": [{"command": command, "started": started, "finished": None}],
        "started": started,
        "finished": None,
        "complete": False,
        "planned": planned,
        "done": [],
        "scenarios": {r.scenario.name: {r.settings: r.scenario.as_dict()} for r in todo},
        "solvers": solvers_meta,
        "choices": CHOICES,
        "timing": {
            **TIMING,
            "suboptimality": TIMING["suboptimality"]
            if refs is not None
            else "off in this folder (a timing repeat of nmpcbench measure)",
        },
        "machine": machine(),
        "packages": packages(),
        "git_commit": git_commit(),
        "timing_blas": blas,
    }
    rd.write_meta(meta)
    for i, r in enumerate(todo):
        spec = r.scenario.problem(r.solver)
        if spec not in ocps:
            ocps[spec] = OCP(spec)
        reference = None
        if refs is not None and r.scenario.suboptimality:
            if spec not in refs:
                refs[spec] = Reference(ocps[spec])
            reference = refs[spec]
        res = run_closed_loop(r.scenario, r.solver, r.settings, ocps[spec], reference)
        rd.write_run(
            {
                "scenario": r.key[0],
                "settings": r.key[1],
                "solver": r.key[2],
                "index": i,
                "build_time_s": res.build_time_s,
                "run_status": res.run_status,
                "options": res.options,
                "native_options": res.native_options,
            },
            res.steps,
            res.iterations,
        )
        meta["done"].append(planned[i])
    meta["finished"] = _now()
    meta["invocations"][-1]["finished"] = meta["finished"]
    meta["complete"] = True
    rd.write_meta(meta)
    rd.rebuild()
