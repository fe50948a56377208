"""The hanging chain of masses (Kouzoupis, Frison, Zanelli and Diehl 2018; acados' ``chain_mass``).

``n`` point masses hang in a chain of ``n - 1`` springs. The first mass is fixed at the origin; the
last one is the actuator: its velocity is the input. The masses between them (``M = n - 2`` of
them) move under gravity and the spring forces. The task: bring the chain, pushed out of its rest
position, back to rest without any mass crossing a wall in the ``y`` direction.

State (``nx = 6 n - 9``): the positions ``p_1 .. p_M`` of the intermediate masses and ``p_{M+1}``
of the last one (m), then the velocities ``v_1 .. v_M`` of the intermediate masses (m/s), each
``(x, y, z)``, in that order (acados' order). Input (``nu = 3``): ``u``, the last mass's velocity
(m/s). With ``p_0 = 0`` and, for each spring ``i = 1 .. M+1`` between masses ``i - 1`` and ``i``,
``d_i = p_i - p_{i-1}`` and the force per unit mass ``F_i = (D/m) (1 - L / |d_i|) d_i``::

    dp_i/dt     = v_i                              (i = 1 .. M)
    dp_{M+1}/dt = u
    dv_i/dt     = F_{i+1} - F_i - g e_z            (i = 1 .. M)

with ``m`` the mass of each ball (kg), ``D`` the spring constant (N/m), ``L`` the spring's rest
length (m) and ``g`` the gravity (m/s^2): acados' values, ``m = 0.033``, ``D = 1``, ``L = 0.033``,
``g = 9.81`` (its damping constant is declared there but not used in the dynamics, nor here).

Limits: ``|u_j| <= umax = 1`` m/s and the wall ``y_i >= y_wall = -0.05`` m for every moving mass
(the ``M`` intermediate and the last; acados softens it with slacks, here it is hard where a solver
takes constraints and an exterior penalty elsewhere). The set point is the rest position: the last
mass at ``(6 L (M + 1), 0, 0)``, the intermediate masses where the forces balance (solved by
Newton's method, :func:`rest_position`), every velocity zero, the input zero.

Settings (acados' ``get_chain_params`` and ``run_nominal_control``): ``Ts = 0.2`` s, ``N = 40``, a
closed loop of 5 s, started from the rest position after five samples of ``u = (-1, 1, 1)``
(:func:`initial_offset`). acados' cost is
``sum_k Ts 1/2 |y_k - y_ref|^2_W + 1/2 |x_N - x_ref|^2_{W_N}`` with
``W = 2 diag(q, 0.01, 0.01, 0.01)``, ``W_N = 2 diag(q)``, ``q = 1`` on every state but the last
mass's position, where it is ``M + 1``; this harness's cost has no ``Ts`` factor, so
``Q = 2 Ts q``, ``R = 0.02 Ts``, ``Q0 = 2 q``. Choices where the source is open or differs:

- acados integrates with a two-stage Gauss-Legendre method over two substeps per sample, in the
  controller and in the plant; here both use the contract's RK4 step (one step a sample);
- acados' plant adds a random disturbance to the intermediate masses' accelerations at every sample
  (uniform in a ball of radius 0.1 m/s^2); the contract's plant has no process disturbance, so the
  scenarios start from the source's initial offset and run the nominal plant;
- the number of masses sets the sizes, and a model's sizes are fixed by its class: each chain
  length is its own model (:data:`CHAINS`; ``chain_mass_3`` with ``nx = 9`` and ``chain_mass_6``
  with ``nx = 27`` are registered, acados' example runs three).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.checks import checked
from solvers.problem.model import Bounds, Model, ModelInfo, Signal

SOURCE = (
    "D. Kouzoupis, G. Frison, A. Zanelli, M. Diehl, 'Recent advances in quadratic programming "
    "algorithms for nonlinear model predictive control', Vietnam J. Math. 46, 2018, doi "
    "10.1007/s10013-018-0311-1; acados examples/acados_python/chain_mass"
)

TS = 0.2  # s, the source's sampling time
N_HORIZON = 40  # the source's horizon
U_INIT = (-1.0, 1.0, 1.0)  # m/s, the input that pushes the chain away from rest
N_INIT = 5  # samples of U_INIT before the closed loop starts


@dataclass(frozen=True)
class Parameters:
    """acados' chain parameters."""

    m: float = checked(0.033, gt=0)  # kg, each ball
    D: float = checked(1.0, gt=0)  # N/m, spring constant
    L: float = checked(0.033, gt=0)  # m, rest length of each spring
    g: float = checked(9.81, ge=0)  # m/s^2, gravity (along -z)


