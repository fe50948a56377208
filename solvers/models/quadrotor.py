"""A planar quadrotor (a Crazyflie 2 in the x-z plane): safe-control-gym's ``quadrotor_2D``.

State ``[x, x_dot, z, z_dot, theta, theta_dot]``: horizontal position and altitude (m) with their
rates (m/s), pitch (rad, positive tilting the thrust towards +x) and its rate (rad/s). Input
``[T1, T2]``: the thrusts (N) of the two rotor pairs, each standing for two of the four motors
(``T2 > T1`` turns ``theta`` positive).
The equations (the source's symbolic model)::

    x''     = sin(theta) (T1 + T2) / m
    z''     = cos(theta) (T1 + T2) / m - g
    theta'' = d (T2 - T1) / Iyy,   d = l / sqrt(2)

with the Crazyflie's mass ``m = 0.027 kg``, pitch inertia ``Iyy = 1.4e-5 kg m^2``, arm
``l = 0.0397 m`` (the moment arm of an X frame about the pitch axis is ``l / sqrt(2)``) and
``g = 9.8 m/s^2``. It is underactuated (two inputs, three degrees of freedom: a sideways move needs
a tilt first) and open-loop unstable about hover. Hover takes ``T1 = T2 = m g / 2 = 0.1323 N``;
the cost weighs the inputs' deviation from it.

Limits (the source's ``default_constraint`` on the input and on the state):

- thrust ``T_min <= T_i <= T_max``: the motors' PWM range mapped to thrust, ``k_f n (s pwm + c)^2``
  with ``k_f = 3.16e-10``, ``n = 2`` motors per input, ``s = 0.2685``, ``c = 4070.3`` and
  ``pwm`` in 20000..65535: 0.0563..0.2967 N per input (a thrust-to-weight ratio of 2.24). Both
  bounds are one-sided in effect (``T_min > 0``): an asymmetric box;
- ``|x| <= 2 m``, ``-0.05 <= z <= 2 m`` (the ground plane to the ceiling), ``|x_dot|, |z_dot| <= 30
  m/s``, ``|theta| <= 85 deg``, ``|theta_dot| <= 500 deg/s``.

Source: Z. Yuan, A. W. Hall, S. Zhou, L. Brunke, M. Greeff, J. Panerati, A. P. Schoellig,
"safe-control-gym: a Unified Benchmark Suite for Safe Learning-based Control and Reinforcement
Learning in Robotics", IEEE Robotics and Automation Letters 7(4), 2022, 11142-11149 (its MPC
example on ``quadrotor_2D``): control at 50 Hz (``T = 0.02 s``), horizon 20, RK4 discretisation,
``Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)`` at every stage and at the end, ``R = diag(0.1, 0.1)``,
cost ``1/2 (x - x_r)' Q (x - x_r) + 1/2 (u - u_hover)' R (u - u_hover)``, the limits above as hard
constraints. Its tasks: stabilisation at ``(x, z) = (0, 1)`` from a state drawn uniformly from
``x in [-1, 1]``, ``z in [0.5, 1.5]``, ``theta in [-0.2, 0.2]`` (rates within 0.1), and tracking a
figure eight in the x-z plane, ``x = 0.75 sin(w t)``, ``z = 1 + 0.75 sin(w t) cos(w t)``,
``w = 2 pi / 6 s``, with the reference velocities and zero pitch.

Choices where the source is open: the scenarios start from a corner of the source's
initial-state box instead of a random draw; the figure eight's period is the scenario's
``period`` (6 s in the source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.checks import checked
from solvers.errors import ConfigError
from solvers.problem.model import Bounds, Model, ModelInfo, Signal

#: The stabilisation goal (x, z) of the source's task.
GOAL = (0.0, 1.0)
#: The figure eight's size (m) and centre (x, z) in the source's tracking task.
EIGHT_SCALE = 0.75
EIGHT_CENTRE = (0.0, 1.0)


@dataclass(frozen=True)
class Parameters:
    """The Crazyflie 2's inertial properties (the source's URDF)."""

    m: float = checked(0.027, gt=0)  # kg, mass
    Iyy: float = checked(1.4e-5, gt=0)  # kg m^2, pitch inertia
    arm: float = checked(0.0397, gt=0)  # m, centre to rotor
    g: float = checked(9.8, gt=0)  # m/s^2


@dataclass(frozen=True)
class Limits:
    """The source's input and state limits."""

    T_min: float = checked(0.0563, ge=0)  # N, each input (PWM 20000)
    T_max: float = checked(0.2967, gt=0)  # N, each input (PWM 65535)
    x_max: float = checked(2.0, gt=0)  # m, |x|
    z_min: float = checked(-0.05)  # m, the ground plane
    z_max: float = checked(2.0)  # m
    v_max: float = checked(30.0, gt=0)  # m/s, |x_dot| and |z_dot|
    theta_max: float = checked(math.radians(85.0), gt=0)  # rad, |theta|
    theta_dot_max: float = checked(math.radians(500.0), gt=0)  # rad/s, |theta_dot|

    def __post_init__(self) -> None:
        if not self.T_max > self.T_min:
            raise ConfigError(f"T_max must be > T_min = {self.T_min:g}, got {self.T_max:g}")
        if not self.z_max > self.z_min:
            raise ConfigError(f"z_max must be > z_min = {self.z_min:g}, got {self.z_max:g}")


