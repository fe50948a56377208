"""The solver contract: one result type, one status vocabulary, one registry.

A backend is a class registered under a name with :func:`register`. It is built once for an
:class:`~solvers.problem.OCP` (``__init__`` does all symbolic work and compilation, timed as build
time by the harness) and then solves many steps::

    solver = make_solver("ipopt", ocp, {"tol": 1e-8})
    result = solver.solve(state, ref_window, warm)   # warm: free inputs, or None for zeros

Each backend declares its options and their defaults in ``DEFAULTS``; unknown options raise
:class:`~solvers.errors.ConfigError` naming the option and the valid ones.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from solvers.errors import ConfigError
from solvers.problem import OCP


class Status(str, enum.Enum):
    """The project's own outcome vocabulary; each backend documents how its native codes map here."""

    CONVERGED = "converged"  # the solver's own tolerance was met
    ACCEPTABLE = "acceptable"  # a looser tolerance of the solver's own was met (IPOPT)
    BUDGET_EXHAUSTED = "budget_exhausted"  # iteration limit: a normal outcome, not a failure
    STALLED = "stalled"  # no further progress possible (step sizes at their floor, tiny steps)
    INFEASIBLE = "infeasible"  # the solver declared the problem infeasible
    FAILED = "failed"  # any other failure the solver reported
    NONFINITE = "nonfinite"  # NaN or inf in the returned input
    ERROR = "error"  # the solver raised

    @property
    def usable(self) -> bool:
        """Whether a finite input with this status may be applied to the plant."""
        return self in _USABLE


_USABLE = frozenset({Status.CONVERGED, Status.ACCEPTABLE, Status.BUDGET_EXHAUSTED, Status.STALLED})


def all_finite(u: np.ndarray) -> bool:
    """Whether every entry of ``u`` is finite: a NaN or inf makes the sum non-finite (a few times
    cheaper than ``np.isfinite(u).all()`` on the short vectors of a solve)."""
    return math.isfinite(u.sum())


@dataclass
class SolveResult:
    """What one solve returns.

    Attributes:
        u: the free inputs ``(Nc * 3,)`` (the predicted inputs; ``u[:3]`` is applied).
        cost: the solver's own final objective value.
        status: see :class:`Status`.
        iterations: the solver's iteration count.
        success: a finite, usable input came back.
        converged: the solver's own tolerance was met.
        solver_time_s: the solver's own reported wall time, where it reports one.
        kkt: the solver's own final optimality measure.
        extras: backend-specific figures (native status text, backtracks, ...).
    """

    u: np.ndarray
    cost: float
    status: Status
    iterations: int
    solver_time_s: float = float("nan")
    kkt: float = float("nan")
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # whatever a backend says, a non-finite input is not a usable answer
        if self.status.usable and not all_finite(self.u):
            self.status = Status.NONFINITE

    @property
    def success(self) -> bool:
        return self.status.usable and all_finite(self.u)

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED and self.success

    @classmethod
    def error(cls, n_u: int, message: str) -> SolveResult:
        """The result of a solve that raised."""
        return cls(np.full(n_u, np.nan), float("nan"), Status.ERROR, 0, extras={"message": message})


class Solver(Protocol):
    """What the harness needs of a backend."""

    name: ClassVar[str]
    DEFAULTS: ClassVar[Mapping[str, Any]]
    NOTES: ClassVar[str]

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None: ...

    def solve(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None
    ) -> SolveResult: ...

    def trace(self) -> list[dict[str, float]]:
        """Per-iteration rows of the last solve (cost, measure, ...), read after the timer stopped."""
        ...

    @property
    def native_options(self) -> dict[str, Any]:
        """Options handed to the underlying library that differ from its defaults."""
        ...


SOLVERS: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: add a backend to :data:`SOLVERS` under ``cls.name``."""
    SOLVERS[cls.name] = cls
    return cls


def available_solvers() -> list[str]:
    """Registered solver names, in registration order."""
    _load_backends()
    return list(SOLVERS)


def solver_class(name: str) -> type:
    _load_backends()
    try:
        return SOLVERS[name]
    except KeyError:
        raise ConfigError(f"unknown solver {name!r}; known: {', '.join(SOLVERS)}") from None


def _load_backends() -> None:
    # Imported for their @register side effect; late so that `solvers.base` stays import-light.
    from solvers import active_set_, ipopt_, rcprop_  # noqa: F401


def resolve_options(name: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The backend's defaults updated by ``given``, type-checked and range-checked.

    Raises:
        ConfigError: an unknown option (naming the valid ones), a wrong type, or a value the backend's
            ``check_options`` rejects.
    """
    cls = solver_class(name)
    opts = dict(cls.DEFAULTS)
    for key, value in given.items():
        if key not in cls.DEFAULTS:
            raise ConfigError(
                f"unknown option {name}.{key}; valid: {', '.join(sorted(cls.DEFAULTS))}"
            )
        opts[key] = _coerce(f"{name}.{key}", value, cls.DEFAULTS[key])
    check = getattr(cls, "check_options", None)
    if check is not None:
        check(opts)
    return opts


def _coerce(where: str, value: Any, default: Any) -> Any:
    """``value`` in the type of ``default`` (ints are accepted as floats, never the reverse)."""
    kind = type(default)
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif kind is str:
        if isinstance(value, str):
            return value
    elif kind is dict:
        if isinstance(value, dict):
            return dict(value)
    else:
        return value
    raise ConfigError(f"{where} must be {kind.__name__}, got {value!r}")


def require(cond: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``cond``."""
    if not cond:
        raise ConfigError(message)


def make_solver(name: str, ocp: OCP, options: Mapping[str, Any] | None = None) -> Any:
    """Build backend ``name`` for ``ocp`` with ``options`` (validated against its defaults)."""
    opts = resolve_options(name, options or {})
    return solver_class(name)(ocp, opts)


def non_default(name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The options of backend ``name`` that differ from its ``DEFAULTS``."""
    cls = solver_class(name)
    return {k: v for k, v in options.items() if cls.DEFAULTS.get(k, object()) != v}