@dataclass(frozen=True)
class Limits:
    """The input box and the wall."""

    umax: float = checked(1.0, gt=0)  # m/s, |u_x|, |u_y|, |u_z| of the last mass
    y_wall: float = checked(-0.05)  # m, every moving mass keeps y >= y_wall


def sizes(n_mass: int) -> tuple[int, int]:
    """``(M, nx)``: the intermediate masses and the state size of a chain of ``n_mass``."""
    M = n_mass - 2
    return M, 3 * (2 * M + 1)


def accelerations(pos: np.ndarray, p: Parameters) -> np.ndarray:
    """``dv/dt`` of the intermediate masses (``(M, 3)``) from the positions ``pos`` (``(M+1, 3)``,
    the intermediate and the last mass): :meth:`ChainMass.f`'s forces on numpy arrays, for
    :func:`rest_position`."""
    d = np.diff(np.vstack([np.zeros(3), pos]), axis=0)  # spring i: p_i - p_{i-1}
    F = (p.D / p.m) * (1.0 - p.L / np.linalg.norm(d, axis=1))[:, None] * d
    acc = F[1:] - F[:-1]
    acc[:, 2] -= p.g
    return acc


def rest_position(n_mass: int, p: Parameters) -> np.ndarray:
    """The rest state: the last mass at ``(6 L (M+1), 0, 0)``, the intermediate masses where
    :func:`accelerations` vanish (Newton's method with a finite-difference Jacobian and a
    backtracking step, from the masses evenly spaced on the straight line), velocities zero.

    Raises:
        RuntimeError: Newton's method did not bring the forces below 1e-10 m/s^2.
    """
    M, nx = sizes(n_mass)
    end = np.array([6.0 * p.L * (M + 1), 0.0, 0.0])
    x = np.outer(np.arange(1, M + 1) / (M + 1), end).ravel()

    def residual(z: np.ndarray) -> np.ndarray:
        return accelerations(np.vstack([z.reshape(M, 3), end]), p).ravel()

    r = residual(x)
    for _ in range(100):
        if np.max(np.abs(r)) < 1e-10:
            break
        h = 1e-7
        J = np.column_stack(
            [(residual(x + h * e) - residual(x - h * e)) / (2 * h) for e in np.eye(3 * M)]
        )
        dx = np.linalg.solve(J, -r)
        t = 1.0
        while t > 1e-6 and np.linalg.norm(residual(x + t * dx)) >= np.linalg.norm(r):
            t *= 0.5
        x = x + t * dx
        r = residual(x)
    if np.max(np.abs(r)) >= 1e-10:
        raise RuntimeError(
            f"chain of {n_mass} masses: no rest position (|F| = {np.max(np.abs(r)):.2e} m/s^2)"
        )
    out = np.zeros(nx)
    out[: 3 * (M + 1)] = np.concatenate([x, end])
    return out


