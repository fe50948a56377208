"""The one optimal-control problem every backend solves, built once with CasADi.

:class:`ProblemSpec` holds the numbers (horizons, weights, limits, ``T``); :class:`OCP` builds from it
the paper's single-shooting problem: eq. 4 (unconstrained), eq. 16 (exterior penalties, eq. 14) or the
same limits as hard constraints. The current state and the reference window enter as the parameter
vector ``p``, so a closed-loop step changes numbers only.

Decision vector: the free inputs ``u_0 .. u_{Nc-1}``, stage-major (``w[3j:3j+3] = u_j``). Inputs after
the control horizon are set by ``blocking``: ``"hold"`` repeats ``u_{Nc-1}`` (the default, a choice:
docs/paper.md#choices-where-the-paper-is-open), ``"zero"`` sets them to zero.

Transcriptions of the same problem for the backends: :meth:`OCP.nlp_single` (the paper's form),
:meth:`OCP.nlp_multiple` (the states as variables) and :meth:`OCP.nlp_stagewise` (multiple shooting
ordered stage by stage, with the held input carried as a state: the layout fatrop reads).

The cost is written as a sum of squares ``J = 1/2 ||r(w, p)||^2`` of weighted residuals (state errors,
inputs, and ``sqrt(2 mu) max(0, h_i)`` for the penalties), which is eq. 4 / eq. 16 term by term and
gives the Gauss-Newton Hessian ``J_r' J_r`` for free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from solvers.problem.model import NU, NX, euler_step
from solvers.problem.spec import Blocking, Constraints, Limits, ProblemSpec

__all__ = ["OCP", "Blocking", "Constraints", "Limits", "ProblemSpec", "StageLayout"]


@dataclass(frozen=True)
class StageLayout:
    """Positions in :meth:`OCP.nlp_stagewise`'s decision vector (length ``n``).

    Attributes:
        n: length of the decision vector.
        q_index: ``(Np+1, 6)``, the state ``q_k`` of each stage.
        u_index: ``(Nc*3,)``, the free inputs ``u_0 .. u_{Nc-1}`` (the single-shooting ``w``).
        h_index: ``(Np-Nc+1, 3)``, the held input carried in stages ``k >= Nc`` (empty unless
            ``blocking = "hold"`` and ``Nc < Np``).
        stage_var: the position of stage ``k``'s state among the stage-wise symbols (state, input,
            state, input, .., state, state).
    """

    n: int
    q_index: np.ndarray
    u_index: np.ndarray
    h_index: np.ndarray
    stage_var: tuple[int, ...]


class OCP:
    """The CasADi construction of one :class:`ProblemSpec`, shared by every backend.

    Attributes:
        spec: the numbers.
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
        self.spec = spec
        self.w = ca.SX.sym("w", spec.n_u)
        self.p = ca.SX.sym("p", spec.n_p)
        q0, ref = self._unpack_p(self.p)
        inputs = self.stage_inputs(self.w)
        states = [q0]
        for k in range(spec.Np):
            states.append(ca.vertcat(*euler_step(states[k], inputs[k], spec.T, lib=ca)))
        self.residuals, g = self._terms(states, inputs, ref)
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
        n_g = g.numel()
        sb = np.tile(spec.limits.state_bounds(), n_g // 3) if n_g else np.zeros(0)
        self.lbg, self.ubg = -sb, sb

    # -- parameters ----------------------------------------------------------------------------
    def _unpack_p(self, p: ca.SX) -> tuple[ca.SX, ca.SX]:
        return p[:NX], ca.reshape(p[NX:], NX, self.spec.Np + 1)

    def param(self, state: np.ndarray, ref_window: np.ndarray) -> np.ndarray:
        """Pack the measured state and the ``(Np+1, 6)`` reference window into ``p``."""
        return np.concatenate(
            [np.asarray(state, float).ravel(), np.asarray(ref_window, float).ravel()]
        )

    # -- inputs --------------------------------------------------------------------------------
    def stage_inputs(self, w: ca.SX) -> list:
        """``u_0 .. u_{Np-1}`` from the free inputs, by the move-blocking rule."""
        s = self.spec
        free = [w[NU * j : NU * (j + 1)] for j in range(s.Nc)]
        zero = ca.SX.zeros(NU)
        return [
            free[min(k, s.Nc - 1)] if (k < s.Nc or s.blocking == "hold") else zero
            for k in range(s.Np)
        ]

    def expand(self, w: np.ndarray) -> np.ndarray:
        """Stage inputs ``(Np, 3)`` of a numeric decision vector."""
        s = self.spec
        free = np.asarray(w, float).reshape(s.Nc, NU)
        out = np.zeros((s.Np, NU))
        out[: s.Nc] = free
        if s.blocking == "hold":
            out[s.Nc :] = free[-1]
        return out

    def shift(self, w: np.ndarray) -> np.ndarray:
        """The warm start of the next step: the previous solution shifted by one stage.

        ``[u_1, .., u_{Nc-1}, u_{Nc-1}]``; with ``blocking="zero"`` the last becomes zero.
        """
        free = np.asarray(w, float).reshape(self.spec.Nc, NU)
        last = free[-1] if self.spec.blocking == "hold" else np.zeros(NU)
        return np.vstack([free[1:], last[None, :]]).ravel()

    def _input_bounds(self, n_free: int) -> tuple[np.ndarray, np.ndarray]:
        if self.spec.constraints != "hard":
            inf = np.full(NU * n_free, np.inf)
            return -inf, inf
        b = np.tile(self.spec.limits.input_bounds(), n_free)
        return -b, b

    # -- cost terms ----------------------------------------------------------------------------
    def _terms(self, states: list, inputs: list, ref: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Weighted residuals (eq. 4 + eq. 14 penalties) and hard-constraint rows over a trajectory."""
        s = self.spec
        sq, sq0, sr = (np.sqrt(np.asarray(v, float)) for v in (s.Q, s.Q0, s.R))
        res = []
        for k in range(s.Np):
            res.append(sq * (states[k] - ref[:, k]))
            res.append(sr * inputs[k])
        res.append(sq0 * (states[s.Np] - ref[:, s.Np]))
        g = []
        lim_q, lim_u = s.limits.state_bounds(), s.limits.input_bounds()
        for k in s.constrained_stages():
            vel = states[k][3:6]
            if s.penalised:
                c = math.sqrt(2.0 * s.mu)
                res.append(c * ca.fmax(0, vel**2 - lim_q**2))
                if k < s.Np:
                    res.append(c * ca.fmax(0, inputs[k] ** 2 - lim_u**2))
            elif s.constraints == "hard" and k > 0:  # the k = 0 state is measured, not decided
                g.append(vel)
        return ca.vertcat(*res), (ca.vertcat(*g) if g else ca.SX(0, 1))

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

    def nlp_multiple(self) -> dict:
        """Multiple shooting: decision ``[w; q_1; ..; q_Np]`` with the dynamics as equalities.

        Same cost and limits; the first ``n_u`` entries of its solution are the free inputs.
        """
        s = self.spec
        X = ca.SX.sym("X", NX, s.Np)
        q0, ref = self._unpack_p(self.p)
        inputs = self.stage_inputs(self.w)
        states = [q0] + [X[:, k] for k in range(s.Np)]
        r, g_hard = self._terms(states, inputs, ref)
        dyn = [
            X[:, k] - ca.vertcat(*euler_step(states[k], inputs[k], s.T, lib=ca))
            for k in range(s.Np)
        ]
        g = ca.vertcat(*dyn, g_hard)
        n_dyn = NX * s.Np
        inf = np.full(NX * s.Np, np.inf)
        return {
            "x": ca.vertcat(self.w, ca.vec(X)),
            "p": self.p,
            "f": 0.5 * ca.sumsqr(r),
            "g": g,
            "lbx": np.concatenate([self.lbw, -inf]),
            "ubx": np.concatenate([self.ubw, inf]),
            "lbg": np.concatenate([np.zeros(n_dyn), self.lbg]),
            "ubg": np.concatenate([np.zeros(n_dyn), self.ubg]),
            "r": r,
        }

    def nlp_stagewise(self) -> dict:
        """Stage-wise multiple shooting: the layout that fatrop's structure detection reads.

        Same cost and limits as :meth:`nlp_single`, with the decision ordered stage by stage:
        ``q_0, u_0, q_1, u_1, .., q_{Nc-1}, u_{Nc-1}``, then one state per stage ``k >= Nc`` and no
        input: ``[q_k; h_k]``, ``h_k`` the held input (``blocking = "hold"``), or ``q_k`` alone
        (``"zero"``). ``q_0`` is a variable pinned to ``p``'s state by an equality, and the held
        input is carried as a state (``h_{k+1} = h_k``, ``h_Nc = u_{Nc-1}``), so that every
        constraint links one stage to the next only. Move blocking written as :meth:`nlp_multiple`
        writes it (stage ``k >= Nc`` using ``u_{Nc-1}``, a variable of an earlier stage) breaks
        fatrop's detection: "constraint found depending on a state of the previous interval".

        Constraints, in this order: the pin, then for each stage ``k`` the dynamics into stage
        ``k+1`` and stage ``k``'s hard velocity limits (fatrop wants a stage's path constraints after
        its dynamics); hard input limits are bounds on ``u_k``.

        Returns the keys of :meth:`nlp_multiple`, plus ``equality`` (one flag per row of ``g``) and
        ``u_index`` (where the free inputs sit in ``x``; :meth:`lift_stagewise` is the start).
        """
        s = self.spec
        q0, ref = self._unpack_p(self.p)
        lay = self.stage_layout()
        hold = lay.h_index.size > 0
        stage_vars, states, inputs = [], [], []
        lbx, ubx = [], []
        for k in range(s.Np + 1):
            x = ca.SX.sym(f"x{k}", NX + (NU if hold and k >= s.Nc else 0))
            stage_vars.append(x)
            states.append(x[:NX])
            lbx.append(np.full(x.numel(), -np.inf))
            ubx.append(np.full(x.numel(), np.inf))
            if k < s.Nc:
                u = ca.SX.sym(f"u{k}", NU)
                stage_vars.append(u)
                inputs.append(u)
                lo, hi = self._input_bounds(1)
                lbx.append(lo)
                ubx.append(hi)
            elif k < s.Np:
                inputs.append(x[NX:] if hold else ca.SX.zeros(NU))
        r, _ = self._terms(states, inputs, ref)
        hard_at = {k for k in s.constrained_stages() if k > 0} if s.constraints == "hard" else set()
        lim_q = s.limits.state_bounds()
        rows, equality, lbg, ubg = [states[0] - q0], [True] * NX, [np.zeros(NX)], [np.zeros(NX)]
        for k in range(s.Np + 1):
            if k < s.Np:
                nxt = ca.vertcat(*euler_step(states[k], inputs[k], s.T, lib=ca))
                if hold and k + 1 >= s.Nc:
                    nxt = ca.vertcat(nxt, inputs[k])
                nxt_state = stage_vars[lay.stage_var[k + 1]]
                rows.append(nxt_state - nxt)
                equality += [True] * nxt.numel()
                lbg.append(np.zeros(nxt.numel()))
                ubg.append(np.zeros(nxt.numel()))
            if k in hard_at:
                rows.append(states[k][3:6])
                equality += [False] * 3
                lbg.append(-lim_q)
                ubg.append(lim_q)
        return {
            "x": ca.vertcat(*stage_vars),
            "p": self.p,
            "f": 0.5 * ca.sumsqr(r),
            "g": ca.vertcat(*rows),
            "lbx": np.concatenate(lbx),
            "ubx": np.concatenate(ubx),
            "lbg": np.concatenate(lbg),
            "ubg": np.concatenate(ubg),
            "r": r,
            "equality": equality,
            "u_index": lay.u_index,
        }

    def stage_layout(self) -> StageLayout:
        """Where each stage's state and input sit in :meth:`nlp_stagewise`'s decision vector."""
        s = self.spec
        hold = s.blocking == "hold" and s.Np > s.Nc
        q_index, u_index, h_index = [], [], []
        i = 0
        for k in range(s.Np + 1):
            q_index.append(np.arange(i, i + NX))
            i += NX
            if hold and k >= s.Nc:
                h_index.append(np.arange(i, i + NU))
                i += NU
            if k < s.Nc:
                u_index.append(np.arange(i, i + NU))
                i += NU
        return StageLayout(
            n=i,
            q_index=np.array(q_index),
            u_index=np.concatenate(u_index),
            h_index=np.array(h_index, dtype=int).reshape(-1, NU),
            stage_var=tuple(k + min(k, s.Nc) for k in range(s.Np + 1)),
        )

    def lift_stagewise(self, w: np.ndarray, p: np.ndarray, layout: StageLayout) -> np.ndarray:
        """A :meth:`nlp_stagewise` start from free inputs: the states they predict from ``p``'s
        state, the inputs, and the held input."""
        x = np.empty(layout.n)
        x[layout.q_index] = self.predict(w, p[:NX])
        x[layout.u_index] = w
        if layout.h_index.size:
            x[layout.h_index] = np.asarray(w, float)[-NU:]
        return x

    def lift(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """A multiple-shooting start from free inputs: the states they predict from ``p``'s state."""
        return np.concatenate([np.asarray(w, float), self.predict(w, p[:NX])[1:].ravel()])

    def predict(self, w: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Predicted states ``(Np+1, 6)`` from ``state`` under the free inputs ``w``."""
        q = np.asarray(state, float)
        out = [q]
        for u in self.expand(w):
            q = np.array(euler_step(q, u, self.spec.T))
            out.append(q)
        return np.array(out)

    @staticmethod
    def gauss_newton_hessian(nlp: dict, upper: bool = False) -> ca.Function:
        """``hess_lag`` for CasADi nlpsol: ``lam_f J_r' J_r``, full and symmetric, or its upper
        triangle (``upper``: IPOPT asserts "Hessian must be upper triangular"; sqpmethod wants the
        full matrix).

        Constraint curvature is left out (zero for single shooting, whose limits are linear in the
        inputs; the usual Gauss-Newton choice for multiple shooting's dynamics).
        """
        x, p, r = nlp["x"], nlp["p"], nlp["r"]
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", nlp["g"].numel())
        Jr = ca.jacobian(r, x)
        H = ca.densify(lam_f * ca.mtimes(Jr.T, Jr))
        return ca.Function(
            "nlp_hess_l",
            [x, p, lam_f, lam_g],
            [ca.triu(H) if upper else H],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )
