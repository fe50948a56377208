"""The shared cost and its gradient stage by stage, as C: ``double f(w, p, g)`` whose code does not
grow with the horizon.

The flat form (:func:`solvers.compiled.codegen.c_source`) is one CasADi expression of the whole
single-shooting horizon and its reverse-mode gradient, written out as one C function without
loops: fast to run, but gcc's time on one function grows faster than the function, so a long
horizon or a large model takes minutes to compile. Here the same cost is cut into stages, as
:mod:`solvers.compiled.gn_stages` cuts the residuals: stage ``k`` holds the rows of the OCP's
residual vector (``OCP._terms``: weighted errors, inputs, penalties, path constraints) that read
the state ``q_k`` and the input ``u_k`` (at the terminal stage ``k = Np``: the last input
``u_{Np-1}``, which its path constraints read), and maps ``q_{k+1} = F(q_k, u_k)``. Generated C:

- ``step(q, u) -> q+``, the model's step (``OCP.discrete``);
- per kind of stage (stages whose rows are the same expressions of their own symbols share one),
  ``stage(q, u, p_k, l) -> (c, l_q, g_u)``: its cost ``c = 1/2 ||r_k||^2`` and the gradient of
  ``c + l' F(q, u)`` over ``q`` and ``u`` (CasADi's reverse mode on the stage alone; no ``F``
  term at the terminal stage);

and a C loop over them, the wrapper ``double nmpcbench_cost_grad(w, p, g)`` that RCPROP's kernel
calls (the flat form's name and signature): a forward pass of ``step`` from the measured state under
the free inputs (move blocking as :meth:`~solvers.problem.ocp.OCP.expand` sets it), then a backward
pass of costates from ``l_{Np+1} = 0``, ``l_k = l_q`` of stage ``k`` given ``l_{k+1}``, each stage
adding its ``g_u`` to the free input it uses (a held input collects every stage that holds it, a
zero input none) and its ``c`` to ``J``. The same cost and gradient as the flat form to rounding
(the sums run in another order). Its C is the same size at every horizon (but for three tables of
``Np + 1`` integers), and the work per evaluation is the flat form's plus one more ``step`` per
stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from solvers.compiled import codegen


@dataclass(frozen=True)
class CostStages:
    """The stages of one OCP's cost.

    Attributes:
        nx, nu, Np, n_u: state and input sizes, prediction horizon, free inputs.
        step: ``(q, u) -> q+``.
        kinds: the distinct stage functions ``(q, u, p_k, l) -> (c, l_q, g_u)``, outputs dense.
        kind_of: per stage ``0..Np``, its function in ``kinds``.
        p_offset: per stage ``0..Np``, where its parameters ``p_k`` start in ``p``.
        q0_offset: where the measured state starts in ``p``.
        u_offset: per stage ``0..Np``, where the input it reads starts in ``w`` (-1: zero); the
            terminal stage reads the last stage's input.
    """

    nx: int
    nu: int
    Np: int
    n_u: int
    step: ca.Function
    kinds: tuple[ca.Function, ...]
    kind_of: tuple[int, ...]
    p_offset: tuple[int, ...]
    q0_offset: int
    u_offset: tuple[int, ...]

    @property
    def functions(self) -> tuple[ca.Function, ...]:
        """Every generated function: the step, then the kinds."""
        return (self.step, *self.kinds)


def cost_stages(ocp) -> CostStages:
    """The stages of ``ocp``'s cost: its rows (``ocp._terms``) over a trajectory of independent
    symbols, each row given to the stage of the latest state or input it reads (a row that reads
    neither, a constant, to the stage of the row before it), in the OCP's order within a stage."""
    s = ocp.spec
    nx, nu, Np = ocp.nx, ocp.nu, s.Np
    X = [ca.SX.sym(f"q{k}", nx) for k in range(Np + 1)]
    U = [ca.SX.sym(f"u{k}", nu) for k in range(Np)]
    P = ca.SX.sym("p", s.n_p)
    q0, ref = ocp._unpack_p(P)
    r = ocp._terms(X, U, ref)[0]
    q0_cols = ca.jacobian_sparsity(q0, P).get_col()
    q0_offset = q0_cols[0] if q0_cols else 0
    if list(q0_cols) != list(range(q0_offset, q0_offset + nx)):
        raise ValueError(f"the measured state is not {nx} consecutive entries of p")
    # the stage of each column of [q_0 .. q_Np, u_0 .. u_{Np-1}], and whether it is an input
    column_stage = [k for k in range(Np + 1) for _ in range(nx)] + [
        k for k in range(Np) for _ in range(nu)
    ]
    is_input = [False] * (nx * (Np + 1)) + [True] * (nu * Np)
    rows, cols = ca.jacobian_sparsity(r, ca.vertcat(*X, *U)).get_triplet()
    stage_of = np.full(r.numel(), -1)
    for i, c in zip(rows, cols):
        stage_of[i] = max(stage_of[i], column_stage[c])
    for i in range(r.numel()):  # constant rows: with the row before
        if stage_of[i] < 0:
            stage_of[i] = stage_of[i - 1] if i else 0
    for i, c in zip(rows, cols):  # stage k reads q_k and u_k; the terminal one u_{Np-1}
        k, j = stage_of[i], column_stage[c]
        if j != k and not (k == Np and is_input[c] and j == Np - 1):
            raise ValueError(f"residual row {i} of stage {k} reads a variable of stage {j}")
    p_rows, p_cols = ca.jacobian_sparsity(r, P).get_triplet()
    q, u, lam = ca.SX.sym("q", nx), ca.SX.sym("u", nu), ca.SX.sym("l", nx)
    step = ocp.discrete(q, u)
    y = ca.vertcat(q, u)
    seen: dict[str, int] = {}
    kinds, kind_of, p_offset = [], [], []
    for k in range(Np + 1):
        rk = r[np.flatnonzero(stage_of == k).tolist()]
        used = sorted({c for i, c in zip(p_rows, p_cols) if stage_of[i] == k})
        a = used[0] if used else 0
        n_pk = used[-1] - a + 1 if used else 0
        pk = ca.SX.sym("pk", n_pk)
        uk = U[min(k, Np - 1)]
        rk = ca.substitute(rk, ca.vertcat(X[k], uk, P[a : a + n_pk]), ca.vertcat(q, u, pk))
        key = f"{k < Np} {n_pk} {rk}"
        if key not in seen:
            seen[key] = len(kinds)
            c = 0.5 * ca.sumsqr(rk)
            L = c + ca.dot(lam, step) if k < Np else c
            dL = ca.gradient(L, y)
            kinds.append(
                ca.Function(
                    f"nmpcbench_cost_stage{len(kinds)}",
                    [q, u, pk, lam],
                    [ca.densify(c), ca.densify(dL[:nx]), ca.densify(dL[nx:])],
                    ["q", "u", "p", "l"],
                    ["c", "l_q", "g_u"],
                )
            )
        kind_of.append(seen[key])
        p_offset.append(a)
    u_offset = _input_offsets(ocp)
    return CostStages(
        nx,
        nu,
        Np,
        s.n_u,
        ca.Function("nmpcbench_step", [q, u], [ca.densify(step)], ["q", "u"], ["q_next"]),
        tuple(kinds),
        tuple(kind_of),
        tuple(p_offset),
        q0_offset,
        (*u_offset, u_offset[-1]),
    )


