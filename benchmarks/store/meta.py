"""``run.json`` and each run's mark, parsed once into typed objects.

:class:`RunMeta` is the folder's ``run.json``: what was planned and done, with what parameters and
options, on which machine and commit. :class:`RunRecord` is the mark ``runs/<id>.json`` written last
for each finished run (its sweep point, build time, status, options and summary row). Both hold
the runs' sweep points as data (:class:`~benchmarks.store.keys.SweepPoint`), from which their
``settings`` labels are made. Both read only files whose ``schema_version`` this code writes;
anything else is one :class:`~solvers.errors.ResultsError`.
The files are strict JSON: a number that was NaN is ``null``, and reads back as NaN.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.store import schema
from benchmarks.store.keys import RunKey, SweepPoint
from benchmarks.store.schema import SCHEMA_VERSION
from solvers.errors import ResultsError


def read_json(path: Path) -> Any:
    """The JSON document at ``path``; an unreadable or malformed file is one ResultsError."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultsError(f"{path}: unreadable: {str(e).splitlines()[0]}") from None


def _num(v: Any) -> float:
    """A number of a JSON file: ``null`` (what NaN is written as) and absent are NaN."""
    if isinstance(v, bool) or not isinstance(v, (int, float, type(None))):
        raise ValueError(f"not a number: {v!r}")
    return math.nan if v is None else float(v)


@dataclass
class RunMeta:
    """The contents of ``run.json`` (see :data:`benchmarks.store.schema.RUN_JSON_KEYS`)."""

    command: list[str] | None
    started: str
    planned: list[RunKey] = field(default_factory=list)
    done: list[RunKey] = field(default_factory=list)
    invocations: list[dict[str, Any]] = field(default_factory=list)
    finished: str | None = None
    complete: bool = False
    scenarios: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    points: dict[str, SweepPoint] = field(default_factory=dict)  # settings: its sweep point
    solvers: dict[str, dict[str, Any]] = field(default_factory=dict)
    choices: dict[str, dict[str, str]] = field(default_factory=dict)
    timing: dict[str, str] = field(default_factory=dict)
    machine: dict[str, Any] = field(default_factory=dict)
    packages: dict[str, str] = field(default_factory=dict)
    git_commit: str = "unknown"
    timing_blas: list[dict[str, Any]] = field(default_factory=list)
    fingerprints: dict[str, str] = field(default_factory=dict)  # str(RunKey): digest
    schema_version: int = SCHEMA_VERSION

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["planned"] = [k.as_dict() for k in self.planned]
        d["done"] = [k.as_dict() for k in self.done]
        d["points"] = {settings: p.to_json() for settings, p in self.points.items()}
        return d

    @classmethod
    def from_json(cls, data: Any, where: Path | str) -> RunMeta:
        """Parse a ``run.json`` document; raises ResultsError naming ``where`` if it is not one."""
        if not isinstance(data, dict) or "schema_version" not in data:
            raise ResultsError(f"{where}: not a results folder's run.json (no schema_version)")
        if data["schema_version"] != SCHEMA_VERSION:
            raise ResultsError(
                f"{where}: schema_version {data['schema_version']!r}, this nmpcbench reads "
                f"{SCHEMA_VERSION}; start a new folder"
            )
        known = set(cls.__dataclass_fields__)
        try:
            kw = {k: v for k, v in data.items() if k in known}
            kw["planned"] = [RunKey.of(p) for p in data.get("planned") or []]
            kw["done"] = [RunKey.of(p) for p in data.get("done") or []]
            points = data.get("points") or {}
            if not isinstance(points, dict):
                raise TypeError("points is not a table")
            kw["points"] = {str(s): SweepPoint.from_json(p) for s, p in points.items()}
            for name in (
                "scenarios",
                "solvers",
                "choices",
                "timing",
                "machine",
                "packages",
                "fingerprints",
            ):
                if not isinstance(kw.get(name, {}), dict):
                    raise TypeError(f"{name} is not a table")
            for name in ("invocations", "timing_blas"):
                if not isinstance(kw.get(name, []), list):
                    raise TypeError(f"{name} is not a list")
            return cls(**kw)
        except (KeyError, TypeError, AttributeError) as e:
            raise ResultsError(f"{where}: malformed run.json ({type(e).__name__}: {e})") from None


@dataclass(frozen=True)
class Signals:
    """What a run's model is: its name, its states and inputs (the signal columns of its step
    table), the states whose RMS errors its summary row holds, the unit of every state, input and
    path constraint, and the form of the limits its solver solved (``none``, ``penalty`` or
    ``hard``). The default is the robot's, unconstrained."""

    model: str = "robot"
    states: tuple[str, ...] = tuple(schema.STATE_COLUMNS)
    inputs: tuple[str, ...] = tuple(schema.INPUT_COLUMNS)
    tracked: tuple[str, ...] = tuple(schema.TRACKED)
    units: dict[str, str] = field(default_factory=lambda: dict(ROBOT_UNITS))
    formulation: str = "none"
    #: its groups of limits (the ``violation_<group>`` columns of its step table), each's unit
    limits: dict[str, str] = field(default_factory=lambda: dict(ROBOT_LIMITS))

    @classmethod
    def from_json(cls, data: Any) -> Signals:
        return cls(
            model=str(data["model"]),
            states=tuple(str(s) for s in data["states"]),
            inputs=tuple(str(s) for s in data["inputs"]),
            tracked=tuple(str(s) for s in data["tracked"]),
            units={str(k): str(v) for k, v in dict(data["units"]).items()},
            formulation=str(data["formulation"]),
            limits={str(k): str(v) for k, v in dict(data["limits"]).items()},
        )


