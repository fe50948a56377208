"""What the report knows of a scenario's model: the names its runs' marks record, and for the
paper's robot alone its symbols, units, limit keys and positions.

The report imports no model: a run's mark records its model's names (``signals``: model, states,
inputs, tracked states), which every section reads through :class:`ModelView`. A results folder
records no units and does not say which signal a limit key bounds, so a signal of another model is
labelled by its name alone and its limits are not drawn; the robot's units, its limit keys (eq. 13)
and the positions its path and RMS panels plot are the report's own knowledge of the paper, as its
tables are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from benchmarks.store.meta import Signals

#: The name of the paper's robot, the model a scenario without ``model`` runs.
ROBOT = "robot"

_ROBOT_UNITS = {
    "x": "m",
    "y": "m",
    "theta": "rad",
    "vx": "m/s",
    "vy": "m/s",
    "omega": "rad/s",
    "ax": "m/s²",
    "ay": "m/s²",
    "atheta": "rad/s²",
}
_ROBOT_SYMBOLS = {"theta": "θ", "omega": "ω", "atheta": "aθ"}
#: The scenario keys of the robot's limits (eq. 13), which every robot parameter dict of run.json
#: holds; :func:`benchmarks.report.figures.scenario_figures` draws them.
ROBOT_LIMIT_KEYS = ("vmax", "wmax", "atmax", "anmax")
#: The robot's positions in the plane: its path, and the RMS errors of its sweep and closed-loop
#: panels (Mx, My of eq. 22).
_ROBOT_POSITIONS = ("x", "y")


def _powers(unit: str) -> str:
    """A unit with its powers as superscripts (``m/s^2`` -> ``m/s²``)."""
    return unit.replace("^2", "²").replace("^3", "³")


def model_name(params: Mapping[str, Any]) -> str:
    """The model a parameter dict of run.json names: ``model`` as a name or as a table with a
    ``name``; the robot where there is none (a scenario's default)."""
    model = params.get("model", ROBOT)
    return str(model["name"]) if isinstance(model, Mapping) else str(model)


@dataclass(frozen=True)
class ModelView:
    """The names of one scenario's model as the report prints and draws them."""

    model: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    tracked: tuple[str, ...]
    units: Mapping[str, str] = field(default_factory=dict)
    #: its groups of limits and each's unit, as its runs' marks record them
    limits: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def of(cls, signals: Signals) -> ModelView:
        """The view of a run's recorded names and units (powers printed as superscripts)."""
        if signals.model == ROBOT:
            units = _ROBOT_UNITS
        else:
            units = {k: _powers(v) for k, v in signals.units.items()}
        limits = {g: _powers(u) for g, u in signals.limits.items()}
        return cls(signals.model, signals.states, signals.inputs, signals.tracked, units, limits)

    @classmethod
    def unknown(cls, model: str) -> ModelView:
        """The view of a model none of whose runs finished (the robot's names where it is the
        robot: a robot scenario's names are the report's own)."""
        if model == ROBOT:
            return cls.of(Signals())
        return cls(model, (), (), ())

    @property
    def is_robot(self) -> bool:
        return self.model == ROBOT

    def symbol(self, name: str) -> str:
        """A signal's printed name (the robot's θ, ω, aθ; else the name itself)."""
        return _ROBOT_SYMBOLS.get(name, name) if self.is_robot else name

    def label(self, name: str, prefix: str = "") -> str:
        """An axis label: the symbol, ``prefix`` before it, with its unit where one is known."""
        unit = self.units.get(name)
        text = f"{prefix}{self.symbol(name)}"
        return f"{text} ({unit})" if unit else text

    def rms_label(self, name: str) -> str:
        """How a table row names the RMS error of ``name``: ``RMS error p (m)``."""
        return self.label(name, "RMS error ")

    def limit_label(self, group: str) -> str:
        """How a table row names a group of limits: ``vmax (m/s)``."""
        unit = self.limits.get(group)
        return f"{group} ({unit})" if unit else group

    @property
    def rms_states(self) -> tuple[str, ...]:
        """The states whose RMS errors a sweep or closed-loop panel plots: the robot's positions,
        else every tracked state."""
        return _ROBOT_POSITIONS if self.is_robot else self.tracked

    def names(self, signals: Sequence[str]) -> str:
        """Signals as a sentence names them: ``p, theta`` (``none`` for none)."""
        return ", ".join(self.symbol(n) for n in signals) or "none"

    @property
    def rms_errors(self) -> str:
        """What a caption calls the RMS errors of :attr:`rms_states`."""
        if self.is_robot:
            return "RMS position errors"
        return f"RMS errors of {self.names(self.rms_states)}"

    def rms_columns(self) -> list[tuple[str, str]]:
        """The summary's RMS columns of :attr:`rms_states` as a table heads them: the robot's
        Mx, My (m); ``RMS <state>`` for another model."""
        if self.is_robot:
            return [("rms_x", "Mx (m)"), ("rms_y", "My (m)")]
        return [(f"rms_{c}", self.label(c, "RMS ")) for c in self.rms_states]

    def rms_log_axes(self) -> list[tuple[str, str]]:
        """The RMS columns of :attr:`rms_states` with the label of a log axis of each (its unit
        where one is known): ``RMS error p (log scale)``."""
        out = []
        for c in self.rms_states:
            unit = self.units.get(c)
            scale = f"{unit}, log scale" if unit else "log scale"
            out.append((f"rms_{c}", f"RMS error {self.symbol(c)} ({scale})"))
        return out
