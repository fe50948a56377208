"""``nmpcbench list`` and ``nmpcbench run``: the scenarios and solvers, and a sweep of closed loops.

``list`` loads no solver backend (what a backend needs is declared data, :mod:`solvers.plugins`);
``run`` imports the harness only when it runs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from benchmarks.cli.base import one_line
from benchmarks.cli.options import add_limits, add_timing, limits, timing
from solvers.errors import ConfigError

#: The columns of the summary that ``run`` prints at the end.
SUMMARY_PRINTED = [
    "scenario",
    "settings",
    "solver",
    "steps",
    "failures",
    "time_median_s",
    "time_max_s",
    "ratio_median",
    "ratio_median_lo",
    "ratio_median_hi",
    "iterations_mean",
    "rms_*",  # every tracked state's of the models run
    "subopt_median",
]


# -- list ------------------------------------------------------------------------------------------
def add_list(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("list", help="list scenarios and solvers")
    p.set_defaults(func=cmd_list)


def cmd_list(args: argparse.Namespace) -> int:
    from scenarios import load, scenario_names
    from solvers.plugins import unavailable
    from solvers.problem.library import available_models, model_class
    from solvers.registry import available_solvers, solver_class

    missing = []
    print("models:")
    for name in available_models():
        try:
            info = model_class(name).info
        except ConfigError as e:  # a broken third-party model hides no other one
            missing.append((name, str(e).removeprefix(f"model {name!r}: ")))
            continue
        print(f"  {name:28s} {info.description}")
        print(f"  {'':28s} nx={info.nx}, nu={info.nu}; references: {', '.join(info.references)}")
    print("scenarios:")
    for name in scenario_names():
        sc = load(name)
        table = f"  (paper Table {sc.paper_table})" if sc.paper_table else ""
        model = f"  [{sc.spec.model}]" if sc.spec.model != "robot" else ""
        print(f"  {name:28s} {sc.title}{table}{model}")
    print("solvers:")
    for name in available_solvers():
        try:
            cls = solver_class(name)
        except ConfigError as e:  # a broken third-party entry point hides no other solver
            missing.append((name, str(e).removeprefix(f"solver {name!r}: ")))
            continue
        info = cls.info
        print(f"  {name:28s} {info.description}")
        print(f"  {'':28s} options: " + ", ".join(f"{k}={v!r}" for k, v in info.defaults.items()))
        # declared data (solvers/plugins.py, probed by tests/test_probe.py): no probe here
        for what, why in unavailable(info):
            missing.append((f"{name}.{what}" if "=" in what else name, why))
    if missing:
        print("unavailable here:")
        for what, why in missing:
            print(f"  {what:28s} {one_line(why)}")
    return 0


# -- run -------------------------------------------------------------------------------------------
def add_run(sub: argparse._SubParsersAction) -> None:
    from benchmarks.harness.plan import DEFAULT_SOLVERS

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
        help=f"a solver (repeatable; default: {', '.join(DEFAULT_SOLVERS)})",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="override or sweep a key: Np=6,20  rcprop.I_max=10,20  Np:Nc=6:3,20:10",
    )
    p.add_argument(
        "--precision",
        action="store_true",
        help="a work-precision study: every solver over its accuracy ladder, on replayed states "
        "and in closed loop (docs/precision.md)",
    )
    p.add_argument(
        "--ladder",
        action="append",
        default=[],
        metavar="SOLVER.OPTION=V1,V2",
        help="with --precision: replace one knob of a solver's ladder, e.g. rcprop.I_max=1,5,20",
    )
    p.add_argument(
        "--replay-source",
        default="ipopt",
        metavar="SOLVER",
        help="with --precision: the solver whose closed loop is replayed (default: ipopt)",
    )
    p.add_argument(
        "--replay-only",
        action="store_true",
        help="with --precision: run the rungs on replayed states only, without a closed loop "
        "each (the closed-loop panel then shows the default setups)",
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
        help="skip the tight reference solves (faster long sweeps)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes for the reference solves, which run between timed loops, never "
        "during one (default: one per core if a problem has hard limits or Np > 20, where "
        "reference solves take milliseconds, else 1: in this process)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument(
        "--cluster",
        metavar="local:N",
        help="run the sweep's groups on a Dask cluster of N worker processes started here (needs "
        "nmpcbench[cluster]; README: three ways to run a sweep)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the sweep's groups on the workers of a running Dask scheduler, e.g. "
        "tcp://HOST:8786 (default: $NMPCBENCH_SCHEDULER; needs nmpcbench[cluster])",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check the whole sweep and print its runs; run nothing, write nothing",
    )
    add_limits(p)
    add_timing(p, "--rounds")
    p.set_defaults(func=cmd_run)


def _precision(args: argparse.Namespace):
    """The work-precision study ``--precision`` asks for (``--ladder``/``--replay-source``), or None."""
    from benchmarks.harness.plan import Precision, parse_ladder

    if not args.precision:
        if args.ladder or args.replay_source != "ipopt" or args.replay_only:
            raise ConfigError("--ladder, --replay-source and --replay-only need --precision")
        return None
    ladders: dict = {}
    for expr in args.ladder:
        solver, option, values = parse_ladder(expr)
        if option in ladders.get(solver, {}):
            raise ConfigError(f"--ladder {expr}: {solver}.{option} is given twice")
        ladders.setdefault(solver, {})[option] = values
    return Precision(args.replay_source, ladders, closed_loop=not args.replay_only)


def cmd_run(args: argparse.Namespace) -> int:
    from benchmarks.harness.executor import Executor
    from benchmarks.harness.plan import plan
    from benchmarks.store.opening import open_for_run
    from solvers.errors import ResultsError

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    cores = os.cpu_count() or 1
    if args.jobs is not None and args.jobs > cores:
        print(f"nmpcbench: note: --jobs {args.jobs} capped at the {cores} cores", file=sys.stderr)
        args.jobs = cores
    from benchmarks.harness.cluster import engine_of  # imports no Dask (Cluster.connect does)

    engine = engine_of(args.cluster, args.scheduler)
    runs = plan(args.scenarios, args.solver, args.set, limits(args), _precision(args))
    plan_timing = timing(args, args.rounds, "--rounds")
    if args.dry_run:
        for r in runs:
            print(f"{r.scenario.name}  {r.settings}  {r.solver}  ({r.scenario.n_steps} steps)")
        total = sum(r.scenario.n_steps for r in runs)
        print(
            f"plan: {len(runs)} runs, {total} closed-loop steps (dry run: nothing run or written)"
        )
        return 0
    cluster = None
    if engine is not None:  # started and every worker checked before anything is written
        from benchmarks.harness.cluster import Cluster

        cluster = Cluster.connect(engine)
    try:  # every check before anything is written; the folder holds its lock
        folder = open_for_run(args.out, resume=args.resume)
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    try:
        with Executor(
            reference=not args.no_suboptimality,
            jobs=args.jobs,
            trace=args.trace,
            progress=not args.quiet,
            rotate=True,
            cluster=cluster,
            timing=plan_timing,
        ) as ex:
            t0 = time.perf_counter()
            ex.run(runs, folder, command=args.argv, resume=args.resume)
            if cluster is not None and not args.quiet:
                print(cluster.note(ex.group_times, time.perf_counter() - t0), file=sys.stderr)
        summary = ex.summary
    except OSError as e:  # a full disk, a folder removed under the run: finished runs are kept
        where = f" {e.filename}" if e.filename else ""
        raise ResultsError(
            f"{folder.path}: writing{where} failed ({e.strerror or e}); every finished run is "
            "kept (use --resume)"
        ) from None
    finally:
        folder.release()
        if cluster is not None:
            cluster.close()
    if not args.quiet:
        _print_summary(summary)
    print(f"results: {folder.path}")
    return 0


def _print_summary(summary) -> None:
    from tabulate import tabulate

    if summary.empty:
        print("no runs finished")
        return
    from benchmarks.store.summary import tracked_in

    rms = [f"rms_{c}" for c in tracked_in(summary.columns)]  # eq. 22's, not the settled ones
    t = summary[[c for p in SUMMARY_PRINTED for c in (rms if p == "rms_*" else [p])]].copy()
    t["time_median_s"] = (t["time_median_s"] * 1e6).round(1)
    t["time_max_s"] = (t["time_max_s"] * 1e6).round(0)
    t["ratio_median"] = [
        f"{r:.4g} [{lo:.4g}, {hi:.4g}]"
        for r, lo, hi in zip(t["ratio_median"], t["ratio_median_lo"], t["ratio_median_hi"])
    ]
    t = t.drop(columns=["ratio_median_lo", "ratio_median_hi"])
    t = t.rename(
        columns={"time_median_s": "median_us", "time_max_s": "max_us", "ratio_median": "ratio 95%"}
    )
    print(tabulate(t, headers="keys", showindex=False, floatfmt=".4g"))