def figure8(t: np.ndarray, period: float) -> np.ndarray:
    """The source's figure eight in the x-z plane, with its velocities and zero pitch."""
    w = 2 * np.pi / period
    s, c = np.sin(w * t), np.cos(w * t)
    out = np.zeros((len(t), 6))
    out[:, 0] = EIGHT_CENTRE[0] + EIGHT_SCALE * s
    out[:, 1] = EIGHT_SCALE * w * c
    out[:, 2] = EIGHT_CENTRE[1] + EIGHT_SCALE * s * c
    out[:, 3] = EIGHT_SCALE * w * (c * c - s * s)
    return out


class Quadrotor(Model):
    """safe-control-gym's planar quadrotor, two thrusts, RK4 as in the source."""

    info = ModelInfo(
        name="quadrotor",
        description="planar quadrotor (Crazyflie 2, x-z plane), two thrusts (safe-control-gym)",
        source=(
            "Z. Yuan, A. W. Hall, S. Zhou, L. Brunke, M. Greeff, J. Panerati, A. P. Schoellig, "
            "safe-control-gym, IEEE Robotics and Automation Letters 7(4), 2022; quadrotor_2D"
        ),
        states=(
            Signal("x", "m", "horizontal position"),
            Signal("x_dot", "m/s", "horizontal velocity"),
            Signal("z", "m", "altitude"),
            Signal("z_dot", "m/s", "vertical velocity"),
            Signal("theta", "rad", "pitch"),
            Signal("theta_dot", "rad/s", "pitch rate"),
        ),
        inputs=(
            Signal("T1", "N", "thrust of one rotor pair"),
            Signal("T2", "N", "thrust of the other pair (T2 > T1 pitches up)"),
        ),
        parameters=Parameters,
        limits=Limits,
        limit_groups={"thrust": ("T1", "T2"), "v_max": ("x_dot", "z_dot")},
        tracked=("x", "z", "theta"),
        references=("setpoint", "figure8"),
        defaults={
            "T": 0.02,
            "Np": 20,
            "Nc": 20,
            "Q": [5.0, 0.1, 5.0, 0.1, 0.1, 0.1],
            "Q0": [5.0, 0.1, 5.0, 0.1, 0.1, 0.1],
            "R": [0.1, 0.1],
            "q0": [-1.0, 0.0, 0.5, 0.0, 0.2, 0.0],
            "integrator": "rk4",
            "period": 6.0,
        },
    )

    def f(self, x: Any, u: Any, lib: Any = np) -> list:
        """The source's planar rigid body: the summed thrust along the tilted body axis, their
        difference turning it."""
        p: Parameters = self.parameters
        thrust = u[0] + u[1]
        torque = p.arm / math.sqrt(2.0) * (u[1] - u[0])
        return [
            x[1],
            lib.sin(x[4]) * thrust / p.m,
            x[3],
            lib.cos(x[4]) * thrust / p.m - p.g,
            x[5],
            torque / p.Iyy,
        ]

    def bounds(self) -> Bounds:
        lim: Limits = self.limits
        x_hi = np.array(
            [lim.x_max, lim.v_max, lim.z_max, lim.v_max, lim.theta_max, lim.theta_dot_max]
        )
        x_lo = -x_hi
        x_lo[2] = lim.z_min
        return Bounds(x_lo, x_hi, np.full(2, lim.T_min), np.full(2, lim.T_max))

    def reference(self, name: str, t: np.ndarray, period: float) -> np.ndarray:
        """``setpoint``: hover at the source's goal; ``figure8``: the source's figure eight."""
        if name == "figure8":
            return figure8(t, period)
        out = np.zeros((len(t), 6))
        out[:, 0], out[:, 2] = GOAL
        return out

    def input_reference(self) -> np.ndarray:
        """Hover: each pair carries half the weight."""
        p: Parameters = self.parameters
        return np.full(2, 0.5 * p.m * p.g)
