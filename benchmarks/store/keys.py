"""The key of one run of a sweep, (scenario, settings, solver), and the sweep point it ran at.

A run's overrides (scenario keys and ``SOLVER.OPTION`` keys, each with its TOML value) are a
:class:`SweepPoint`: data, held in the plan, in the run's mark and in ``run.json``. The ``settings``
text of a key is made from the point (:attr:`SweepPoint.label`), for display and as the run's name
in every table and file; nothing reads a point back out of it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, NamedTuple

DEFAULT_SETTINGS = "default"  # the settings key of a point without overrides


class RunKey(NamedTuple):
    """One (scenario, settings, solver) run: ``settings`` is the label of its sweep point
    (:attr:`SweepPoint.label`: ``default`` without overrides, e.g. ``Np=20;Nc=10`` otherwise)."""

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


#: The prefixes of an override of a model's physical parameter (``model.NAME``) and of the
#: plant's (``plant.NAME``): scenario keys.
MODEL_PREFIX = "model."
PLANT_PREFIX = "plant."


def option_owner(key: str) -> str | None:
    """The solver whose option an override ``key`` sets (``SOLVER.OPTION``), or None for a
    scenario key (a model's or the plant's parameter, ``model.NAME``, ``plant.NAME``, included)."""
    if key.startswith((MODEL_PREFIX, PLANT_PREFIX)):
        return None
    return key.split(".", 1)[0] if "." in key else None


def value_text(v: Any) -> str:
    """A TOML value as a settings label spells it: booleans in TOML's words, arrays in brackets,
    text quoted and escaped (as JSON) where it is empty or holds a character of the label's
    syntax, a quote, a backslash, a character that does not print, or spaces at an end."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(value_text(x) for x in v) + "]"
    if isinstance(v, str) and (
        not v or any(c in v for c in ";=,[]{}\"'\\") or not v.isprintable() or v != v.strip()
    ):
        return json.dumps(v)
    return str(v)


def json_value(v: Any) -> Any:
    """A TOML value as the folder's strict JSON holds it: arrays as lists, a number that is not
    finite as None, a date or time as its text (TOML's own types beyond JSON's)."""
    if isinstance(v, dict):
        return {str(k): json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_value(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


class SweepPoint(Mapping[str, Any]):
    """One point of a sweep: the overrides a run is planned with, in the order they were given.

    Keys are scenario keys (``Np``, ``description``) or a solver's options (``rcprop.I_max``);
    values are TOML values (text, numbers, booleans, arrays, tables). Two points are equal when
    they hold the same keys in the same order with equal values (the order makes the label).
    """

    __slots__ = ("_items",)

    def __init__(self, overrides: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()) -> None:
        self._items: dict[str, Any] = dict(overrides)

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SweepPoint):
            return NotImplemented
        return list(self._items.items()) == list(other._items.items())

    __hash__ = None  # type: ignore[assignment]  # values may be lists and tables

    def __repr__(self) -> str:
        return f"SweepPoint({self._items!r})"

    def __getstate__(self) -> dict[str, Any]:
        return self._items

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._items = dict(state)

    @property
    def label(self) -> str:
        """The ``settings`` text of the point: ``KEY=VALUE`` parts joined by ``;`` in the point's
        order (values by :func:`value_text`), or ``default`` without overrides."""
        if not self._items:
            return DEFAULT_SETTINGS
        return ";".join(f"{k}={value_text(v)}" for k, v in self._items.items())

    def base(self) -> SweepPoint:
        """The point without any solver's options: that of the base run the ratios of a run at
        this point are taken against (``Np=20;rcprop.I_max=10`` -> ``Np=20``)."""
        return SweepPoint((k, v) for k, v in self._items.items() if option_owner(k) is None)

    def to_json(self) -> dict[str, Any]:
        """The point as a JSON object (:func:`json_value`), as a mark and ``run.json`` hold it."""
        return {k: json_value(v) for k, v in self._items.items()}

    def recorded(self) -> SweepPoint:
        """The point as a results folder holds it (:meth:`to_json`): what one read back from a
        mark or ``run.json`` compares equal to."""
        return SweepPoint(self.to_json())

    @classmethod
    def from_json(cls, data: Any) -> SweepPoint:
        """A point as :meth:`to_json` wrote it.

        Raises:
            TypeError: ``data`` is not a JSON object (the caller names the file).
        """
        if not isinstance(data, dict):
            raise TypeError(f"a sweep point is a {type(data).__name__}, not a table")
        return cls(data)
