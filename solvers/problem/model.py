"""The model contract: what a dynamic system declares to be benchmarked.

A model is a :class:`Model` subclass whose ``info`` (a frozen :class:`ModelInfo`) declares, as data:
its states and inputs (names and units), its physical parameters with their nominal values (a
dataclass of checked fields, set in a scenario's ``[model]`` table), its limits (a dataclass of
checked fields, set as flat scenario keys), the names and units of its nonlinear path constraints,
how its limits are grouped for the tables (each group of one unit), the states whose tracking
error the tables report, the references it offers, and the defaults of
the scenario keys it needs other values for (sampling time, horizons, weights, initial state).

Its methods are the mathematics, each written once for numbers and CasADi symbols alike (``lib`` is
numpy for the plant, casadi for the optimal-control problem):

- :meth:`Model.f`: the continuous dynamics ``dx/dt = f(x, u)``;
- :meth:`Model.bounds`: box limits on states and inputs, from the limits' values;
- :meth:`Model.path`: nonlinear path constraints ``h(x, u) <= 0``;
- :meth:`Model.reference`: a reference trajectory (or set point) sampled on a time grid.

The discretisation is the contract's own (:meth:`Model.step`): forward Euler as in the paper,
``x+ = x + T f(x, u)``, or the classical fourth-order Runge-Kutta step. Models register through the
``nmpcbench.models`` entry points (:mod:`solvers.problem.library`), and a module defining one imports
nothing heavy at module level, so that a scenario is checked without CasADi.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, get_args

import numpy as np

from solvers.errors import ConfigError

Integrator = Literal["euler", "rk4"]
INTEGRATORS: tuple[str, ...] = get_args(Integrator)


@dataclass(frozen=True)
class Signal:
    """A named quantity of a model: a state, an input, or a path constraint's value."""

    name: str
    unit: str
    description: str = ""


@dataclass(frozen=True)
class NoFields:
    """The parameters or limits of a model that has none."""


@dataclass(frozen=True)
class Bounds:
    """Box limits ``lo <= s <= hi`` on each state and input (``-inf``/``inf`` where none), in the
    signals' own units."""

    x_lo: np.ndarray
    x_hi: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray

    def state_rows(self) -> np.ndarray:
        """The states with a finite bound, in state order."""
        return np.flatnonzero(np.isfinite(self.x_lo) | np.isfinite(self.x_hi))

    def input_rows(self) -> np.ndarray:
        """The inputs with a finite bound, in input order."""
        return np.flatnonzero(np.isfinite(self.u_lo) | np.isfinite(self.u_hi))


