"""``nmpcbench report``: the Markdown, the PDF and the figures of one results folder."""

from __future__ import annotations

import argparse
import os

from solvers.errors import ConfigError


def add_report(sub: argparse._SubParsersAction) -> None:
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


def cmd_report(args: argparse.Namespace) -> int:
    from benchmarks.report import command  # Ctrl-C says what it means for a report

    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    return command(args)
