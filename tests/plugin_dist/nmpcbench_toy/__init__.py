"""A third-party solver for nmpcbench, as another distribution would ship one.

It lives outside nmpcbench's packages and registers only through the ``nmpcbench.solvers`` entry
point of its own distribution metadata (``nmpcbench_toy-0.1.dist-info/entry_points.txt``): the test
suite puts this folder on the path and runs it through the conformance suite and a sweep, with no
edit to nmpcbench. It minimises the shared problem's cost with SciPy's L-BFGS-B, calling the
problem's CasADi ``cost_grad`` from Python.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from solvers.base import SolveResult, Status
from solvers.registry import require


class ToyLbfgs:
    """SciPy L-BFGS-B on the shared cost and gradient (an out-of-tree example backend)."""

    name: ClassVar[str] = "toy_lbfgs"
    HARD_CONSTRAINTS: ClassVar[bool] = False
    DEFAULTS: ClassVar[dict[str, Any]] = {"max_iter": 200, "gtol": 1e-9}
    NOTES: ClassVar[str] = "scipy.optimize L-BFGS-B calling the shared CasADi cost_grad"

    @classmethod
    def check_options(cls, o: dict[str, Any]) -> None:
        require(o["max_iter"] >= 1, f"toy_lbfgs.max_iter must be >= 1, got {o['max_iter']}")
        require(o["gtol"] > 0, f"toy_lbfgs.gtol must be > 0, got {o['gtol']}")

    def __init__(self, ocp: Any, options: dict[str, Any]) -> None:
        if ocp.spec.constraints == "hard":
            raise ValueError("toy_lbfgs takes penalties only")
        self.ocp, self.options = ocp, dict(options)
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
