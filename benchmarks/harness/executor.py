"""``nmpcbench list`` and ``nmpcbench run``: plan a sweep, run it, keep every finished run on disk."""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.harness.closed_loop import merge_trace, run_closed_loop
from benchmarks.store.provenance import blas_info, git_commit, machine, packages
from benchmarks.harness.reference import Reference, ReferencePool, References
from benchmarks.store.folder import ResultsDir
from benchmarks.store.schema import SCHEMA_VERSION
from benchmarks.harness.plan import DEFAULT_SOLVERS, RunSpec, plan
from scenarios import load, scenario_names
from solvers.base import available_solvers, non_default, solver_class
from solvers.errors import ConfigError, ResultsError
from solvers.problem import OCP

RESULTS_ROOT = Path("results")

#: The points the paper leaves open, and what this harness does (SPEC "choice" marks).
CHOICES: dict[str, dict[str, str]] = {
    "sampling_time": {
        "value": "T = 0.05 s (simulation), 0.07 s (robot scenarios)",
        "why": "not given for the simulations; 0.05 s reproduces Table 1's RMS",
    },
    "penalty_weight": {
        "value": "mu = 100 for all six limits",
        "why": "mu_i not given; closest to Table 2 for RCPROP at I_max = 20",
    },
    "penalised_stages": {
        "value": "k = 0..Np-1 (terminal state: terminal cost only)",
        "why": "eq. 16 as written; terminal_penalty = true is the variant",
    },
    "move_blocking": {
        "value": "inputs after Nc hold u_{Nc-1} (blocking = hold)",
        "why": "the paper does not say; 'zero' is the alternative",
    },
    "rcprop_Delta_0": {
        "value": "Delta_0 = 0.1 for every input, restarted every step",
        "why": "the paper does not give the initial step size",
    },
    "rcprop_first_step": {
        "value": "u - sign(g) Delta_0 from the warm start, no acceptance test",
        "why": "there is no previous point to compare with",
    },
    "rcprop_convergence": {
        "value": "max |g| <= delta",
        "why": "Algorithm 1 prints max(dH/du) <= delta",
    },
    "rcprop_budget": {
        "value": "I_max reached returns the lowest-cost accepted point; a normal "
        "outcome (budget_exhausted), not a failure",
        "why": "never return an unevaluated step",
    },
    "warm_start": {
        "value": "previous solution shifted by one stage, last input repeated; "
        "zeros at step 0; primal only, the same for every solver",
        "why": "the paper warm starts from prior inputs",
    },
    "failed_step": {
        "value": "a failed step applies the warm start's first input and counts as a "
        "failure; its time counts in the statistics",
        "why": "a failed solve is never a fast one",
    },
    "rms_samples": {
        "value": "every state the controller acted on, the initial state included",
        "why": "eq. 22 does not say which samples",
    },
    "heading_reference": {
        "value": "theta_d = atan2(yd', xd') unwrapped; omega_d its derivative",
        "why": "eq. 23 prints tan(yd'/xd') + k pi",
    },
    "robot_weights": {
        "value": "every solver gets the paper's RCPROP weights; "
        "eight_robot_paper_weights gives each method its own",
        "why": "a fair comparison solves one problem",
    },
    "active_set_hessian": {
        "value": "Gauss-Newton (custom hess_lag = lam_f J_r' J_r)",
        "why": "exact-Hessian sqpmethod diverged or threw from Np = 20-50",
    },
    "run_length": {"value": "one period P", "why": "the paper does not give the run length"},
}

