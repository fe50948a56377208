"""The integer range of a sweep's ``--set KEY=A..B`` (:func:`benchmarks.harness.plan.parse_set`):
the integers A to B, both included, as one item of the sweep's list of values."""

from __future__ import annotations

import re

from solvers.errors import ConfigError

#: The most values one ``A..B`` range gives (a typo such as ``0..10000000000`` is refused here,
#: before a list of its values is made; the plan's own limits apply to what remains).
MAX_RANGE = 1_000_000
_RANGE = re.compile(r"\s*([+-]?\d+)\s*\.\.\s*([+-]?\d+)\s*")


def parse_range(text: str, where: str) -> list[int] | None:
    """The integers of an ``A..B`` item (both ends included), or None when ``text`` is no range
    (a quoted or bracketed value, or one without ``..``)."""
    stripped = text.strip()
    if ".." not in stripped or stripped[:1] in "\"'[{":
        return None
    m = _RANGE.fullmatch(stripped)
    if m is None:
        raise ConfigError(f"{where}: a range A..B takes two integers, not {stripped!r}")
    lo, hi = int(m.group(1)), int(m.group(2))
    if hi < lo:
        raise ConfigError(f"{where}: the range {stripped} is empty (A..B needs A <= B)")
    if hi - lo + 1 > MAX_RANGE:
        raise ConfigError(f"{where}: the range {stripped} has more than {MAX_RANGE} values")
    return list(range(lo, hi + 1))