def _input_offsets(ocp) -> tuple[int, ...]:
    """Per stage ``k < Np``, where its input starts in ``w`` (-1: zero), read from ``ocp.expand``
    of the numbered free inputs."""
    nu, n_u = ocp.nu, ocp.spec.n_u
    numbered = np.asarray(ocp.expand(np.arange(1, n_u + 1)), float).reshape(-1, nu)
    out = []
    for k, row in enumerate(numbered):
        j = int(row[0]) - 1
        if not row.any():
            out.append(-1)
        elif j % nu == 0 and np.array_equal(row, np.arange(j + 1, j + nu + 1)):
            out.append(j)
        else:
            raise ValueError(f"stage {k}'s input is not one free input of w")
    return tuple(out)


_LOOP = """
static const int nmpcbench_kind[{n_stages}] = {{{kind_of}}};
static const int nmpcbench_p[{n_stages}] = {{{p_offset}}};
static const int nmpcbench_u[{n_stages}] = {{{u_offset}}};

double nmpcbench_cost_grad(const double* w, const double* p, double* g) {{
  static casadi_int iw[{n_iw}];
  static casadi_real work[{n_w}];
  static casadi_real x[{n_x}];
  static casadi_real lam[{nx}], lam_q[{nx}], g_u[{nu}];
  static const casadi_real zero[{nu}] = {{0}};
  const casadi_real* arg[{n_arg}];
  casadi_real* res[{n_res}];
  casadi_real J = 0.0, c;
  int i, k, e;
  for (i = 0; i < {nx}; ++i) x[i] = p[{q0} + i];
  for (k = 0; k < {Np}; ++k) {{
    arg[0] = x + k * {nx};
    arg[1] = nmpcbench_u[k] >= 0 ? w + nmpcbench_u[k] : zero;
    res[0] = x + (k + 1) * {nx};
    if ({step}(arg, res, iw, work, 0)) return 0.0 / 0.0;
  }}
  for (i = 0; i < {n_u}; ++i) g[i] = 0.0;
  for (i = 0; i < {nx}; ++i) lam[i] = 0.0;
  for (k = {Np}; k >= 0; --k) {{
    arg[0] = x + k * {nx};
    arg[1] = nmpcbench_u[k] >= 0 ? w + nmpcbench_u[k] : zero;
    arg[2] = p + nmpcbench_p[k];
    arg[3] = lam;
    res[0] = &c;
    res[1] = lam_q;
    res[2] = g_u;
    switch (nmpcbench_kind[k]) {{
{cases}
      default: e = 1;
    }}
    if (e) return 0.0 / 0.0;
    J += c;
    if (nmpcbench_u[k] >= 0)
      for (i = 0; i < {nu}; ++i) g[nmpcbench_u[k] + i] += g_u[i];
    for (i = 0; i < {nx}; ++i) lam[i] = lam_q[i];
  }}
  return J;
}}
"""


