"""The ``nmpcbench`` command line: ``list``, ``run``, and the commands of the modules below.

Every :class:`~solvers.errors.NmpcbenchError` ends the command with one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from solvers.errors import NmpcbenchError

#: Modules that contribute a subcommand through ``add_command(subparsers)``; each sets
#: ``func(args) -> int`` on its parser.
COMMAND_MODULES = (
    "benchmarks.harness.executor",
    "benchmarks.report",
    "benchmarks.regress.check",
    "benchmarks.regress.measure",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other bad input
        self.exit(2, f"nmpcbench: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="nmpcbench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        module.add_command(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    args.argv = ["nmpcbench", *argv]
    try:
        return int(args.func(args) or 0)
    except NmpcbenchError as e:
        print(f"nmpcbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("nmpcbench: interrupted; every finished run is kept (use --resume)", file=sys.stderr)
        return 130
