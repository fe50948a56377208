"""The key of one run of a sweep: (scenario, settings, solver), the same in every table and file."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

DEFAULT_SETTINGS = "default"  # the settings key of a point without overrides


class RunKey(NamedTuple):
    """One (scenario, settings, solver) run: ``settings`` is the readable key of one sweep point
    (``default`` without overrides, e.g. ``Np=20;Nc=10`` otherwise)."""

    scenario: str
    settings: str
    solver: str

    @classmethod
    def of(cls, row: Mapping[str, Any]) -> RunKey:
        """The key of a mapping with ``scenario``, ``settings`` and ``solver`` entries (a table row,
        a run's mark, an entry of ``run.json``'s ``planned`` list)."""
        return cls(str(row["scenario"]), str(row["settings"]), str(row["solver"]))

    def as_dict(self) -> dict[str, str]:
        return self._asdict()

    def __str__(self) -> str:
        return f"{self.scenario} {self.settings} {self.solver}"


def split_top(text: str, sep: str) -> list[str]:
    """Split on ``sep`` outside brackets and quotes."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def base_settings(settings: str) -> str:
    """The settings of a run without its solver's own options (``SOLVER.OPTION`` keys): the
    settings of the base run its ratios are taken against (``Np=20;rcprop.I_max=10`` ->
    ``Np=20``)."""
    if settings == DEFAULT_SETTINGS:
        return settings
    kept = [p for p in split_top(settings, ";") if "." not in p.split("=", 1)[0]]
    return ";".join(kept) or DEFAULT_SETTINGS