class ChainMass(Model):
    """The hanging chain; a subclass per number of masses (:func:`chain_class`) sets ``n_mass``
    and ``info``."""

    n_mass: int = 0

    def f(self, x: Any, u: Any, lib: Any = np) -> list:
        """Positions move with the velocities (the last mass with the input); the intermediate
        masses accelerate by the spring forces on either side and gravity."""
        p: Parameters = self.parameters
        M = self.n_mass - 2
        k = p.D / p.m
        pos = [[0.0, 0.0, 0.0]] + [[x[3 * i + j] for j in range(3)] for i in range(M + 1)]
        forces = []
        for i in range(1, M + 2):  # the spring between masses i - 1 and i
            d = [pos[i][j] - pos[i - 1][j] for j in range(3)]
            scale = k * (1.0 - p.L / lib.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
            forces.append([scale * dj for dj in d])
        vel = [x[3 * (M + 1) + i] for i in range(3 * M)]
        acc = []
        for i in range(M):
            for j in range(3):
                acc.append(forces[i + 1][j] - forces[i][j] - (p.g if j == 2 else 0.0))
        return [*vel, u[0], u[1], u[2], *acc]

    def bounds(self) -> Bounds:
        lim: Limits = self.limits
        M, nx = sizes(self.n_mass)
        x_lo, x_hi = np.full(nx, -np.inf), np.full(nx, np.inf)
        x_lo[1 : 3 * (M + 1) : 3] = lim.y_wall
        u_hi = np.full(3, lim.umax)
        return Bounds(x_lo, x_hi, -u_hi, u_hi)

    def rest_state(self) -> np.ndarray:
        """The rest state (:func:`rest_position`) with this model's parameters."""
        return _rest(self.n_mass, self.parameters)

    def reference(self, name: str, t: np.ndarray, period: float) -> np.ndarray:
        return np.tile(self.rest_state(), (len(t), 1))


_REST: dict[tuple[int, Parameters], np.ndarray] = {}


def _rest(n_mass: int, p: Parameters) -> np.ndarray:
    """:func:`rest_position`, solved once per chain length and parameters."""
    key = (n_mass, p)
    if key not in _REST:
        _REST[key] = rest_position(n_mass, p)
    return _REST[key].copy()


def initial_offset(model: ChainMass, T: float = TS) -> np.ndarray:
    """The source's initial state: the rest position after :data:`N_INIT` RK4 steps of length
    ``T`` under :data:`U_INIT` (the scenarios' ``q0``)."""
    x = model.rest_state()
    for _ in range(N_INIT):
        x = model.plant_step(x, np.array(U_INIT), T, "rk4")
    return x


def _signals(n_mass: int) -> tuple[tuple[Signal, ...], tuple[str, ...]]:
    """The states of a chain of ``n_mass`` (positions ``x1 .. z{M+1}``, velocities ``vx1 ..
    vzM``) and the position names."""
    M, _ = sizes(n_mass)
    pos = [
        Signal(f"{c}{i}", "m", f"{c} of mass {i}" + (" (the actuated end)" if i == M + 1 else ""))
        for i in range(1, M + 2)
        for c in "xyz"
    ]
    vel = [
        Signal(f"v{c}{i}", "m/s", f"velocity {c} of mass {i}")
        for i in range(1, M + 1)
        for c in "xyz"
    ]
    return (*pos, *vel), tuple(s.name for s in pos)


def chain_class(n_mass: int) -> type[ChainMass]:
    """The model class of a chain of ``n_mass`` masses (3 to 6), named ``chain_mass_<n_mass>``.

    Raises:
        ValueError: fewer than three masses (no mass between the fixed one and the end).
    """
    if n_mass < 3:
        raise ValueError(f"a chain needs at least 3 masses, got {n_mass}")
    M, nx = sizes(n_mass)
    states, positions = _signals(n_mass)
    q = [1.0] * nx
    q[3 * M : 3 * (M + 1)] = [float(M + 1)] * 3  # the source's strong weight on the end mass
    info = ModelInfo(
        name=f"chain_mass_{n_mass}",
        description=(
            f"hanging chain of {n_mass} masses, end velocity as input, a wall in y "
            f"(nx = {nx}, acados chain_mass)"
        ),
        source=SOURCE,
        states=states,
        inputs=tuple(Signal(f"u{c}", "m/s", f"velocity {c} of the end mass") for c in "xyz"),
        parameters=Parameters,
        limits=Limits,
        limit_groups={
            "umax": ("ux", "uy", "uz"),
            "y_wall": tuple(f"y{i}" for i in range(1, M + 2)),
        },
        tracked=positions,
        references=("rest",),
        defaults={
            "T": TS,
            "Np": N_HORIZON,
            "Nc": N_HORIZON,
            "Q": tuple(2 * TS * v for v in q),
            "Q0": tuple(2 * v for v in q),
            "R": (0.02 * TS,) * 3,
            "mu": 1000.0,
            "integrator": "rk4",
            "constraints": "native",
            "period": 5.0,
            "duration": 5.0,
        },
    )
    name = f"ChainMass{n_mass}"
    cls = type(name, (ChainMass,), {"n_mass": n_mass, "info": info, "__doc__": info.description})
    cls.__module__ = __name__
    cls.__qualname__ = name
    q0 = tuple(float(v) for v in initial_offset(cls()))  # the source's start, at nominal values
    cls.info = dataclasses.replace(info, defaults={**info.defaults, "q0": q0})
    return cls


ChainMass3 = chain_class(3)
ChainMass4 = chain_class(4)
ChainMass5 = chain_class(5)
ChainMass6 = chain_class(6)

#: The chain of each length, by its number of masses.
CHAINS: dict[int, type[ChainMass]] = {3: ChainMass3, 4: ChainMass4, 5: ChainMass5, 6: ChainMass6}
