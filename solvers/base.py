"""The solver contract: one result type, one status vocabulary, one protocol.

A backend (found by name through :mod:`solvers.registry`) is built once for an
:class:`~solvers.problem.ocp.OCP` (``__init__`` does all symbolic work and compilation, timed as build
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
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

if TYPE_CHECKING:
    from solvers.problem.ocp import OCP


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
        reported: the backend's own outcome (see :class:`Status`); ``status`` is it, or NONFINITE
            when the input is not finite.
        iterations: the solver's iteration count.
        success: a finite, usable input came back.
        converged: the solver's own tolerance was met.
        solver_time_s: the solver's own reported wall time, where it reports one.
        kkt: the solver's own final optimality measure.
        extras: backend-specific figures (native status text, backtracks, ...).
    """

    u: np.ndarray
    cost: float
    reported: Status  # what the backend said (``status`` is what the harness records)
    iterations: int
    solver_time_s: float = float("nan")
    kkt: float = float("nan")
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> Status:
        """The backend's status, except that a non-finite input is never a usable answer, whatever
        a backend says (checked when read, so not inside a timed solve)."""
        if self.reported.usable and not all_finite(self.u):
            return Status.NONFINITE
        return self.reported

    @property
    def success(self) -> bool:
        return self.reported.usable and all_finite(self.u)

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
