"""The omnidirectional robot (paper eq. 1-3), discretised by forward Euler.

State ``q = [x, y, theta, vx, vy, omega]`` (position and heading in the world frame, velocities in the
robot frame); input ``u = [ax, ay, atheta]`` (accelerations in the robot frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np

NX = 6
NU = 3


def euler_step(q: Any, u: Any, T: float, lib: Any = np) -> list:
    """One step of eq. 3: ``q+ = q + T f(q, u)``.

    Written once for numbers and symbols alike: ``lib`` supplies ``cos`` and ``sin`` (numpy for the
    plant, casadi for the optimal-control problem). Returns the six next-state entries as a list.
    """
    x, y, th, vx, vy, om = (q[i] for i in range(NX))
    c, s = lib.cos(th), lib.sin(th)
    return [
        x + T * (vx * c - vy * s),
        y + T * (vx * s + vy * c),
        th + T * om,
        vx + T * u[0],
        vy + T * u[1],
        om + T * u[2],
    ]


def plant_step(q: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """The closed-loop plant: the same model as the controller's (no mismatch)."""
    return np.array(euler_step(q, u, T), dtype=float)