#: The robot's units (its states, then its inputs).
ROBOT_UNITS = dict(
    zip(
        schema.STATE_COLUMNS + schema.INPUT_COLUMNS,
        ["m", "m", "rad", "m/s", "m/s", "rad/s", "m/s^2", "m/s^2", "rad/s^2"],
        strict=True,
    )
)


#: The robot's groups of limits and their units (eq. 13).
ROBOT_LIMITS = dict(zip(schema.LIMIT_GROUPS, ["m/s", "rad/s", "m/s^2", "rad/s^2"], strict=True))


def signals_of(model: Any, formulation: str = "none") -> Signals:
    """What a :class:`~solvers.problem.model.Model` declares (its ``info``, its groups of limits),
    as a run's mark records it, with the form of the limits (``formulation``) the run's solver
    solved."""
    info = model.info
    units = {s.name: s.unit for s in (*info.states, *info.inputs, *info.path)}
    return Signals(
        info.name,
        info.state_names,
        info.input_names,
        info.tracked,
        units,
        formulation,
        model.limit_units(),
    )


@dataclass(frozen=True)
class Tracking:
    """The rules a run's tracking is judged by, its scenario's: ``settle_s``, the seconds from the
    start that ``rms_settled_<state>`` leaves out; ``lost_track``, the bound on each state's
    tracking error (state -> bound in its unit; the states without one are not listed) whose
    passing ends the run as ``lost_track``."""

    settle_s: float = 0.0
    lost_track: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: Any) -> Tracking:
        return cls(
            settle_s=float(data["settle_s"]),
            lost_track={str(k): float(v) for k, v in dict(data["lost_track"]).items()},
        )


@dataclass
class RunRecord:
    """The mark of one finished run, ``runs/<id>.json``: written after its two tables, so a run
    counts as finished exactly when its mark is on disk."""

    key: RunKey
    point: SweepPoint  # the run's overrides, from which ``key.settings`` was made
    id: str
    index: int
    run_status: str
    build_time_s: float = math.nan
    problem_build_s: float = math.nan
    call_cost_s: float = math.nan  # the fixed per-call cost (a trivial step), after its loop
    options: dict[str, Any] = field(default_factory=dict)
    native_options: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    fingerprint: dict[str, Any] = field(default_factory=dict)  # schema.RUN_FINGERPRINT_KEYS
    #: where its group ran: ``host``, ``cpu`` (model) and ``worker`` (``in-process`` or a Dask
    #: worker's address); empty in a mark written before the field existed (read as unknown)
    where: dict[str, str] = field(default_factory=dict)
    #: the measurement's figures of the run (schema.TIMING_COLUMNS): intervals, rounds, noise
    timing: dict[str, float] = field(default_factory=dict)
    #: its model's names (:class:`Signals`): the signal columns of its step table
    signals: Signals = field(default_factory=lambda: Signals())
    #: the rules its tracking is judged by (:class:`Tracking`)
    tracking: Tracking = field(default_factory=lambda: Tracking())

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        del d["key"]
        d["point"] = self.point.to_json()
        return {**self.key.as_dict(), **d}

    @classmethod
    def from_json(cls, data: Any, where: Path | str) -> RunRecord:
        try:
            if not isinstance(data, dict):
                raise TypeError("not a JSON object")
            return cls(
                key=RunKey.of(data),
                point=SweepPoint.from_json(data["point"]),
                id=str(data["id"]),
                index=int(data["index"]),
                run_status=str(data["run_status"]),
                build_time_s=_num(data.get("build_time_s")),
                problem_build_s=_num(data.get("problem_build_s")),
                call_cost_s=_num(data.get("call_cost_s")),
                options=dict(data.get("options") or {}),
                native_options=dict(data.get("native_options") or {}),
                summary={
                    k: math.nan if v is None else v
                    for k, v in dict(data.get("summary") or {}).items()
                },
                fingerprint=dict(data.get("fingerprint") or {}),
                where={str(k): str(v) for k, v in dict(data.get("where") or {}).items()},
                timing={str(k): _num(v) for k, v in dict(data.get("timing") or {}).items()},
                signals=Signals.from_json(data["signals"]),
                tracking=Tracking.from_json(data["tracking"]),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ResultsError(f"{where}: malformed run mark ({type(e).__name__}: {e})") from None
