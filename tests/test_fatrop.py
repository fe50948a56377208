"""The fatrop backend and its stage-wise transcription: same cost, same optimum as the shared problem."""

import casadi as ca
import numpy as np
import pytest
from sampling import sampled_steps

from scenarios import load
from solvers.base import Status
from solvers.problem.ocp import OCP, ProblemSpec
from solvers.registry import make_solver

TIGHT = {"tol": 1e-10}

SPECS = [
    {},
    {"constraints": "penalty"},
    {"constraints": "hard"},
    {"blocking": "zero"},
    {"Nc": 6},
    {"Np": 10, "Nc": 1, "constraints": "penalty", "terminal_penalty": True},
    {"constraints": "hard", "terminal_penalty": True},
]


@pytest.mark.parametrize("kw", SPECS, ids=[str(k) for k in SPECS])
def test_stagewise_nlp_has_the_shared_cost_and_closes_its_gaps(kw):
    """At the states the inputs predict, the stage-wise cost is the single-shooting cost and every
    equality row (the pin, the dynamics, the held input) is zero."""
    ocp = OCP(ProblemSpec(**kw))
    nlp, layout = ocp.nlp_stagewise(), ocp.stage_layout()
    f = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    eq = np.array(nlp["equality"])
    assert nlp["g"].numel() == eq.size == nlp["lbg"].size and nlp["x"].numel() == layout.n
    np.testing.assert_array_equal(nlp["lbg"][eq], 0)
    rng = np.random.default_rng(2)
    for _ in range(4):
        w = rng.normal(scale=2.0, size=ocp.spec.n_u)  # large: penalties active
        p = ocp.param(rng.normal(size=6), rng.normal(size=(ocp.spec.Np + 1, 6)))
        x = ocp.lift_stagewise(w, p, layout)
        np.testing.assert_array_equal(x[layout.u_index], w)
        fv, gv = (v.full().ravel() for v in f(x, p))
        assert fv[0] == pytest.approx(float(ocp.cost(w, p)), rel=1e-13)
        np.testing.assert_allclose(gv[eq], 0, atol=1e-12)
        if kw.get("constraints") == "hard":  # the velocity rows are the shared problem's
            sg = ca.Function("g", [ocp.w, ocp.p], [ocp.g])(w, p).full().ravel()
            np.testing.assert_allclose(np.sort(gv[~eq]), np.sort(sg), atol=1e-12)


@pytest.mark.parametrize("shooting", ["stagewise", "single"])
@pytest.mark.parametrize("name", ["eight", "eight_constrained"])
def test_fatrop_reaches_the_ipopt_optimum(name, shooting):
    sc = load(name)
    ocp = OCP(sc.problem())
    ip = make_solver("ipopt", ocp, {"tol": 1e-12})
    fa = make_solver("fatrop", ocp, {**TIGHT, "shooting": shooting})
    for q, window, warm, best in sampled_steps(sc, ocp, ip):
        r = fa.solve(q, window, warm)
        assert r.converged, r.extras
        assert r.cost == pytest.approx(best.cost, rel=1e-6)
        assert r.cost == pytest.approx(float(ocp.cost(r.u, ocp.param(q, window))), rel=1e-9)
        np.testing.assert_allclose(r.u, best.u, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("shooting", ["stagewise", "single"])
def test_fatrop_hard_limits_agree_with_ipopt_and_hold(shooting):
    sc = load("eight_constrained").with_overrides({"constraints": "hard"}, "test")
    spec = sc.problem()
    ocp = OCP(spec)
    ip = make_solver("ipopt", ocp, {"tol": 1e-12})
    fa = make_solver("fatrop", ocp, {**TIGHT, "shooting": shooting})
    refs = sc.reference_trajectory(400)
    rng = np.random.default_rng(0)
    bound = 0
    for j in (0, 150, 300):
        q0 = refs[j] + rng.normal(scale=[0.05, 0.05, 0.05, 0.5, 0.5, 0.5])
        window = refs[j : j + spec.Np + 1] * 2  # far: the limits bind
        a, b = ip.solve(q0, window, None), fa.solve(q0, window, None)
        assert a.converged and b.converged, b.extras
        assert b.cost == pytest.approx(a.cost, rel=1e-6)
        np.testing.assert_allclose(b.u, a.u, rtol=1e-5, atol=1e-6)
        assert np.max(np.abs(b.u.reshape(-1, 3)) - spec.limits.input_bounds()) <= 1e-7
        vel = np.abs(ocp.predict(b.u, q0)[1:-1, 3:6])
        assert np.max(vel - spec.limits.state_bounds()) <= 1e-7
        bound += int(np.isclose(np.abs(b.u.reshape(-1, 3)), spec.limits.input_bounds()).any())
    assert bound > 0  # the limits were active


def test_fatrop_is_silent_and_maps_its_budget(capfd):
    sc = load("eight_constrained")
    ocp = OCP(sc.problem())
    ref, q0 = sc.reference_trajectory(sc.spec.Np + 1), np.array(sc.q0)
    capfd.readouterr()
    for shooting in ("stagewise", "single"):
        s = make_solver("fatrop", ocp, {"shooting": shooting})
        assert s.solve(q0, ref, None).status is Status.CONVERGED
        capped = make_solver("fatrop", ocp, {"shooting": shooting, "max_iter": 1}).solve(
            q0, ref, None
        )
        assert capped.status is Status.BUDGET_EXHAUSTED
        assert capped.extras["native_status"] == "MaxIterExceeded"
    assert capfd.readouterr().out == ""


def test_move_blocking_as_multiple_shooting_writes_it_defeats_structure_detection(capfd):
    """Why the stage-wise transcription exists: nlp_multiple()'s stages k >= Nc use u_{Nc-1}."""
    ocp = OCP(ProblemSpec())
    nlp = ocp.nlp_multiple()
    n_g = nlp["g"].numel()
    capfd.readouterr()
    with pytest.raises(RuntimeError, match="does not correspond to what the interface can handle"):
        ca.nlpsol(
            "f",
            "fatrop",
            {k: nlp[k] for k in ("x", "p", "f", "g")},
            {"structure_detection": "auto", "equality": [True] * n_g, "fatrop": {"print_level": 0}},
        )
    assert (
        "Constraint found depending on a state of the previous interval" in capfd.readouterr().err
    )
