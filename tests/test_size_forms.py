"""The forms chosen by the problem's size, which keep every build short: RCPROP's stage-wise cost
and gradient (``expression = "stagewise"``, :mod:`solvers.compiled.cost_stages`) against the flat
one and central differences; IPOPT's ``shooting = "auto"`` and the SQP's ``gauss_newton_form``
against the forms they replace; what ``"auto"`` picks; the options' bad values."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from guarantees_helpers import assert_one_line_error, cli

from scenarios import load
from solvers.compiled.cost_stages import (
    FLAT_MAX_INSTRUCTIONS,
    cost_stages,
    expression_form,
    load_cost_grad,
)
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP
from solvers.registry import make_solver, resolve_options

#: (scenario, replaced keys): the robot penalised with Nc < Np (held inputs), a terminal penalty,
#: zero blocking; one input and RK4; a path constraint, also at the terminal stage (where it reads
#: the last input); asymmetric and one-sided limits; a chain of nine states.
SPECS = [
    ("eight_constrained", {}),
    ("eight_constrained", {"Np": 9, "Nc": 4, "terminal_penalty": True}),
    ("eight_constrained", {"blocking": "zero"}),
    ("cartpole_balance", {}),
    ("navigation", {}),
    ("navigation", {"terminal_penalty": True, "Nc": 12}),
    ("quadrotor", {}),
    ("chain_mass_3", {"Np": 12, "Nc": 12}),
]


def _ocp(name: str, replaced: dict) -> tuple[OCP, np.ndarray]:
    """The penalised problem RCPROP solves on scenario ``name``, and the scenario's start."""
    sc = load(name)
    spec = dataclasses.replace(sc.problem("rcprop"), **replaced)
    assert spec.penalised
    return OCP(spec), np.asarray(sc.q0, float)


def _points(ocp: OCP, q0: np.ndarray, n: int, seed: int):
    """Random inputs, states near the scenario's start and reference windows, large enough that
    limits are crossed."""
    rng = np.random.default_rng(seed)
    b = ocp.bounds
    limit = np.fmax(np.abs(b.u_lo), np.abs(b.u_hi))
    scale = np.tile(1.5 * np.where(np.isfinite(limit), limit, 1.0), ocp.spec.Nc)
    for _ in range(n):
        w = rng.normal(scale=scale)
        state = q0 + rng.normal(scale=0.3, size=ocp.nx)
        window = rng.normal(scale=0.3, size=(ocp.spec.Np + 1, ocp.nx))
        yield w, ocp.param(state, window)


def _fg(fn, w: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray]:
    g = np.empty_like(w)
    return fn(w.ctypes.data, p.ctypes.data, g.ctypes.data), g


@pytest.mark.parametrize(("name", "replaced"), SPECS, ids=[f"{n}-{r}" for n, r in SPECS])
def test_stagewise_cost_and_gradient_equal_the_flat_form(name, replaced):
    ocp, q0 = _ocp(name, replaced)
    _lib, fn = load_cost_grad(cost_stages(ocp))
    residuals = ca.Function("r", [ocp.w, ocp.p], [ocp.residuals])
    n_smooth = ocp.spec.Np * (ocp.nx + ocp.nu) + ocp.nx  # then the penalty rows
    crossed = 0
    for w, p in _points(ocp, q0, 3, seed=len(name)):
        J, g = _fg(fn, w, p)
        J0, g0 = (np.asarray(v, float).ravel() for v in ocp.cost_grad(w, p))
        assert J == pytest.approx(J0[0], rel=1e-12)
        np.testing.assert_allclose(g, g0, rtol=1e-12, atol=1e-12 * np.abs(g0).max())
        crossed += int(np.count_nonzero(residuals(w, p).full().ravel()[n_smooth:]))
    assert crossed > 0  # the penalty rows were exercised


def test_stagewise_gradient_equals_central_differences():
    """On the spec with every kind of stage: held inputs, a path constraint from stage 1 on, one
    at the terminal stage reading the last input."""
    ocp, q0 = _ocp("navigation", {"terminal_penalty": True, "Nc": 12})
    _lib, fn = load_cost_grad(cost_stages(ocp))
    w, p = next(_points(ocp, q0, 1, seed=3))
    _, g = _fg(fn, w, p)
    h = 1e-6
    fd = [(_fg(fn, w + h * e, p)[0] - _fg(fn, w - h * e, p)[0]) / (2 * h) for e in np.eye(w.size)]
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(g).max())


def test_auto_is_flat_at_the_paper_s_horizon_and_stagewise_at_long_ones():
    for name in ("eight", "eight_constrained"):
        ocp = OCP(load(name).problem("rcprop"))
        assert ocp.cost_grad.n_instructions() <= FLAT_MAX_INSTRUCTIONS
        assert expression_form("auto", ocp) == "flat"
    spec = dataclasses.replace(load("eight_constrained").problem("rcprop"), Np=100, Nc=50)
    long = OCP(spec)
    assert expression_form("auto", long) == "stagewise"
    assert expression_form("flat", long) == "flat"
    assert expression_form("stagewise", OCP(load("eight").problem())) == "stagewise"
    assert resolve_options("rcprop", {})["expression"] == "auto"
    assert resolve_options("gd", {})["expression"] == "auto"


