"""What every command shares: the parser whose errors are one line, and :func:`one_line`."""

from __future__ import annotations

import argparse
import unicodedata

from solvers.checks import CONTROL_CATEGORIES


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2, like every other bad
    input."""

    def error(self, message: str) -> None:
        self.exit(2, f"nmpcbench: error: {one_line(message)}\n")


def one_line(text: str) -> str:
    """``text`` with every control character and line separator escaped (``\\n``, ``\\x00``):
    a message echoes the user's input (an argument, a path, a value), and stays one line whatever
    that holds."""
    return "".join(
        c.encode("unicode_escape").decode() if unicodedata.category(c) in CONTROL_CATEGORIES else c
        for c in text
    )
