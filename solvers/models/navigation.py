"""A towed trailer navigating past a circular obstacle: Optimization Engine's navigation example.

State ``z = [x, y, theta]``: the position of the trailer (m) and its heading (rad). Input
``u = [ux, uy]``: the velocity (m/s) of the towing vehicle's hitch, a reference that a low-level
controller tracks. The trailer hangs at the distance ``L`` behind the hitch and does not slip
(the source's kinematics)::

    theta' = (uy cos(theta) - ux sin(theta)) / L
    x'     = ux + L sin(theta) theta'
    y'     = uy - L cos(theta) theta'

discretised by forward Euler with ``t_s = 0.1 s`` as the source does. The obstacle is a disc of
radius ``r`` centred at ``(cx, cy)``; the vehicle keeps out of it through the path constraint

    h(z) = r^2 - (x - cx)^2 - (y - cy)^2 <= 0      (m^2)

and each input stays in ``|u_i| <= u_max`` (m/s).

Source: P. Sopasakis, E. Fresk, P. Patrinos, "OpEn: Code Generation for Embedded Nonconvex
Optimization", IFAC-PapersOnLine 53(2), 2020, and the examples "Navigation of ground vehicle"
and "Navigation" of its documentation (alphaville.github.io/optimization-engine; the kinematics
from A. Sathya, P. Sopasakis, R. Van Parys,
A. Themelis, G. Pipeleers, P. Patrinos, "Embedded nonlinear model predictive control for obstacle
avoidance using PANOC", ECC 2018, section IV). Its settings: ``N = 20``, ``t_s = 0.1 s``,
``L = 0.5 m``, weights ``q = 10`` (position), ``q_theta = 0.1``, ``r = 1`` (each input),
``q_N = 200``, ``q_theta,N = 2`` (terminal), ``|u_i| <= 3 m/s``; the obstructed case avoids the unit
disc at the origin, from ``(-2, -2)`` heading 0 to the target ``(2, 2)`` (read off its figure).

Choices where the source is open:

- The source's stage cost ``q ||z - z_ref||^2 + ... + r ||u||^2`` is this harness's
  ``1/2 ||r||^2`` with the same weights (``Q``, ``Q0``, ``R`` as printed): every term is halved,
  the minimiser is the same.
- The source enforces the obstacle by an augmented-Lagrangian constraint
  ``sum_t max(0, h(z_t)) = 0``; here it is a path constraint at every stage ``k >= 1`` (hard for
  solvers that take constraints, the exterior penalty ``mu max(0, h)^2`` elsewhere).
- The target pose is the reference ``setpoint``: ``(2, 2, 0)``; a scenario that needs another
  target gives a reference file.
- The heading is not wrapped: its reference is 0 rad and it stays near it on this task.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.checks import checked
from solvers.problem.model import Bounds, Model, ModelInfo, Signal

#: The target pose (x, y, theta) of the source's obstructed example.
TARGET = (2.0, 2.0, 0.0)


@dataclass(frozen=True)
class Parameters:
    """The trailer's geometry."""

    L: float = checked(0.5, gt=0)  # m, hitch to the trailer's centre


@dataclass(frozen=True)
class Limits:
    """The input box and the obstacle."""

    u_max: float = checked(3.0, gt=0)  # m/s, |ux| and |uy|
    obstacle_x: float = checked(0.0)  # m, centre of the disc
    obstacle_y: float = checked(0.0)  # m
    obstacle_r: float = checked(1.0, ge=0)  # m, radius of the disc (0: no obstacle)


class Navigation(Model):
    """OpEn's trailer kinematics with one circular obstacle, forward Euler as in the source."""

    info = ModelInfo(
        name="navigation",
        description="towed trailer reaching a target pose past a circular obstacle (OpEn example)",
        source=(
            "P. Sopasakis, E. Fresk, P. Patrinos, OpEn: Code Generation for Embedded Nonconvex "
            "Optimization, IFAC-PapersOnLine 53(2), 2020; navigation example of its documentation"
        ),
        states=(
            Signal("x", "m", "trailer position"),
            Signal("y", "m", "trailer position"),
            Signal("theta", "rad", "trailer heading"),
        ),
        inputs=(
            Signal("ux", "m/s", "hitch velocity reference"),
            Signal("uy", "m/s", "hitch velocity reference"),
        ),
        parameters=Parameters,
        limits=Limits,
        path=(Signal("obstacle", "m^2", "r^2 - squared distance to the obstacle's centre"),),
        limit_groups={"u_max": ("ux", "uy")},
        tracked=("x", "y", "theta"),
        references=("setpoint",),
        defaults={
            "T": 0.1,
            "Np": 20,
            "Nc": 20,
            "Q": [10.0, 10.0, 0.1],
            "Q0": [200.0, 200.0, 2.0],
            "R": [1.0, 1.0],
            "q0": [-2.0, -2.0, 0.0],
            "integrator": "euler",
        },
    )

    def f(self, x: Any, u: Any, lib: Any = np) -> list:
        """The trailer's kinematics: the heading turns with the hitch velocity across it."""
        L = self.parameters.L
        c, s = lib.cos(x[2]), lib.sin(x[2])
        om = (u[1] * c - u[0] * s) / L
        return [u[0] + L * s * om, u[1] - L * c * om, om]

    def bounds(self) -> Bounds:
        inf = np.full(self.info.nx, np.inf)
        hi_u = np.full(self.info.nu, self.limits.u_max)
        return Bounds(-inf, inf, -hi_u, hi_u)

    def path(self, x: Any, u: Any, lib: Any = np) -> list:
        """``r^2 - |p - c|^2 <= 0``: outside the disc (m^2)."""
        lim: Limits = self.limits
        dx, dy = x[0] - lim.obstacle_x, x[1] - lim.obstacle_y
        return [lim.obstacle_r**2 - dx * dx - dy * dy]

    def reference(self, name: str, t: np.ndarray, period: float) -> np.ndarray:
        """``setpoint``: the target pose at every time."""
        return np.tile(np.array(TARGET), (len(t), 1))
