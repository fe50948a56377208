"""The ``nmpcbench`` command line: every argument parser and the command each one runs.

``list`` and ``run`` (the harness), ``report``, ``measure``, ``check`` and ``baseline`` (the
regression check). Each command imports its stage only when it runs, so ``check`` and ``report``
never load CasADi or numba, and ``list`` loads no solver backend. Every
:class:`~solvers.errors.NmpcbenchError` ends the command with one line on stderr and exit status 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import time
import unicodedata
from pathlib import Path

from solvers.checks import CONTROL_CATEGORIES
from solvers.errors import ConfigError, NmpcbenchError

RESULTS_ROOT = Path("results")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other bad input
        self.exit(2, f"nmpcbench: error: {one_line(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="nmpcbench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    from benchmarks.harness.plan import DEFAULT_SOLVERS
    from benchmarks.regress import CHECK_DURATION_S, CHECK_REPEATS, CHECK_SCENARIOS, CHECK_SOLVERS
    from benchmarks.regress.baseline import BASELINE_PATH, MIN_FACTOR

    solvers_help = f"a solver (repeatable; default: {', '.join(DEFAULT_SOLVERS)})"

    p = sub.add_parser("list", help="list scenarios and solvers")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", help="run scenarios in closed loop and write the results tables")
    p.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO",
        help="a scenario name (nmpcbench list) or a path to a .toml file",
    )
    p.add_argument("--solver", action="append", metavar="NAME", help=solvers_help)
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
    _add_limits(p)
    _add_timing(p, "--rounds")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "report", help="write DIR/report.md, DIR/report.pdf and DIR/figures/ from a results folder"
    )
    p.add_argument("dir", metavar="DIR", help="a results folder (made by nmpcbench run --out DIR)")
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes drawing the figures (default: one per core; 1: in this process)",
    )
    p.add_argument(
        "--print-markdown",
        action="store_true",
        help="print the report's Markdown on stdout and write nothing (no figures, no PDF): "
        "seconds, for reading or diffing two reports",
    )
    p.add_argument(
        "--precision-from",
        metavar="PDIR",
        help="take the verdict's equal-accuracy lines from the work-precision study in PDIR "
        "(nmpcbench run --precision) of the same commit and machine",
    )
    p.set_defaults(func=cmd_report)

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
        help=f"timed solves of every step (default {CHECK_REPEATS}; the rounds of 'run')",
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
        help=f"a solver (repeatable; default: {', '.join(CHECK_SOLVERS)})",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    _add_limits(p)
    _add_timing(p, None)
    p.set_defaults(func=cmd_measure)

    p = sub.add_parser(
        "check", help="compare a measurement with the baseline; exit 1 on regression"
    )
    p.add_argument(
        "results",
        metavar="RESULTS",
        help="a measurement folder (nmpcbench measure) or a results folder",
    )
    p.add_argument(
        "--baseline",
        default=str(BASELINE_PATH),
        metavar="FILE",
        help="the baseline (default: benchmarks/baseline.json)",
    )
    p.add_argument("--all", action="store_true", help="also print the figures within their bands")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("baseline", help="write a baseline from measurements of an unchanged tree")
    p.add_argument(
        "measurements",
        nargs="+",
        metavar="MEASUREMENT",
        help="measurement folders (nmpcbench measure), ideally ten or more",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="the baseline file to write")
    p.add_argument(
        "--min-factor",
        type=float,
        default=MIN_FACTOR,
        help=f"narrowest timing band factor (default {MIN_FACTOR:g})",
    )
    p.set_defaults(func=cmd_baseline)
    return parser


def _add_limits(p: argparse.ArgumentParser) -> None:
    """The plan's size limits (a plan beyond one is taken for a typo and refused)."""
    from benchmarks.harness.plan import PlanLimits

    d = PlanLimits()
    p.add_argument(
        "--max-runs",
        type=int,
        default=d.max_runs,
        metavar="N",
        help=f"refuse a plan of more runs (default {d.max_runs})",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        default=d.max_steps,
        metavar="N",
        help=f"refuse a run of more closed-loop steps (default {d.max_steps})",
    )
    p.add_argument(
        "--max-horizon",
        type=int,
        default=d.max_horizon,
        metavar="N",
        help=f"refuse a prediction horizon Np above N (default {d.max_horizon})",
    )


def _add_timing(p: argparse.ArgumentParser, rounds: str | None) -> None:
    """How every step is timed (docs/timing.md); ``rounds``: the option of the round count."""
    from benchmarks.harness.timing import BLOCK, MAX_ROUNDS_DEFAULT, ROUNDS

    if rounds is not None:
        p.add_argument(
            rounds,
            type=int,
            default=ROUNDS,
            metavar="R",
            help=f"timed solves of every step, interleaved with the group's other runs "
            f"(default {ROUNDS}): the loop's own, then R - 1 re-solves; a step's time is the "
            "fastest",
        )
    p.add_argument(
        "--max-rounds",
        type=int,
        default=None,
        metavar="R",
        help=f"timed solves of a block at most, while none of them ran between two calm probe "
        f"readings (default {MAX_ROUNDS_DEFAULT})",
    )
    p.add_argument(
        "--block",
        type=int,
        default=BLOCK,
        metavar="N",
        help=f"steps of one run solved back to back before the next run's turn (default {BLOCK})",
    )
    p.add_argument(
        "--cpu",
        type=int,
        default=None,
        metavar="N",
        help="pin the command's process to CPU N (Linux), so that no timed loop changes core",
    )


def _timing(args: argparse.Namespace, rounds: int, what: str):
    """The checked timing plan of ``args``, this process pinned to ``--cpu`` if given."""
    from benchmarks.harness.timing import pin_cpu, timing_plan

    plan = timing_plan(rounds, args.block, args.max_rounds, what)
    if args.cpu is not None:
        pin_cpu(args.cpu)
    return plan


def _limits(args: argparse.Namespace):
    from benchmarks.harness.plan import PlanLimits

    for name in ("max_runs", "max_steps", "max_horizon"):
        if getattr(args, name) < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return PlanLimits(args.max_runs, args.max_steps, args.max_horizon)


