"""The omnidirectional robot of the paper (eq. 1-3), the library's first model.

State ``q = [x, y, theta, vx, vy, omega]`` (position and heading in the world frame, velocities in the
robot frame); input ``u = [ax, ay, atheta]`` (accelerations in the robot frame). The limits are eq. 13's,
symmetric as the paper's Remark 1 allows: ``|vx|, |vy| <= vmax``, ``|omega| <= wmax``,
``|ax|, |ay| <= atmax``, ``|atheta| <= anmax``. Its references are the paper's figure eights (eq. 21
and eq. 23).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.checks import checked
from solvers.problem.model import Bounds, Model, ModelInfo, Signal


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


def eight(t: np.ndarray, P: float) -> np.ndarray:
    """Eq. 21: ``xd = -2 sin(2 pi t/P)``, ``yd = sin(4 pi t/P)``, ``vd = (xd', yd')``, heading zero."""
    a, b = 2 * np.pi / P, 4 * np.pi / P
    out = np.zeros((len(t), 6))
    out[:, 0] = -2 * np.sin(a * t)
    out[:, 1] = np.sin(b * t)
    out[:, 3] = -2 * a * np.cos(a * t)
    out[:, 4] = b * np.cos(b * t)
    return out


def eight_heading(t: np.ndarray, P: float) -> np.ndarray:
    """Eq. 23: ``xd = 0.5 sin(4 pi t/P)``, ``yd = 1.5 sin(2 pi t/P)``, facing along the path.

    The paper prints ``theta_d = tan(yd'/xd') + k pi``; it is read as the direction of travel,
    ``atan2(yd', xd')`` unwrapped to stay continuous (a choice: docs/paper.md#choices-where-the-paper-is-open), so that ``vxd = |vd| > 0`` and
    ``vyd = 0`` hold in the robot frame. ``omega_d`` is its exact time derivative.
    """
    a, b = 4 * np.pi / P, 2 * np.pi / P
    dx, dy = 0.5 * a * np.cos(a * t), 1.5 * b * np.cos(b * t)
    ddx, ddy = -0.5 * a * a * np.sin(a * t), -1.5 * b * b * np.sin(b * t)
    out = np.zeros((len(t), 6))
    out[:, 0] = 0.5 * np.sin(a * t)
    out[:, 1] = 1.5 * np.sin(b * t)
    out[:, 2] = np.unwrap(np.arctan2(dy, dx))
    out[:, 3] = np.hypot(dx, dy)
    out[:, 5] = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    return out


class Robot(Model):
    """The paper's omnidirectional robot (eq. 1-3), discretised by forward Euler (eq. 3)."""

    info = ModelInfo(
        name="robot",
        description="omnidirectional robot: planar pose, velocities in the robot frame (the paper's)",
        source=(
            "M. El-Sayyah, M. Saad, M. Saad, IEEE Access 13, 2025, doi 10.1109/ACCESS.2025.3583596, "
            "eq. 1-3 and 13"
        ),
        states=(
            Signal("x", "m", "position, world frame"),
            Signal("y", "m", "position, world frame"),
            Signal("theta", "rad", "heading"),
            Signal("vx", "m/s", "velocity, robot frame"),
            Signal("vy", "m/s", "velocity, robot frame"),
            Signal("omega", "rad/s", "turn rate"),
        ),
        inputs=(
            Signal("ax", "m/s^2", "acceleration, robot frame"),
            Signal("ay", "m/s^2", "acceleration, robot frame"),
            Signal("atheta", "rad/s^2", "angular acceleration"),
        ),
        limits=Limits,
        # the tables report a breach per limit of eq. 13, named after its scenario key
        limit_groups={
            "vmax": ("vx", "vy"),
            "wmax": ("omega",),
            "atmax": ("ax", "ay"),
            "anmax": ("atheta",),
        },
        tracked=("x", "y", "theta"),
        references=("eight", "eight_heading"),
        defaults={
            # the start-up transient of the figure eights: from 5 s on, every converged solver's
            # position errors are at their level of the rest of the run
            # (docs/paper.md#metrics-eq-22)
            "settle_s": 5.0,
            # a position error of 1 m is the size of the figure itself (eq. 21's y amplitude,
            # twice eq. 23's x amplitude) and three times the largest start of the scenarios
            # (0.35 m); the heading is not bounded
            "lost_track": (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        },
        handwritten_gradient=True,
    )

    def f(self, x: Any, u: Any, lib: Any = np) -> list:
        """Eq. 1-2: the pose turns the robot-frame velocities into the world frame; the inputs are
        the accelerations."""
        th, vx, vy, om = x[2], x[3], x[4], x[5]
        c, s = lib.cos(th), lib.sin(th)
        return [vx * c - vy * s, vx * s + vy * c, om, u[0], u[1], u[2]]

    def bounds(self) -> Bounds:
        inf = np.inf
        lim: Limits = self.limits
        hi_x = np.array([inf, inf, inf, *lim.state_bounds()])
        hi_u = lim.input_bounds()
        return Bounds(-hi_x, hi_x, -hi_u, hi_u)

    def reference(self, name: str, t: np.ndarray, period: float) -> np.ndarray:
        return {"eight": eight, "eight_heading": eight_heading}[name](t, period)

    def rest(self) -> tuple[np.ndarray, np.ndarray]:
        """At rest at the origin (its references move)."""
        return np.zeros(6), np.zeros(3)