TIMING = {
    "timer": "time.perf_counter_ns() around solver.solve(state, reference window, warm start) "
    "alone, the same for every solver; ratios use this wall time",
    "solver_time": "the solver's own t_wall_total (CasADi record_time) stored beside it",
    "gc": "garbage collection off inside the timed region",
    "blas_threads": "BLAS/OpenMP pools limited to 1 thread (threadpoolctl) for the whole sweep",
    "cold_step": "the first step (cold caches) is kept in every statistic and reported alone",
    "failed_steps": "failed steps count in the time statistics and in failures",
    "build_time": "building/compiling a solver is timed apart (build_time_s), never in a step",
    "suboptimality": "a tight IPOPT reference (tol 1e-10, best of warm and cold start) re-solves "
    "each step after its loop has finished, in worker processes that are idle while a loop is timed",
}


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("list", help="list scenarios and solvers")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", help="run scenarios in closed loop and write the results tables")
    p.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO",
        help="a scenario name (nmpcbench list) or a path to a .toml file",
    )
    p.add_argument(
        "--solver",
        action="append",
        metavar="NAME",
        help=f"a solver to run (repeatable; default: {', '.join(DEFAULT_SOLVERS)})",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="override or sweep a key: Np=6,20  rcprop.I_max=10,20  Np:Nc=6:3,20:10",
    )
    p.add_argument(
        "--out", metavar="DIR", help="results folder (default: a new one under results/)"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="with --out: finish an interrupted sweep, keeping every finished run",
    )
    p.add_argument(
        "--trace",
        action="store_true",
        help="also time every solver iteration, in a separate untimed-for-the-tables "
        "pass (fills iterations.csv time_s)",
    )
    p.add_argument(
        "--no-suboptimality",
        action="store_true",
        help="skip the tight IPOPT reference (faster long sweeps)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes for the reference solves, which run between timed loops, never "
        "during one (default: one per core; 1: in this process)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.set_defaults(func=cmd_run)


def cmd_list(args: argparse.Namespace) -> int:
    print("scenarios:")
    for name in scenario_names():
        sc = load(name)
        table = f"  (paper Table {sc.paper_table})" if sc.paper_table else ""
        print(f"  {name:28s} {sc.title}{table}")
    print("solvers:")
    for name in available_solvers():
        print(f"  {name:28s} {solver_class(name).__doc__.strip().splitlines()[0]}")
    return 0


def _out_dir(args: argparse.Namespace) -> ResultsDir:
    if args.resume:
        if not args.out:
            raise ConfigError("--resume needs --out DIR (the folder of the interrupted sweep)")
        rd = ResultsDir(args.out)
        rd.read_meta()  # raises when it is not a results folder
        return rd
    if args.out:
        out = Path(args.out)
        if out.exists() and any(out.iterdir()):
            raise ConfigError(
                f"--out {out} exists and is not empty: use --resume, or another --out"
            )
        return ResultsDir(out)
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = RESULTS_ROOT / stamp
    i = 1
    while out.exists():
        out, i = RESULTS_ROOT / f"{stamp}-{i}", i + 1
    return ResultsDir(out)


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _solvers_meta(runs: list[RunSpec], natives: dict[str, dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for r in runs:
        cls = solver_class(r.solver)
        entry = out.setdefault(
            r.solver,
            {
                "defaults": dict(cls.DEFAULTS),
                "notes": cls.NOTES,
                "options": {},
                "non_default": {},
                "native": {},
            },
        )
        entry["options"][r.settings] = r.options
        nd = non_default(r.solver, r.options)
        if nd:
            entry["non_default"][r.settings] = nd
        if r.solver in natives:
            entry["native"] = natives[r.solver]
    return out


def cmd_run(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    runs = plan(args.scenarios, args.solver, args.set)  # every check before anything is written
    rd = _out_dir(args)
    started = _now()
    if args.resume:
        meta = rd.read_meta()
        if meta.get("schema_version") != SCHEMA_VERSION:
            raise ResultsError(
                f"{rd.path}: schema version {meta.get('schema_version')} is not "
                f"{SCHEMA_VERSION}; start a new folder"
            )
    else:
        meta = {
            "schema_version": SCHEMA_VERSION,
            "command": args.argv,
            "invocations": [],
            "started": started,
        }
    done = rd.done_keys()
    planned = [dict(zip(("scenario", "settings", "solver"), r.key)) for r in runs]
    scen_meta: dict[str, dict[str, Any]] = meta.get("scenarios", {})
    for r in runs:
        scen_meta.setdefault(r.scenario.name, {})[r.settings] = r.scenario.as_dict()
    natives: dict[str, dict[str, Any]] = {}
    meta.update(
        {
            "planned": planned,
            "scenarios": scen_meta,
            "choices": CHOICES,
            "timing": TIMING,
            "machine": machine(),
            "packages": packages(),
            "git_commit": git_commit(),
            "finished": None,
            "complete": False,
            "solvers": _solvers_meta(runs, natives),
            "done": [p for p in planned if tuple(p.values()) in done],
        }
    )
    meta["invocations"].append({"command": args.argv, "started": started, "finished": None})
    rd.write_meta(meta)

    todo = [r for r in runs if r.key not in done]
    if args.resume:
        rd.rebuild()  # the tables again from runs/ alone: a kill may have torn the last append
        print(
            f"resuming {rd.path}: {len(runs) - len(todo)} of {len(runs)} runs already done",
            file=sys.stderr,
        )
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        meta["timing_blas"] = blas_info()
        _run_all(todo, rd, meta, natives, runs, args)
    meta["finished"] = _now()
    meta["invocations"][-1]["finished"] = meta["finished"]
    meta["complete"] = rd.done_keys() >= {r.key for r in runs}
    rd.write_meta(meta)
    summary = rd.write_summary()
    if not args.quiet:
        _print_summary(summary)
    print(f"results: {rd.path}")
    return 0


def _run_all(
    todo: list[RunSpec],
    rd: ResultsDir,
    meta: dict[str, Any],
    natives: dict[str, dict[str, Any]],
    runs: list[RunSpec],
    args: argparse.Namespace,
) -> None:
    from tqdm import tqdm

    ocps: dict[Any, tuple[OCP, float]] = {}
    refs: dict[Any, References] = {}
    wants_reference = not args.no_suboptimality and any(r.scenario.suboptimality for r in todo)
    pool = ReferencePool(args.jobs) if wants_reference and args.jobs > 1 else None
    total = sum(r.scenario.n_steps for r in todo)
    bar = tqdm(
        total=total,
        unit="step",
        disable=args.quiet or total == 0,
        file=sys.stderr,
        dynamic_ncols=True,
        mininterval=0.5,
    )
    index0 = len(rd.run_metas())
    try:
        for i, r in enumerate(todo):
            bar.set_description(f"{r.scenario.name} {r.settings} {r.solver}")
            spec = r.scenario.problem(r.solver)
            if spec not in ocps:
                t0 = time.perf_counter()
                ocps[spec] = (OCP(spec), time.perf_counter() - t0)
            ocp, problem_build_s = ocps[spec]
            reference = None
            if r.scenario.suboptimality and not args.no_suboptimality:
                if spec not in refs:
                    refs[spec] = pool.reference(spec) if pool else Reference(ocp)
                reference = refs[spec]
            out = run_closed_loop(
                r.scenario, r.solver, r.settings, ocp, reference, on_step=bar.update
            )
            natives[r.solver] = out.native_options
            if out.run_status != "done":
                tqdm.write(f"nmpcbench: warning: {r.key}: {out.run_status}", file=sys.stderr)
            if args.trace and out.run_status == "done":
                bar.set_description(f"{r.scenario.name} {r.settings} {r.solver} (trace)")
                traced = run_closed_loop(r.scenario, r.solver, r.settings, ocp, None, traced=True)
                out.iterations = merge_trace(out.iterations, traced.iterations)
            rd.write_run(
                {
                    "scenario": r.key[0],
                    "settings": r.key[1],
                    "solver": r.key[2],
                    "index": index0 + i,
                    "build_time_s": out.build_time_s,
                    "problem_build_s": problem_build_s,
                    "run_status": out.run_status,
                    "options": out.options,
                    "native_options": out.native_options,
                },
                out.steps,
                out.iterations,
            )
            meta["done"].append(dict(zip(("scenario", "settings", "solver"), r.key)))
            meta["solvers"] = _solvers_meta(runs, natives)
            rd.write_meta(meta)
    finally:
        bar.close()
        if pool is not None:
            pool.close()


def _print_summary(summary) -> None:
    from tabulate import tabulate

    if summary.empty:
        print("no runs finished")
        return
    cols = [
        "scenario",
        "settings",
        "solver",
        "steps",
        "failures",
        "time_median_s",
        "time_max_s",
        "ratio_mean",
        "ratio_max",
        "iterations_mean",
        "rms_x",
        "rms_y",
        "rms_theta",
        "subopt_median",
    ]
    t = summary[cols].copy()
    t["time_median_s"] = (t["time_median_s"] * 1e6).round(1)
    t["time_max_s"] = (t["time_max_s"] * 1e6).round(0)
    t = t.rename(columns={"time_median_s": "median_us", "time_max_s": "max_us"})
    print(tabulate(t, headers="keys", showindex=False, floatfmt=".4g"))