@dataclass(frozen=True)
class ModelInfo:
    """Everything the harness reads about a model without building it.

    Attributes:
        name: the model's name (``model = "NAME"`` in a scenario, ``nmpcbench list``).
        description: one line, for the listing and the report.
        source: the published source the model and its settings come from.
        states, inputs: the state ``x`` and input ``u``, in order.
        parameters: a frozen dataclass of checked fields (:func:`solvers.checks.checked`): the
            physical parameters with their nominal values (a scenario's ``[model]`` table).
        limits: a frozen dataclass of checked fields: the values :meth:`Model.bounds` and
            :meth:`Model.path` read (flat scenario keys).
        path: one :class:`Signal` per row of :meth:`Model.path` (its name and unit).
        limit_groups: the limits whose largest breaches the tables report together: a group's
            name -> the states, inputs and path constraints it holds, all of one unit (the
            robot's ``vmax`` holds ``vx`` and ``vy``, in m/s); a limited signal of no group is a
            group of its own, named after it (:meth:`Model.limit_groups`).
        tracked: the states whose RMS tracking error the tables report.
        references: the reference names :meth:`Model.reference` accepts (the first is the default).
        defaults: the scenario keys this model needs other defaults for than the robot's (``T``,
            ``Np``, ``Nc``, ``Q``, ``Q0``, ``R``, ``mu``, ``q0``, ``period``, ``constraints``, ...),
            and how its tracking is judged: ``settle_s`` (none left out by default) and
            ``lost_track`` (no bound by default), which the robot sets too.
        handwritten_gradient: whether ``rcprop.gradient = "handwritten"`` (the paper's costate
            recursion, written for this model alone) exists.
    """

    name: str
    description: str
    source: str
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    parameters: type = NoFields
    limits: type = NoFields
    path: tuple[Signal, ...] = ()
    limit_groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    tracked: tuple[str, ...] = ()
    references: tuple[str, ...] = ("setpoint",)
    defaults: Mapping[str, Any] = field(default_factory=dict)
    handwritten_gradient: bool = False

    def __post_init__(self) -> None:
        units = self.units
        seen: set[str] = set()
        for group, names in self.limit_groups.items():
            unknown = [n for n in names if n not in units]
            if unknown or not names:
                raise ConfigError(
                    f"model {self.name!r}: limit group {group!r} names no signal "
                    f"{', '.join(unknown) or '(empty)'}"
                )
            if len({units[n] for n in names}) > 1:
                raise ConfigError(f"model {self.name!r}: limit group {group!r} mixes units")
            if seen & set(names):
                raise ConfigError(
                    f"model {self.name!r}: {', '.join(sorted(seen & set(names)))} in two groups"
                )
            seen |= set(names)

    @property
    def units(self) -> dict[str, str]:
        """The unit of every state, input and path constraint, by name."""
        return {s.name: s.unit for s in (*self.states, *self.inputs, *self.path)}

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nu(self) -> int:
        return len(self.inputs)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def parameter_fields(self) -> tuple[dataclasses.Field, ...]:
        return dataclasses.fields(self.parameters)

    @property
    def limit_fields(self) -> tuple[dataclasses.Field, ...]:
        return dataclasses.fields(self.limits)


