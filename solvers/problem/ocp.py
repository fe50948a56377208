"""The one optimal-control problem every backend solves, built once with CasADi.

:class:`ProblemSpec` holds the numbers (horizons, weights, limits, ``T``); :class:`OCP` builds from it
the paper's single-shooting problem: eq. 4 (unconstrained), eq. 16 (exterior penalties, eq. 14) or the
same limits as hard constraints. The current state and the reference window enter as the parameter
vector ``p``, so a closed-loop step changes numbers only.

The model (:mod:`solvers.problem.model`) gives the dynamics, discretised by its ``step`` (forward
Euler as in the paper, or RK4), its limits and its input reference; the robot is the default.

Decision vector: the free inputs ``u_0 .. u_{Nc-1}``, stage-major (``w[nu j : nu (j+1)] = u_j``). Inputs after
the control horizon are set by ``blocking``: ``"hold"`` repeats ``u_{Nc-1}`` (the default, a choice:
docs/paper.md#choices-where-the-paper-is-open), ``"zero"`` sets them to zero.

Transcriptions of the same problem for the backends: :meth:`OCP.nlp_single` (the paper's form),
:meth:`OCP.nlp_multiple` (the states as variables) and :meth:`OCP.nlp_stagewise` (multiple shooting
ordered stage by stage, with the held input carried as a state: the layout fatrop reads).

The cost is written as a sum of squares ``J = 1/2 ||r(w, p)||^2`` of weighted residuals (state errors,
inputs, and ``sqrt(2 mu) max(0, h_i)`` for the penalties), which is eq. 4 / eq. 16 term by term and
gives the Gauss-Newton Hessian ``J_r' J_r`` for free. The penalties generalise eq. 14: a box limit
``lo <= s <= hi`` is ``h = (s - c)^2 - r^2`` (``c``, ``r`` its centre and half-width; ``s^2 - hi^2``
for the symmetric limits of eq. 13), a one-sided one ``s - hi`` or ``lo - s``, a path constraint its
own ``h(x, u)``. Hard, a box limit on an input is a bound of the decision vector, one on a state
and a path constraint are rows of ``g``.

Stages: the box limits of states and inputs hold at the stages of ``ProblemSpec.constrained_stages``
(eq. 16 as written), the limits of an input wherever it is a stage's input; a path constraint at
those stages but the first, where it would be fixed by the measured state (the first stage's state
limits are likewise left out of the hard form). At the terminal stage a path constraint reads the
last input.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from solvers.problem import stagewise
from solvers.problem.model import Bounds
from solvers.problem.spec import Blocking, Constraints, ProblemSpec
from solvers.problem.stagewise import StageLayout

__all__ = ["OCP", "Blocking", "Constraints", "ProblemSpec", "StageLayout"]


class OCP:
    """The CasADi construction of one :class:`ProblemSpec`, shared by every backend.

    Attributes:
        spec: the numbers.
        model: the model (``spec.system``); ``nx``, ``nu`` its sizes.
        w, p: the decision and parameter symbols (``SX``).
        residuals: ``r(w, p)`` with ``J = 1/2 ||r||^2``.
        J: the cost expression.
        cost: ``Function(w, p) -> J``.
        cost_grad: ``Function(w, p) -> (J, dJ/dw)`` (reverse mode).
        g, lbg, ubg, lbw, ubw: hard constraints (empty unless ``constraints == "hard"``).
    """

    def __init__(self, spec: ProblemSpec) -> None:
        if spec.Nc < 1 or spec.Nc > spec.Np:
            raise ValueError(f"need 1 <= Nc <= Np, got Nc={spec.Nc}, Np={spec.Np}")
        if spec.constraints == "native":
            raise ValueError('constraints = "native" is resolved per solver (Scenario.problem)')
        self.spec = spec
        self.model = spec.system
        self.nx, self.nu = self.model.info.nx, self.model.info.nu
        self.bounds: Bounds = self.model.bounds()
        self.u_ref = np.asarray(self.model.input_reference(), dtype=float)
        self.w = ca.SX.sym("w", spec.n_u)
        self.p = ca.SX.sym("p", spec.n_p)
        q0, ref = self._unpack_p(self.p)
        inputs = self.stage_inputs(self.w)
        states = [q0]
        for k in range(spec.Np):
            states.append(self.discrete(states[k], inputs[k]))
        self.residuals, g, lbg, ubg = self._terms(states, inputs, ref)
        self.J = 0.5 * ca.sumsqr(self.residuals)
        self.cost = ca.Function("J", [self.w, self.p], [self.J], ["w", "p"], ["J"])
        self.cost_grad = ca.Function(
            "J_grad",
            [self.w, self.p],
            [self.J, ca.gradient(self.J, self.w)],
            ["w", "p"],
            ["J", "g"],
        )
        self.g = g
        self.lbw, self.ubw = self._input_bounds(spec.Nc)
        self.lbg, self.ubg = lbg, ubg

    def discrete(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """The model's step of length ``T`` (its ``integrator``), symbolic."""
        s = self.spec
        return ca.vertcat(*self.model.step(x, u, s.T, s.integrator, lib=ca))

    # -- parameters ----------------------------------------------------------------------------
    def _unpack_p(self, p: ca.SX) -> tuple[ca.SX, ca.SX]:
        nx = self.nx
        return p[:nx], ca.reshape(p[nx:], nx, self.spec.Np + 1)

    def param(self, state: np.ndarray, ref_window: np.ndarray) -> np.ndarray:
        """Pack the measured state and the ``(Np+1, nx)`` reference window into ``p``."""
        return np.concatenate(
            [np.asarray(state, float).ravel(), np.asarray(ref_window, float).ravel()]
        )

    # -- inputs --------------------------------------------------------------------------------
    def stage_inputs(self, w: ca.SX) -> list:
        """``u_0 .. u_{Np-1}`` from the free inputs, by the move-blocking rule."""
        s, nu = self.spec, self.nu
        free = [w[nu * j : nu * (j + 1)] for j in range(s.Nc)]
        zero = ca.SX.zeros(nu)
        return [
            free[min(k, s.Nc - 1)] if (k < s.Nc or s.blocking == "hold") else zero
            for k in range(s.Np)
        ]

    def expand(self, w: np.ndarray) -> np.ndarray:
        """Stage inputs ``(Np, nu)`` of a numeric decision vector."""
        s = self.spec
        free = np.asarray(w, float).reshape(s.Nc, self.nu)
        out = np.zeros((s.Np, self.nu))
        out[: s.Nc] = free
        if s.blocking == "hold":
            out[s.Nc :] = free[-1]
        return out

    def shift(self, w: np.ndarray) -> np.ndarray:
        """The warm start of the next step: the previous solution shifted by one stage.

        ``[u_1, .., u_{Nc-1}, u_{Nc-1}]``; with ``blocking="zero"`` the last becomes zero.
        """
        free = np.asarray(w, float).reshape(self.spec.Nc, self.nu)
        last = free[-1] if self.spec.blocking == "hold" else np.zeros(self.nu)
        return np.vstack([free[1:], last[None, :]]).ravel()

    def _input_bounds(self, n_free: int) -> tuple[np.ndarray, np.ndarray]:
        if self.spec.constraints != "hard":
            inf = np.full(self.nu * n_free, np.inf)
            return -inf, inf
        return np.tile(self.bounds.u_lo, n_free), np.tile(self.bounds.u_hi, n_free)

    # -- cost terms ----------------------------------------------------------------------------
    def _terms(self, states: list, inputs: list, ref: ca.SX) -> tuple[ca.SX, ca.SX, Any, Any]:
        """Weighted residuals (eq. 4 + eq. 14 penalties) and hard-constraint rows with their
        bounds over a trajectory."""
        smooth, pen, g, lbg, ubg = self._pieces(states, inputs, ref)
        c = math.sqrt(2.0 * self.spec.mu)
        return ca.vertcat(*smooth, *[c * ca.fmax(0, h) for h in pen]), g, lbg, ubg

    def _pieces(self, states: list, inputs: list, ref: ca.SX) -> tuple[list, list, ca.SX, Any, Any]:
        """Weighted residuals (eq. 4 + eq. 14 penalties) and hard-constraint rows with their
        bounds, apart: the smooth residuals, each penalty's ``h`` (its residual is
        ``sqrt(2 mu) max(0, h)``, after the smooth ones), the hard rows and their bounds."""
        s = self.spec
        sq, sq0, sr = (np.sqrt(np.asarray(v, float)) for v in (s.Q, s.Q0, s.R))
        shifted = bool(np.any(self.u_ref != 0))
        res = []
        for k in range(s.Np):
            res.append(sq * (states[k] - ref[:, k]))
            res.append(sr * (inputs[k] - self.u_ref) if shifted else sr * inputs[k])
        res.append(sq0 * (states[s.Np] - ref[:, s.Np]))
        g, lbg, ubg = [], [], []
        pen = []
        for k in s.constrained_stages():
            if s.penalised:
                pen.append(self._box_h(states[k], self.bounds.x_lo, self.bounds.x_hi))
                if k < s.Np:
                    pen.append(self._box_h(inputs[k], self.bounds.u_lo, self.bounds.u_hi))
                if k > 0 and self.model.info.path:
                    pen.append(self._path(states[k], inputs[min(k, s.Np - 1)]))
            elif s.constraints == "hard" and k > 0:  # the k = 0 state is measured, not decided
                rows, lo, hi = self._hard_rows(states[k], inputs[min(k, s.Np - 1)])
                g.append(rows)
                lbg.append(lo)
                ubg.append(hi)
        g_all = ca.vertcat(*g) if g else ca.SX(0, 1)
        return res, pen, g_all, _cat(lbg), _cat(ubg)

    @staticmethod
    def _box_h(v: ca.SX, lo: np.ndarray, hi: np.ndarray) -> ca.SX:
        """``h <= 0`` for the finite box limits of the entries of ``v`` (see the module docstring)."""
        rows = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        if not rows.size:
            return ca.SX(0, 1)
        lo, hi = lo[rows], hi[rows]
        if np.all(lo == -hi):  # symmetric: eq. 14 as the paper writes it
            return v[rows.tolist()] ** 2 - hi**2
        out = []
        for i, lo_i, hi_i in zip(rows.tolist(), lo, hi):
            if np.isfinite(lo_i) and np.isfinite(hi_i):
                mid, half = 0.5 * (lo_i + hi_i), 0.5 * (hi_i - lo_i)
                out.append((v[i] - mid) ** 2 - half**2 if mid != 0 else v[i] ** 2 - half**2)
            elif np.isfinite(hi_i):
                out.append(v[i] - hi_i)
            else:
                out.append(lo_i - v[i])
        return ca.vertcat(*out)

    def _path(self, x: ca.SX, u: ca.SX) -> ca.SX:
        return ca.vertcat(*self.model.path(x, u, lib=ca))

    def _hard_rows(self, x: ca.SX, u: ca.SX) -> tuple[ca.SX, np.ndarray, np.ndarray]:
        """One stage's hard rows: its bounded states, then its path constraints."""
        b = self.bounds
        rows = b.state_rows()
        parts, lo, hi = [], [b.x_lo[rows]], [b.x_hi[rows]]
        if rows.size:
            parts.append(x[rows.tolist()])
        n_h = len(self.model.info.path)
        if n_h:
            parts.append(self._path(x, u))
            lo.append(np.full(n_h, -np.inf))
            hi.append(np.zeros(n_h))
        return (ca.vertcat(*parts) if parts else ca.SX(0, 1)), np.concatenate(lo), np.concatenate(hi)

    # -- transcriptions ------------------------------------------------------------------------
    def nlp_single(self) -> dict:
        """Single shooting (the paper's form): decision ``w`` = free inputs."""
        return {
            "x": self.w,
            "p": self.p,
            "f": self.J,
            "g": self.g,
            "lbx": self.lbw,
            "ubx": self.ubw,
            "lbg": self.lbg,
            "ubg": self.ubg,
            "r": self.residuals,
        }

    def nlp_epigraph(self) -> dict:
        """The penalised problem (eq. 16) as a smooth NLP: decision ``[w; s]``, one slack per
        penalty, ``f = 1/2 ||r_smooth||^2 + mu ||s||^2`` subject to ``s >= h``, ``s >= 0``. At its
        optimum ``s = max(0, h)``, so its optimum is the penalised cost's, found without the
        kink of ``max(0, h)^2`` in the second derivative (the harness's tight reference solves
        it where Newton on the penalised cost does not converge). Single shooting."""
        q0, ref = self._unpack_p(self.p)
        inputs = self.stage_inputs(self.w)
        states = [q0]
        for k in range(self.spec.Np):
            states.append(self.discrete(states[k], inputs[k]))
        parts, pen = self._pieces(states, inputs, ref)[:2]
        smooth, h = ca.vertcat(*parts), (ca.vertcat(*pen) if pen else ca.SX(0, 1))
        n_s = h.numel()
        slack = ca.SX.sym("s", n_s)
        inf = np.full(n_s, np.inf)
        return {
            "x": ca.vertcat(self.w, slack),
            "p": self.p,
            "f": 0.5 * ca.sumsqr(smooth) + self.spec.mu * ca.sumsqr(slack),
            "g": slack - h,
            "lbx": np.concatenate([np.full(self.spec.n_u, -np.inf), np.zeros(n_s)]),
            "ubx": np.concatenate([np.full(self.spec.n_u, np.inf), inf]),
            "lbg": np.zeros(n_s),
            "ubg": inf,
            "h": ca.Function("h", [self.w, self.p], [h]),
        }

    def nlp_multiple(self) -> dict:
        """Multiple shooting: decision ``[w; q_1; ..; q_Np]`` with the dynamics as equalities.

        Same cost and limits; the first ``n_u`` entries of its solution are the free inputs.
        """
        s = self.spec
        X = ca.SX.sym("X", self.nx, s.Np)
        q0, ref = self._unpack_p(self.p)
        inputs = self.stage_inputs(self.w)
        states = [q0] + [X[:, k] for k in range(s.Np)]
        r, g_hard, lbg, ubg = self._terms(states, inputs, ref)
        dyn = [X[:, k] - self.discrete(states[k], inputs[k]) for k in range(s.Np)]
        g = ca.vertcat(*dyn, g_hard)
        n_dyn = self.nx * s.Np
        inf = np.full(n_dyn, np.inf)
        return {
            "x": ca.vertcat(self.w, ca.vec(X)),
            "p": self.p,
            "f": 0.5 * ca.sumsqr(r),
            "g": g,
            "lbx": np.concatenate([self.lbw, -inf]),
            "ubx": np.concatenate([self.ubw, inf]),
            "lbg": np.concatenate([np.zeros(n_dyn), lbg]),
            "ubg": np.concatenate([np.zeros(n_dyn), ubg]),
            "r": r,
        }

    def nlp_stagewise(self) -> dict:
        """Stage-wise multiple shooting, the layout fatrop reads (:func:`solvers.problem.
        stagewise.nlp_stagewise`)."""
        return stagewise.nlp_stagewise(self)

    def stage_layout(self) -> StageLayout:
        """Where each stage's state and input sit in :meth:`nlp_stagewise`'s decision vector."""
        return stagewise.stage_layout(self)

    def lift_stagewise(self, w: np.ndarray, p: np.ndarray, layout: StageLayout) -> np.ndarray:
        """A :meth:`nlp_stagewise` start from free inputs (:func:`solvers.problem.stagewise.
        lift_stagewise`)."""
        return stagewise.lift_stagewise(self, w, p, layout)

    def lift(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """A multiple-shooting start from free inputs: the states they predict from ``p``'s state."""
        return np.concatenate([np.asarray(w, float), self.predict(w, p[: self.nx])[1:].ravel()])

    def predict(self, w: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Predicted states ``(Np+1, nx)`` from ``state`` under the free inputs ``w``; a prediction
        that overflows holds inf or NaN from there on, without numpy's warning (its users check)."""
        q = np.asarray(state, float)
        out = [q]
        with np.errstate(over="ignore", invalid="ignore"):
            for u in self.expand(w):
                q = self.model.plant_step(q, u, self.spec.T, self.spec.integrator)
                out.append(q)
        return np.array(out)

    @staticmethod
    def gauss_newton_hessian(nlp: dict, upper: bool = False, matrix: bool = False) -> ca.Function:
        """``hess_lag`` for CasADi nlpsol: ``lam_f J_r' J_r``, full and symmetric, or its upper
        triangle (``upper``: IPOPT asserts "Hessian must be upper triangular"; sqpmethod wants the
        full matrix).

        Written out (``matrix`` False) it is one ``SX`` expression per entry of the product, a
        sum over the residuals: the fastest to evaluate where it is small, but as large as the
        product's multiply-adds (:meth:`gauss_newton_terms`), which single shooting makes grow
        with the cube of the horizon. With ``matrix`` it is the Jacobian's own ``SX`` function
        and a matrix product at run time (``MX``).

        Constraint curvature is left out, the usual Gauss-Newton choice: it is zero for limits on
        the inputs, but not for a state's limit or a path constraint under single shooting (the
        predicted state is nonlinear in the inputs), nor for multiple shooting's dynamics; there
        the exact Hessian (``hessian = "exact"``) is the SQP's that sees it.
        """
        x, p, r = nlp["x"], nlp["p"], nlp["r"]
        Jr = ca.jacobian(r, x)
        if matrix:
            jac = ca.Function("nlp_jac_r", [x, p], [Jr])
            x, p = ca.MX.sym("x", x.sparsity()), ca.MX.sym("p", p.sparsity())
            Jr = jac(x, p)
        sym = ca.MX.sym if matrix else ca.SX.sym
        lam_f, lam_g = sym("lam_f"), sym("lam_g", nlp["g"].numel())
        H = ca.densify(lam_f * ca.mtimes(Jr.T, Jr))
        return ca.Function(
            "nlp_hess_l",
            [x, p, lam_f, lam_g],
            [ca.triu(H) if upper else H],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )

    @staticmethod
    def gauss_newton_terms(nlp: dict) -> int:
        """The multiply-adds of ``J_r' J_r`` written out: ``sum_i nnz(row i of J_r)^2``."""
        rows = ca.jacobian_sparsity(nlp["r"], nlp["x"]).get_triplet()[0]
        return int(np.sum(np.bincount(np.asarray(rows, dtype=np.int64)) ** 2)) if rows else 0


def _cat(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0)
