"""A third-party solver for nmpcbench, as another distribution would ship one.

It lives outside nmpcbench's packages and registers only through the ``nmpcbench.solvers`` entry
point of its own distribution metadata (``nmpcbench_toy-0.1.dist-info/entry_points.txt``): the test
suite puts this folder on the path and runs it through the conformance suite and a sweep, with no
edit to nmpcbench. It minimises the shared problem's cost with SciPy's L-BFGS-B, calling the
problem's CasADi ``cost_grad`` from Python.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.base import Solver, SolveResult, SolverInfo, Status
from solvers.checks import checked


@dataclass(frozen=True)
class ToyOptions:
    """Every option, its default and what a value must be."""

    max_iter: int = checked(200, ge=1)
    gtol: float = checked(1e-9, gt=0)


class ToyLbfgs(Solver):
    """SciPy L-BFGS-B on the shared cost and gradient (an out-of-tree example backend)."""

    info = SolverInfo(
        name="toy_lbfgs",
        description=(
            "SciPy L-BFGS-B on the shared cost and gradient (an out-of-tree example backend)."
        ),
        options=ToyOptions,
        notes="scipy.optimize L-BFGS-B calling the shared CasADi cost_grad",
        hard_constraints=False,
        timed_region="scipy.optimize.minimize from Python, each evaluation a CasADi call",
        ladder={"max_iter": (5, 20, 50, 200)},
    )

    def __init__(self, ocp, options):
        super().__init__(ocp, options)  # self.ocp, self.options
        if ocp.spec.constraints == "hard":
            raise ValueError("toy_lbfgs takes penalties only")
        self._zeros = np.zeros(ocp.spec.n_u)
        self._rows: list[dict[str, float]] = []

    @property
    def native_options(self) -> dict[str, Any]:
        return {
            "method": "L-BFGS-B",
            "maxiter": self.options["max_iter"],
            "gtol": self.options["gtol"],
        }

    def solve(self, state, ref_window, warm) -> SolveResult:
        from scipy.optimize import minimize

        p = self.ocp.param(state, ref_window)
        rows: list[dict[str, float]] = []

        def fg(w):
            J, g = self.ocp.cost_grad(w, p)
            g = np.asarray(g, float).ravel()
            rows.append(
                {"iteration": len(rows), "cost": float(J), "measure": float(np.abs(g).max())}
            )
            return float(J), g

        w0 = self._zeros if warm is None else warm
        r = minimize(
            fg,
            w0,
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": self.options["max_iter"], "gtol": self.options["gtol"]},
        )
        self._rows = rows
        status = (
            Status.CONVERGED
            if r.success
            else Status.BUDGET_EXHAUSTED
            if r.status == 1
            else Status.FAILED
        )
        return SolveResult(np.asarray(r.x, float), float(r.fun), status, int(r.nit))

    def trace(self) -> list[dict[str, float]]:
        return self._rows