def c_source(m: CostStages) -> str:
    """The C of the stage functions and of the wrapper ``double nmpcbench_cost_grad(w, p, g)``
    over them."""
    fs = m.functions
    loop = _LOOP.format(
        n_stages=m.Np + 1,
        Np=m.Np,
        n_u=m.n_u,
        kind_of=", ".join(map(str, m.kind_of)),
        p_offset=", ".join(map(str, m.p_offset)),
        u_offset=", ".join(map(str, m.u_offset)),
        n_iw=max(1, *(f.sz_iw() for f in fs)),
        n_w=max(1, *(f.sz_w() for f in fs)),
        n_arg=max(4, *(f.sz_arg() for f in fs)),
        n_res=max(3, *(f.sz_res() for f in fs)),
        n_x=(m.Np + 1) * m.nx,
        nx=m.nx,
        nu=m.nu,
        q0=m.q0_offset,
        step=m.step.name(),
        cases="\n".join(
            f"      case {i}: e = {f.name()}(arg, res, iw, work, 0); break;"
            for i, f in enumerate(m.kinds)
        ),
    )
    return codegen.generated(*fs) + loop


def load_cost_grad(m: CostStages):
    """Compile (or take from the cache) and load :func:`c_source`; returns the library and
    ``double fg(w, p, g)``. Keep the library alive while the pointer is used."""
    return codegen.loaded(c_source(m), "fs", "nmpcbench_cost_grad", 3)


#: The most instructions the flat form's function may have for ``expression = "auto"`` to
#: generate it. gcc's time on the flat C grows faster than its size: at this bound it is a few
#: times the stage-wise C's (about a second at every size), and ten times the bound takes minutes;
#: below it the flat C is the faster to run (no loop, no second ``step`` per stage). The robot at
#: the paper's horizon (``Np = 6``) is about a quarter of it, at ``Np = 20`` just under it.
FLAT_MAX_INSTRUCTIONS = 4_000


def expression_form(expression: str, ocp) -> str:
    """``flat`` or ``stagewise``: the ``expression`` option, ``auto`` resolved by the size of the
    flat form (:data:`FLAT_MAX_INSTRUCTIONS`)."""
    if expression != "auto":
        return expression
    small = ocp.cost_grad.n_instructions() <= FLAT_MAX_INSTRUCTIONS
    return "flat" if small else "stagewise"


def load_fg(ocp, expression: str = "auto"):
    """The library and ``double fg(w, p, g)`` of ``ocp``'s cost and gradient in the form
    ``expression`` chooses (:func:`expression_form`). Keep the library alive while the pointer is
    used."""
    if expression_form(expression, ocp) == "flat":
        return codegen.load_cost_grad(ocp.cost_grad)
    return load_cost_grad(cost_stages(ocp))