def one_line(text: str) -> str:
    """``text`` with every control character and line separator escaped (``\\n``, ``\\x00``):
    a message echoes the user's input (an argument, a path, a value), and stays one line whatever
    that holds."""
    return "".join(
        c.encode("unicode_escape").decode() if unicodedata.category(c) in CONTROL_CATEGORIES else c
        for c in text
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    args.argv = ["nmpcbench", *argv]
    try:
        return int(args.func(args) or 0)
    except NmpcbenchError as e:
        print(f"nmpcbench: error: {one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("nmpcbench: interrupted; every finished run is kept (use --resume)", file=sys.stderr)
        return 130


# -- list and run ----------------------------------------------------------------------------------
def cmd_list(args: argparse.Namespace) -> int:
    from scenarios import load, scenario_names
    from solvers.plugins import unavailable
    from solvers.registry import available_solvers, solver_class

    print("scenarios:")
    for name in scenario_names():
        sc = load(name)
        table = f"  (paper Table {sc.paper_table})" if sc.paper_table else ""
        print(f"  {name:28s} {sc.title}{table}")
    print("solvers:")
    missing = []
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


def _out_folder(args: argparse.Namespace):
    """The results folder of ``run``, created if new and locked (the caller releases it): every
    check of ``--out`` is made before anything is written, and again under the lock."""
    from benchmarks.store import ResultsFolder

    if args.resume:
        if not args.out:
            raise ConfigError("--resume needs --out DIR (the folder of the interrupted sweep)")
        folder = ResultsFolder(args.out)
        folder.read_meta()  # raises when it is not a results folder
        folder.acquire()
        return folder
    if args.out is not None and not args.out.strip():
        raise ConfigError("--out needs a folder name, got an empty one")
    if args.out:
        out = Path(args.out)
        not_empty = ConfigError(
            f"--out {out} exists and is not empty: use --resume, or another --out"
        )
        folder = ResultsFolder(out)
        try:
            if out.exists() and not out.is_dir():
                raise ConfigError(f"--out {out} is not a folder")
            if not folder.is_empty():
                raise not_empty
        except OSError as e:
            raise ConfigError(f"--out {out}: cannot use it ({e.strerror or e})") from None
        _acquire(folder)  # created and locked first: of two fresh runs on it, one goes on
        if not folder.is_empty():
            folder.release()
            raise not_empty
        return folder
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out, i = RESULTS_ROOT / stamp, 1
    while True:
        try:
            out.mkdir(parents=True)
            break
        except FileExistsError:
            out, i = RESULTS_ROOT / f"{stamp}-{i}", i + 1
        except OSError as e:
            raise ConfigError(f"{out}: cannot create the results folder ({e.strerror})") from None
    folder = ResultsFolder(out)
    _acquire(folder)
    return folder


def _acquire(folder) -> None:
    try:
        folder.acquire()
    except ConfigError as e:
        raise ConfigError(f"--out {e}") from None


def _precision(args: argparse.Namespace):
    """The work-precision study ``--precision`` asks for (``--ladder``/``--replay-source``), or None."""
    from benchmarks.harness.plan import Precision, parse_ladder

    if not args.precision:
        if args.ladder or args.replay_source != "ipopt":
            raise ConfigError("--ladder and --replay-source need --precision")
        return None
    ladders: dict = {}
    for expr in args.ladder:
        solver, option, values = parse_ladder(expr)
        if option in ladders.get(solver, {}):
            raise ConfigError(f"--ladder {expr}: {solver}.{option} is given twice")
        ladders.setdefault(solver, {})[option] = values
    return Precision(args.replay_source, ladders)


def cmd_run(args: argparse.Namespace) -> int:
    from benchmarks.harness.executor import Executor
    from benchmarks.harness.plan import plan
    from solvers.errors import ResultsError

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    cores = os.cpu_count() or 1
    if args.jobs is not None and args.jobs > cores:
        print(f"nmpcbench: note: --jobs {args.jobs} capped at the {cores} cores", file=sys.stderr)
        args.jobs = cores
    from benchmarks.harness.cluster import engine_of  # imports no Dask (Cluster.connect does)

    engine = engine_of(args.cluster, args.scheduler)
    runs = plan(args.scenarios, args.solver, args.set, _limits(args), _precision(args))
    timing = _timing(args, args.rounds, "--rounds")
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
    try:
        folder = _out_folder(args)  # every check before anything is written; holds its lock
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
            timing=timing,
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
    "rms_x",
    "rms_y",
    "rms_theta",
    "subopt_median",
]


def _print_summary(summary) -> None:
    from tabulate import tabulate

    if summary.empty:
        print("no runs finished")
        return
    t = summary[SUMMARY_PRINTED].copy()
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


# -- report ----------------------------------------------------------------------------------------
def cmd_report(args: argparse.Namespace) -> int:
    from benchmarks.report import command  # Ctrl-C says what it means for a report

    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    return command(args)


# -- the regression check --------------------------------------------------------------------------
def cmd_measure(args: argparse.Namespace) -> int:
    from benchmarks.regress import CHECK_SCENARIOS, CHECK_SOLVERS
    from benchmarks.regress.measure import measure

    timing = _timing(args, args.repeats, "--repeats")
    out = measure(
        args.scenarios or list(CHECK_SCENARIOS),
        Path(args.out),
        timing=timing,
        duration=args.duration,
        solvers=args.solver or list(CHECK_SOLVERS),
        quiet=args.quiet,
        command=args.argv,
        limits=_limits(args),
    )
    print(f"measurement: {out}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from benchmarks.regress.baseline import _num, load_baseline
    from benchmarks.regress.check import collect, compare, machine_notes

    baseline = load_baseline(args.baseline)
    measured = collect(args.results)
    bad = compare(baseline, measured.values)
    for note in machine_notes(baseline, measured):
        print(f"note: {note}")
    if args.all:
        flagged = {b.key for b in bad}
        for entry in baseline["figures"]:
            key = (entry["scenario"], entry["settings"], entry["solver"], entry["figure"])
            if key not in flagged:
                new = measured.values.get(key, math.nan)
                print(f"ok: {' '.join(key)}: baseline {_num(entry['value']):.6g}, new {new:.6g}")
    for b in bad:
        print(f"REGRESSED {b.line()}")
    n = len(baseline["figures"])
    if bad:
        print(
            f"check: {len(bad)} of {n} figures out of band (baseline {args.baseline}); "
            "see docs/timing-check.md"
        )
        return 1
    print(f"check: all {n} figures within their bands (baseline {args.baseline})")
    return 0


def cmd_baseline(args: argparse.Namespace) -> int:
    from benchmarks.regress.baseline import make_baseline, print_spread
    from benchmarks.regress.check import collect
    from benchmarks.store import write_json

    runs = [collect(m) for m in args.measurements]
    data = make_baseline(runs, min_factor=args.min_factor, command=args.argv)
    write_json(Path(args.out), data)
    print_spread(data["figures"])
    wide = [f for f in data["figures"] if f["kind"] == "timing" and f["band"]["factor"] >= 3]
    for f in wide:
        print(
            f"warning: {f['scenario']} {f['solver']} {f['figure']}: band x/ "
            f"{f['band']['factor']:.3g} is too noisy to catch RCPROP 3x slower"
        )
    print(f"baseline: {args.out} ({len(data['figures'])} figures from {len(runs)} measurements)")
    return 0
