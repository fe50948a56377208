"""Every solver option value the README documents builds and solves one step of the shared problem."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios import load
from solvers.problem.ocp import OCP
from solvers.registry import make_solver

#: (solver, options): each value of each option the README names, one at a time.
DOCUMENTED = [
    ("rcprop", {"I_max": 50}),
    ("rcprop", {"Delta_0": 0.05}),
    ("rcprop", {"gradient": "codegen"}),
    ("rcprop", {"gradient": "handwritten"}),
    *[("rcprop", {"expression": e}) for e in ("auto", "flat", "stagewise")],
    *[("ipopt", {"hessian": h}) for h in ("exact", "gauss_newton", "limited-memory")],
    *[("active_set", {"hessian": h}) for h in ("gauss_newton", "exact")],
    *[(s, {"shooting": sh}) for s in ("ipopt", "active_set") for sh in ("single", "multiple")],
    ("ipopt", {"shooting": "auto"}),
    *[("active_set", {"gauss_newton_form": f}) for f in ("auto", "expanded", "matrix")],
    *[(s, {"jit": True}) for s in ("ipopt", "active_set")],
    ("ipopt", {"native": {"mu_strategy": "adaptive"}}),
    ("active_set", {"native": {"min_step_size": 1e-12}}),
    *[("sqp", {"qpsol": q}) for q in ("qpoases", "daqp", "qrqp", "piqp", "osqp")],
    ("gauss_newton", {"max_iter": 50, "tol": 1e-10}),
    ("rti", {}),
    *[("rprop", {"variant": v}) for v in ("rprop", "irprop-")],
    ("irprop", {}),
    ("gd", {"max_iter": 50, "tol": 1e-8, "t0": 0.5}),
    *[("gd", {"accel": a}) for a in ("none", "nesterov")],
    ("gd", {"expression": "stagewise"}),
    ("nesterov", {}),
    *[("fatrop", {"shooting": sh}) for sh in ("stagewise", "single")],
    ("fatrop", {"tol": 1e-10, "max_iter": 100}),
    ("alpaqa", {"tol": 1e-10, "max_iter": 2000, "memory": 20}),
    ("alpaqa", {"native": {"alm": {"penalty_update_factor": 5}, "panoc": {"L_min": 1e-6}}}),
]


@pytest.fixture(scope="module")
def step():
    # the unconstrained problem: IPOPT's limited-memory Hessian needs about 1,250 iterations (1 s)
    # on the penalised one's first step, which the other tests cover
    sc = load("eight")
    ocp = OCP(sc.problem())
    ref = sc.reference_trajectory(sc.spec.Np + 1)
    q0 = np.array(sc.q0)
    best = make_solver("ipopt", ocp, {"tol": 1e-12}).solve(q0, ref, None)
    return ocp, q0, ref, best.cost


@pytest.mark.parametrize("solver,options", DOCUMENTED, ids=[f"{s}-{o}" for s, o in DOCUMENTED])
def test_documented_option_builds_and_solves(solver, options, step):
    ocp, q0, ref, best = step
    r = make_solver(solver, ocp, options).solve(q0, ref, None)
    assert r.success, r.status
    # converged solvers at the optimum; the early-stopped ones (RCPROP, one RTI step) near it
    tol = 1e-6 if solver in ("ipopt", "active_set", "sqp", "gauss_newton") else 0.2
    assert (r.cost - best) / best < tol


def test_the_sqp_family_is_silent_and_refuses_other_qp_solvers(step, capfd) -> None:
    from solvers.errors import ConfigError

    ocp, q0, ref, _ = step
    capfd.readouterr()
    for q in ("daqp", "qrqp", "piqp", "osqp"):  # the plugins this backend adds to qpOASES
        s = make_solver("sqp", ocp, {"qpsol": q})
        s.solve(q0, ref, None)
        s.solve(q0, ref, None)
    assert capfd.readouterr().out == ""  # none of them prints
    for solver, q in (("sqp", "hpipm"), ("active_set", "daqp")):
        with pytest.raises(ConfigError, match="qpsol"):
            make_solver(solver, ocp, {"qpsol": q})