class Model(abc.ABC):
    """A dynamic system with its parameters and limits set (see the module's docstring).

    Subclasses set ``info`` and define :meth:`f` and :meth:`reference`; :meth:`bounds` and
    :meth:`path` default to none.
    """

    info: ClassVar[ModelInfo]

    def __init__(self, parameters: Any = None, limits: Any = None) -> None:
        self.parameters = self.info.parameters() if parameters is None else parameters
        self.limits = self.info.limits() if limits is None else limits

    # -- the mathematics ---------------------------------------------------------------------
    @abc.abstractmethod
    def f(self, x: Any, u: Any, lib: Any = np) -> list:
        """The continuous dynamics ``dx/dt``: one entry per state, from the state ``x`` and input
        ``u`` (indexable), with ``lib``'s functions (``cos``, ``sin``, ``exp``, ``sqrt``)."""

    def bounds(self) -> Bounds:
        """Box limits on the states and inputs, from ``self.limits`` (none by default)."""
        inf_x, inf_u = np.full(self.info.nx, np.inf), np.full(self.info.nu, np.inf)
        return Bounds(-inf_x, inf_x, -inf_u, inf_u)

    def path(self, x: Any, u: Any, lib: Any = np) -> list:
        """Nonlinear path constraints ``h(x, u) <= 0``, one entry per :attr:`ModelInfo.path`."""
        return []

    @abc.abstractmethod
    def reference(self, name: str, t: np.ndarray, period: float) -> np.ndarray:
        """The reference ``name`` (one of :attr:`ModelInfo.references`) at the times ``t`` (s),
        shape ``(len(t), nx)``; ``period`` is the scenario's (a set point ignores it)."""

    def input_reference(self) -> np.ndarray:
        """The input the cost's ``R`` weighs deviations from (the steady input of a set point)."""
        return np.zeros(self.info.nu)

    def rest(self) -> tuple[np.ndarray, np.ndarray]:
        """An equilibrium ``(x, u)``: at the state ``x`` under the input ``u``, tracking ``x``, the
        optimum is to stay (the harness times such a step as a solver's fixed cost per call). By
        default the first reference's value at ``t = 0`` and :meth:`input_reference`, right for a
        set point; a model whose first reference moves says otherwise."""
        x = self.reference(self.info.references[0], np.zeros(1), 1.0)[0]
        return np.asarray(x, dtype=float), np.asarray(self.input_reference(), dtype=float)

    # -- the discretisation ------------------------------------------------------------------
    def step(self, x: Any, u: Any, T: float, integrator: str = "euler", lib: Any = np) -> list:
        """One step of length ``T``: forward Euler ``x + T f(x, u)`` or classical RK4 (input held)."""
        n = self.info.nx
        if integrator == "euler":
            fx = self.f(x, u, lib)
            return [x[i] + T * fx[i] for i in range(n)]
        if integrator != "rk4":
            raise ValueError(f"integrator must be {' | '.join(INTEGRATORS)}, got {integrator!r}")
        k1 = self.f(x, u, lib)
        k2 = self.f([x[i] + 0.5 * T * k1[i] for i in range(n)], u, lib)
        k3 = self.f([x[i] + 0.5 * T * k2[i] for i in range(n)], u, lib)
        k4 = self.f([x[i] + T * k3[i] for i in range(n)], u, lib)
        return [x[i] + T / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(n)]

    def plant_step(self, x: np.ndarray, u: np.ndarray, T: float, integrator: str = "euler"):
        """The simulated plant's step, in numbers (the controller's own model: no mismatch)."""
        return np.array(self.step(x, u, T, integrator), dtype=float)

    # -- limits in physical units ------------------------------------------------------------
    def limit_groups(self) -> dict[str, tuple[str, ...]]:
        """The groups of limits the tables report a breach of, in order: each declared group
        (:attr:`ModelInfo.limit_groups`) with its signals that have a limit, then every other
        state and input with a finite bound and every path constraint, each a group of its own
        named after it."""
        b = self.bounds()
        info = self.info
        limited = [info.state_names[i] for i in b.state_rows()]
        limited += [info.input_names[i] for i in b.input_rows()]
        limited += [p.name for p in info.path]
        out: dict[str, tuple[str, ...]] = {}
        for group, names in info.limit_groups.items():
            held = tuple(n for n in names if n in limited)
            if held:
                out[group] = held
        grouped = {n for names in info.limit_groups.values() for n in names}
        out.update({n: (n,) for n in limited if n not in grouped})
        return out

    def limit_units(self) -> dict[str, str]:
        """The unit of each group of :meth:`limit_groups` (that of its signals)."""
        units = self.info.units
        return {group: units[names[0]] for group, names in self.limit_groups().items()}

    def breaches(self, states: np.ndarray, inputs: np.ndarray) -> dict[str, np.ndarray]:
        """Per group of :meth:`limit_groups` and per row of ``states`` (``n x nx``) and
        ``inputs`` (``n x nu``): the largest breach of a limit of the group, in the group's unit,
        0 when within."""
        b = self.bounds()
        states, inputs = np.asarray(states, dtype=float), np.asarray(inputs, dtype=float)
        info = self.info
        parts = {
            **dict(zip(info.state_names, np.maximum(states - b.x_hi, b.x_lo - states).T)),
            **dict(zip(info.input_names, np.maximum(inputs - b.u_hi, b.u_lo - inputs).T)),
        }
        if info.path:
            h = [np.asarray(self.path(x, u), dtype=float) for x, u in zip(states, inputs)]
            rows = np.array(h, dtype=float).reshape(len(states), -1)
            parts.update(zip((p.name for p in info.path), rows.T))
        return {
            group: np.maximum(0.0, np.max([parts[n] for n in names], axis=0))
            for group, names in self.limit_groups().items()
        }

    def violation(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Per row of ``states`` (``n x nx``) and ``inputs`` (``n x nu``): the largest breach of
        any group of :meth:`breaches` (of a box limit or a path constraint), 0 when within. The
        groups' units differ: this says whether a limit was broken, :meth:`breaches` by how much."""
        groups = self.breaches(states, inputs)
        if not groups:
            return np.zeros(len(states))
        return np.max(np.array(list(groups.values())), axis=0)