def test_rcprop_takes_the_same_steps_with_either_form():
    """The loop itself sees the same cost and gradient to rounding: the same inputs, statuses and
    iteration counts on a few steps of the constrained figure eight."""
    sc = load("eight_constrained")
    ocp = OCP(sc.problem("rcprop"))
    flat, stages = (make_solver("rcprop", ocp, {"expression": e}) for e in ("flat", "stagewise"))
    ref = sc.reference_trajectory(ocp.spec.Np + 1)
    warm = None
    for q in (np.array(sc.q0), np.array([0.3, -0.1, 0.4, 1.5, -1.2, 2.0])):
        a, b = flat.solve(q, ref, warm), stages.solve(q, ref, warm)
        assert (a.status, a.iterations) == (b.status, b.iterations)
        np.testing.assert_allclose(b.u, a.u, rtol=1e-12, atol=1e-12)
        warm = ocp.shift(a.u)


def test_bad_values_of_the_option_are_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a run that was not refused would write here
    with pytest.raises(ConfigError, match="expression"):
        resolve_options("rcprop", {"expression": "loop"})
    with pytest.raises(ConfigError, match="expression"):
        resolve_options("gd", {"expression": "mapaccum"})
    res = cli(["run", "eight", "--solver", "rcprop", "--set", "rcprop.expression=loop"])
    assert_one_line_error(res, "rcprop.expression")
    res = cli(
        ["run", "eight", "--solver", "rcprop", "--set", "rcprop.gradient=handwritten",
         "--set", "rcprop.expression=stagewise"]
    )  # fmt: skip
    assert_one_line_error(res, "rcprop.expression=stagewise", "gradient = handwritten")


def test_ipopt_s_shooting_by_size_and_its_answers():
    """``auto`` is single shooting but on the largest problems; where both build, multiple
    shooting reaches single shooting's optimum (hard limits and a path constraint)."""
    from solvers.nlpsol.backend import SINGLE_MAX_WORK, shooting_path

    assert resolve_options("ipopt", {})["shooting"] == "auto"
    ocp = OCP(load("eight_constrained").problem("ipopt"))
    assert shooting_path("auto", ocp) == "single"
    assert ocp.spec.n_u * ocp.cost_grad.n_instructions() * 100 < SINGLE_MAX_WORK
    assert shooting_path("multiple", ocp) == "multiple"
    sc = load("navigation")
    spec = dataclasses.replace(sc.problem("ipopt"), Np=10, Nc=10)
    assert spec.constraints == "hard"
    ocp = OCP(spec)
    tight = {"tol": 1e-12}
    single, multiple = (
        make_solver("ipopt", ocp, {**tight, "shooting": s}) for s in ("single", "multiple")
    )
    q0, window = np.asarray(sc.q0, float), sc.reference_trajectory(spec.Np + 1)
    a, b = single.solve(q0, window, None), multiple.solve(q0, window, None)
    assert a.success and b.success
    assert b.cost == pytest.approx(a.cost, rel=1e-8)


def test_the_gauss_newton_form_by_size_and_its_answers():
    """``auto`` writes the Gauss-Newton Hessian out at the paper's horizon, as a matrix product
    past the bound; both are the same Hessian, and the active set takes the same steps with
    either."""
    from solvers.nlpsol.sqp import EXPANDED_MAX_TERMS, gauss_newton_form

    assert resolve_options("active_set", {})["gauss_newton_form"] == "auto"
    nlp = OCP(load("eight_constrained").problem("active_set")).nlp_single()
    assert gauss_newton_form("auto", nlp) == "expanded"
    assert OCP.gauss_newton_terms(nlp) * 100 < EXPANDED_MAX_TERMS
    sc = load("eight_constrained")
    spec = dataclasses.replace(sc.problem("active_set"), Np=50, Nc=25)
    ocp = OCP(spec)
    assert gauss_newton_form("auto", ocp.nlp_single()) == "matrix"
    spec = dataclasses.replace(spec, Np=12, Nc=6)
    ocp = OCP(spec)
    nlp = ocp.nlp_single()
    rng = np.random.default_rng(5)
    w, p = rng.normal(size=spec.n_u), ocp.param(rng.normal(size=6), np.zeros((13, 6)))
    lam_g = np.zeros(nlp["g"].numel())
    H0, H1 = (
        OCP.gauss_newton_hessian(nlp, matrix=m)(w, p, 1.0, lam_g).full() for m in (False, True)
    )
    np.testing.assert_allclose(H1, H0, rtol=1e-12, atol=1e-12 * np.abs(H0).max())
    forms = ("expanded", "matrix")
    expanded, matrix = (make_solver("active_set", ocp, {"gauss_newton_form": f}) for f in forms)
    q0, window = np.asarray(sc.q0, float), sc.reference_trajectory(spec.Np + 1)
    a, b = expanded.solve(q0, window, None), matrix.solve(q0, window, None)
    assert a.success and b.success and a.iterations == b.iterations
    assert b.cost == pytest.approx(a.cost, rel=1e-8)


def test_bad_values_of_the_nlpsol_options_are_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a run that was not refused would write here
    with pytest.raises(ConfigError, match="shooting"):
        resolve_options("ipopt", {"shooting": "stagewise"})
    with pytest.raises(ConfigError, match="gauss_newton_form"):
        resolve_options("active_set", {"gauss_newton_form": "sparse"})
    res = cli(
        ["run", "eight", "--solver", "active_set", "--set", "active_set.hessian=exact",
         "--set", "active_set.gauss_newton_form=matrix"]
    )  # fmt: skip
    assert_one_line_error(res, "active_set.gauss_newton_form=matrix", "hessian = exact")
