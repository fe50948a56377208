"""The key of one run of a sweep: (scenario, settings, solver), the same in every table and file."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple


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
