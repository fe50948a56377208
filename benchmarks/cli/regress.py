"""``nmpcbench measure``, ``check`` and ``baseline``: the timing-regression check
(docs/timing-check.md). ``check`` and ``baseline`` read folders only: no CasADi, no numba."""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmarks.cli.options import add_limits, add_timing, limits, timing


# -- measure ---------------------------------------------------------------------------------------
def add_measure(sub: argparse._SubParsersAction) -> None:
    from benchmarks.regress import CHECK_DURATION_S, CHECK_REPEATS, CHECK_SCENARIOS, CHECK_SOLVERS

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
    add_limits(p)
    add_timing(p, None)
    p.set_defaults(func=cmd_measure)


def cmd_measure(args: argparse.Namespace) -> int:
    from benchmarks.regress import CHECK_SCENARIOS, CHECK_SOLVERS
    from benchmarks.regress.measure import measure

    out = measure(
        args.scenarios or list(CHECK_SCENARIOS),
        Path(args.out),
        timing=timing(args, args.repeats, "--repeats"),
        duration=args.duration,
        solvers=args.solver or list(CHECK_SOLVERS),
        quiet=args.quiet,
        command=args.argv,
        limits=limits(args),
    )
    print(f"measurement: {out}")
    return 0


# -- check -----------------------------------------------------------------------------------------
def add_check(sub: argparse._SubParsersAction) -> None:
    from benchmarks.regress.baseline import BASELINE_PATH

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


def cmd_check(args: argparse.Namespace) -> int:
    from benchmarks.regress.baseline import load_baseline
    from benchmarks.regress.check import collect, evaluate

    baseline = load_baseline(args.baseline)
    outcome = evaluate(baseline, collect(args.results), args.baseline, show_all=args.all)
    for line in outcome.lines:
        print(line)
    return outcome.exit_status


# -- baseline --------------------------------------------------------------------------------------
def add_baseline(sub: argparse._SubParsersAction) -> None:
    from benchmarks.regress.baseline import MIN_FACTOR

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
