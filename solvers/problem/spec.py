"""The numbers of the optimal-control problem (eq. 4 and 16): horizons, weights, limits, ``T``.

Light on purpose (no CasADi): scenarios are loaded and checked, and results are read, without
building anything. :class:`solvers.problem.ocp.OCP` builds the symbolic problem from a
:class:`ProblemSpec`; the defaults written here are the only ones (a scenario's problem part comes
from these fields).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal, get_args

import numpy as np

from solvers.checks import checked
from solvers.problem.model import NU, NX

#: The largest weight (entries of Q, Q0, R, and mu): beyond it the cost's squares overflow double
#: precision long before a weight could mean anything.
MAX_WEIGHT = 1e12

Constraints = Literal["none", "penalty", "hard"]
Blocking = Literal["hold", "zero"]


@dataclass(frozen=True)
class Limits:
    """Eq. 13 limits (symmetric, as the paper's Remark 1 allows)."""

    vmax: float = checked(2.0, gt=0)  # m/s, |vx| and |vy|
    wmax: float = checked(3.0, gt=0)  # rad/s, |omega|
    atmax: float = checked(1.0, gt=0)  # m/s^2, |ax| and |ay|
    anmax: float = checked(2.0, gt=0)  # rad/s^2, |atheta|

    def state_bounds(self) -> np.ndarray:
        """Bounds on ``(vx, vy, omega)``."""
        return np.array([self.vmax, self.vmax, self.wmax])

    def input_bounds(self) -> np.ndarray:
        """Bounds on ``(ax, ay, atheta)``."""
        return np.array([self.atmax, self.atmax, self.anmax])


@dataclass(frozen=True)
class ProblemSpec:
    """Every number of the optimal-control problem (eq. 4 and 16).

    Weights are the diagonals of ``Q``, ``Q0`` (6 each) and ``R`` (3).
    """

    T: float = checked(0.05, gt=0)  # sampling time, s
    Np: int = checked(6, ge=1)  # prediction horizon
    Nc: int = checked(3, ge=1)  # control horizon, 1..Np
    Q: tuple[float, ...] = checked((75.0, 75.0, 75.0, 5.0, 5.0, 5.0), size=NX, ge=0, le=MAX_WEIGHT)
    Q0: tuple[float, ...] = checked((75.0, 75.0, 75.0, 5.0, 5.0, 5.0), size=NX, ge=0, le=MAX_WEIGHT)
    R: tuple[float, ...] = checked((0.01, 0.01, 0.01), size=NU, ge=0, le=MAX_WEIGHT)
    constraints: Constraints = checked("none", choices=get_args(Constraints))
    mu: float = checked(100.0, ge=0, le=MAX_WEIGHT)  # penalty weight of every limit
    limits: Limits = field(default_factory=Limits)
    blocking: Blocking = checked("hold", choices=get_args(Blocking))
    terminal_penalty: bool = checked(False)  # penalise the terminal state's limits too

    @property
    def n_u(self) -> int:
        """Number of decision variables (free inputs)."""
        return NU * self.Nc

    @property
    def n_p(self) -> int:
        """Length of the parameter vector: state, then the reference window ``q_d,0 .. q_d,Np``."""
        return NX + NX * (self.Np + 1)

    @property
    def penalised(self) -> bool:
        return self.constraints == "penalty"

    def constrained_stages(self) -> range:
        """Stages whose states and inputs carry the limits (eq. 16 as written: ``k = 0..N-1``)."""
        return range(self.Np + 1 if self.terminal_penalty else self.Np)

    def as_dict(self) -> dict:
        return asdict(self)
