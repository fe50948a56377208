"""The first-order peers in RCPROP's call path: gd / nesterov (Armijo) and iRprop- (rprop variant).

Correctness only (never timing): the tight gradient methods reach IPOPT's optimum, every accepted
gradient step meets Armijo's test, iRprop-'s update rule on a hand-checked case and against a plain
numpy twin of rprop's and iRprop-'s rules, and RCPROP's (and default rprop's) results equal to the
last bit to a recording (``tests/data/rcprop_unchanged.json``).
"""

import ctypes
import json
from pathlib import Path

import numpy as np
import pytest
from sampling import sampled_steps

from scenarios import load
from solvers.base import Status
from solvers.errors import ConfigError
from solvers.problem.ocp import OCP
from solvers.registry import make_solver, resolve_options

TIGHT = {"tol": 1e-10, "max_iter": 5000}
C1 = 1e-4  # solvers.compiled.first_order.C1
CMP_EPS = 10.0 * np.finfo(np.float64).eps  # solvers.compiled.first_order_kernel.CMP_EPS

FG = ctypes.CFUNCTYPE(
    ctypes.c_double,
    ctypes.POINTER(ctypes.c_double),
    ctypes.POINTER(ctypes.c_double),
    ctypes.POINTER(ctypes.c_double),
)


@pytest.fixture(scope="module")
def eight():
    sc = load("eight")
    ocp = OCP(sc.problem())
    ip = make_solver("ipopt", ocp, {"tol": 1e-12})
    return sc, ocp, list(sampled_steps(sc, ocp, ip))


@pytest.mark.parametrize("solver", ["gd", "nesterov"])
def test_tight_first_order_reaches_the_ipopt_optimum(solver, eight):
    """With a large budget and a tight tolerance both end at IPOPT's optimum (CONVERGED, or STALLED
    where the cost no longer resolves a gradient step, max|g| about 1e-8 on eight)."""
    _, ocp, steps = eight
    s = make_solver(solver, ocp, TIGHT)
    for q, window, warm, best in steps:
        assert best.converged
        r = s.solve(q, window, warm)
        assert r.success and r.status in (Status.CONVERGED, Status.STALLED), r.status
        assert abs(r.cost - best.cost) / best.cost <= 1e-6, (solver, r.status, r.cost, best.cost)
        assert r.kkt <= 1e-6


@pytest.mark.parametrize("name", ["eight", "eight_constrained"])
def test_every_gradient_step_meets_armijo(name):
    """Re-evaluating the cost and gradient with CasADi: iterate ``i`` is ``x_{i-1} - t_i g(x_{i-1})``
    with the ``t_i`` the trace reports, it lowers the cost by at least ``c1 t_i |g|^2`` (to the
    kernel's ``10 eps |J|``), and where a trial was rejected the step twice as long fails the test."""
    from solvers.compiled.first_order_kernel import O_MAX_ITER, fo_solve

    sc = load(name)
    ocp = OCP(sc.problem())
    s = make_solver("gd", ocp, {})
    refs = sc.reference_trajectory(200 + sc.spec.Np + 1)
    rng = np.random.default_rng(3)
    backtracked = 0
    for j in (0, 60, 140):
        q = refs[j] + rng.normal(scale=[0.05, 0.05, 0.05, 0.5, 0.5, 0.5])
        window = refs[j : j + sc.spec.Np + 1]
        w0 = rng.normal(scale=0.8, size=ocp.spec.n_u)
        p = ocp.param(q, window)
        r = s.solve(q, window, w0)
        rows = s.trace()
        fg, pk, opt, scratch = s.kernel_inputs(q, window)
        opt = opt.copy()
        x_prev = w0
        for i in range(1, r.iterations + 1):
            opt[O_MAX_ITER] = i
            x = fo_solve(fg, w0, pk, opt, scratch.copy())[0]  # gd is monotone: the i-th iterate
            J0, g0 = (
                float(v) if k == 0 else np.asarray(v).ravel()
                for k, v in enumerate(ocp.cost_grad(x_prev, p))
            )
            J1 = float(ocp.cost_grad(x, p)[0])
            t = rows[i]["step"]
            np.testing.assert_allclose(x, x_prev - t * g0, rtol=1e-12, atol=1e-14)
            assert J1 - J0 <= -C1 * t * (g0 @ g0) + CMP_EPS * abs(J0), (j, i)
            assert rows[i]["cost"] == pytest.approx(J1, rel=1e-12)
            if rows[i]["backtrack"] > 0:
                backtracked += 1
                J2 = float(ocp.cost_grad(x_prev - 2 * t * g0, p)[0])
                assert J2 - J0 > -C1 * 2 * t * (g0 @ g0)
            x_prev = x
    assert backtracked > 0  # the backtracking was exercised


def test_nesterov_differs_from_gd_and_presets_equal_options(eight):
    _, ocp, steps = eight
    q, window, warm, _ = steps[0]
    assert resolve_options("nesterov", {})["accel"] == "nesterov"
    a = make_solver("nesterov", ocp, {}).solve(q, window, warm)
    b = make_solver("gd", ocp, {"accel": "nesterov"}).solve(q, window, warm)
    c = make_solver("gd", ocp, {}).solve(q, window, warm)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)
    assert a.iterations == c.iterations == 20  # the default budget is RCPROP's I_max


@pytest.mark.parametrize(
    "bad",
    [{"max_iter": 0}, {"tol": -1.0}, {"t0": 0.0}, {"max_ls": -1}, {"accel": "heavy_ball"}],
)
def test_out_of_range_first_order_options_are_refused(bad):
    with pytest.raises(ConfigError, match=f"gd.{next(iter(bad))}"):
        resolve_options("gd", bad)


# --- iRprop- -------------------------------------------------------------------------------------


def _recording_quadratic(scale):
    """``J = 1/2 sum scale_i w_i^2`` as a C function pointer, recording every point evaluated."""
    seen = []
    n = len(scale)

    def f(w, _p, g):
        x = np.array([w[i] for i in range(n)])
        seen.append(x)
        for i in range(n):
            g[i] = scale[i] * x[i]
        return 0.5 * float(np.sum(np.asarray(scale) * x * x))

    cb = FG(f)
    return cb, seen


def _run_kernel(kernel, scale, w0, I_max, o=None):
    from solvers.compiled.ccall import function_address

    o = {
        "eta_plus": 1.6,
        "eta_minus": 0.5,
        "Delta_min": 1e-10,
        "Delta_max": 15.0,
        "delta": 1e-12,
        "I_max": I_max,
        "Delta_0": 0.1,
        **(o or {}),
    }
    cb, seen = _recording_quadratic(scale)
    opt = np.array(
        [
            o["eta_plus"],
            o["eta_minus"],
            o["Delta_min"],
            o["Delta_max"],
            o["delta"],
            o["I_max"],
            o["Delta_0"],
            0.0,
        ]
    )
    trace = np.full((I_max + 1, 5), np.nan)
    out = kernel(function_address(cb), np.asarray(w0, float), np.zeros(1), opt, trace)
    return out, np.array(seen), trace


def test_irprop_minus_by_hand():
    """J = 1/2 (w1^2 + w2^2) from (0.25, 1), Delta_0 = 0.1, eta = 1.6 / 0.5. Coordinate 1 changes
    sign at the second evaluation: iRprop- halves its step and leaves it where it is; plain RPROP
    halves it and puts it back to 0.15. Coordinate 2 never changes sign and moves alike in both."""
    from solvers.compiled.rcprop_kernel import irprop_minus_solve, rprop_solve

    _, seen, trace = _run_kernel(irprop_minus_solve, [1.0, 1.0], [0.25, 1.0], 4)
    expected = [
        (0.25, 1.0),  # g > 0: both step by -0.1
        (0.15, 0.9),  # signs agree: steps 0.16
        (-0.01, 0.74),  # coordinate 1 flips: its step 0.08, no move; coordinate 2 step 0.256
        (-0.01, 0.484),  # stored derivative 0: step 0.08 unchanged, move +0.08; 0.4096
        (0.07, 0.0744),
    ]
    np.testing.assert_allclose(seen, expected, rtol=0, atol=1e-15)
    # sign changes per iteration (at the fourth, coordinate 1 crosses zero again: -0.01 -> 0.07)
    np.testing.assert_array_equal(trace[:, 4], [0, 0, 1, 0, 1])
    _, seen_rp, _ = _run_kernel(rprop_solve, [1.0, 1.0], [0.25, 1.0], 4)
    np.testing.assert_allclose(seen_rp[:3], expected[:3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(seen_rp[3], (0.15, 0.484), rtol=0, atol=1e-15)  # eq. 20: put back


def _reference(f, w0, o, variant):
    """Plain numpy twin of eq. 19-20 (``rprop``) and of iRprop- (``irprop-``): the points evaluated."""
    u = np.array(w0, float)
    _, g = f(u)
    seen = [u.copy()]
    d = np.full(u.size, o["Delta_0"])
    gp = np.zeros(u.size)
    up = u.copy()
    for _ in range(o["I_max"]):
        s = gp * g
        d = np.where(s > 0, np.minimum(o["eta_plus"] * d, o["Delta_max"]), d)
        d = np.where(s < 0, np.maximum(o["eta_minus"] * d, o["Delta_min"]), d)
        flip = s < 0
        if variant == "rprop":
            new = np.where(flip, up, u - np.sign(g) * d)
            up = np.where(flip, up, u)
        else:
            new = u - np.sign(np.where(flip, 0.0, g)) * d
        gp = np.where(flip, 0.0, g)
        u = new
        _, g = f(u)
        seen.append(u.copy())
    return np.array(seen)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rprop_variants_match_their_numpy_twins_and_differ_after_a_sign_change(seed):
    from solvers.compiled.rcprop_kernel import irprop_minus_solve, rprop_solve

    rng = np.random.default_rng(seed)
    scale = rng.uniform(0.2, 5.0, size=2)
    w0 = rng.normal(size=2)
    o = {
        "eta_plus": 1.6,
        "eta_minus": 0.5,
        "Delta_min": 1e-10,
        "Delta_max": 15.0,
        "Delta_0": 0.1,
        "I_max": 25,
    }

    def f(u):
        return 0.5 * float(scale @ (u * u)), scale * u

    first = {}
    for kernel, variant in ((rprop_solve, "rprop"), (irprop_minus_solve, "irprop-")):
        _, seen, trace = _run_kernel(kernel, scale, w0, o["I_max"])
        np.testing.assert_allclose(seen, _reference(f, w0, o, variant), rtol=1e-13, atol=1e-15)
        first[variant] = (seen, trace)
    (a, ta), (b, _) = first["rprop"], first["irprop-"]
    flip = int(np.argmax(ta[:, 4] > 0))  # the first iteration with a sign change
    assert flip > 0
    np.testing.assert_array_equal(a[: flip + 1], b[: flip + 1])  # the same until it
    assert not np.array_equal(a[flip + 1], b[flip + 1])  # then the flipped coordinates part


def test_irprop_backend_is_rprop_with_variant_irprop(eight):
    _, ocp, steps = eight
    assert resolve_options("irprop", {})["variant"] == "irprop-"
    assert "variant" not in resolve_options("rcprop", {})  # RCPROP's options are as they were
    with pytest.raises(ConfigError, match="rcprop.variant"):
        resolve_options("rcprop", {"variant": "irprop-"})
    with pytest.raises(ConfigError, match="rprop.variant"):
        resolve_options("rprop", {"variant": "irprop+"})
    ir = make_solver("irprop", ocp, {})
    ir2 = make_solver("rprop", ocp, {"variant": "irprop-"})
    rp = make_solver("rprop", ocp, {})
    for q, window, warm, best in steps:
        a, b, c = (s.solve(q, window, warm) for s in (ir, ir2, rp))
        np.testing.assert_array_equal(a.u, b.u)
        assert a.extras["backtracks"] > 0  # sign changes happened ...
        assert not np.array_equal(a.u, c.u)  # ... and there the variants part
        assert a.success and a.cost < float(
            ocp.cost(warm if warm is not None else 0 * a.u, ocp.param(q, window))
        )


# --- RCPROP unchanged ----------------------------------------------------------------------------


def _fixed_points(name):
    """The problems the values below were recorded on: the scenario's first step from rest, then
    two perturbed states along the reference with random warm starts."""
    sc = load(name)
    ocp = OCP(sc.problem())
    Np = sc.spec.Np
    refs = sc.reference_trajectory(200 + Np + 1)
    rng = np.random.default_rng(7)
    pts = [(np.array(sc.q0), refs[0 : Np + 1], None)]
    for j in (40, 120):
        q = refs[j] + rng.normal(scale=[0.05, 0.05, 0.05, 0.3, 0.3, 0.3])
        pts.append((q, refs[j : j + Np + 1], rng.normal(scale=0.5, size=ocp.spec.n_u)))
    return ocp, pts


#: RCPROP's and default rprop's results on the fixed points, per (scenario, solver): per point the
#: backtracks, the cost and u as float.hex, recorded with the tree of commit 2cb80ac (before iRprop-
#: and the first-order backends) on this project's machine. Every solve ran its 20 iterations
#: (BUDGET_EXHAUSTED). Another libm or C compiler may change the last bits of the generated C's
#: results; then re-record from a commit known to be unchanged.
RECORDED_FILE = Path(__file__).resolve().parent / "data" / "rcprop_unchanged.json"
RECORDED = {
    (r["scenario"], r["solver"]): r["points"]
    for r in json.loads(RECORDED_FILE.read_text(encoding="utf-8"))["runs"]
}


@pytest.mark.parametrize("key", list(RECORDED), ids=[f"{a}-{b}" for a, b in RECORDED])
def test_rcprop_and_default_rprop_unchanged_to_the_bit(key):
    name, solver = key
    ocp, pts = _fixed_points(name)
    s = make_solver(solver, ocp, {})
    for (q, window, warm), point in zip(pts, RECORDED[key], strict=True):
        r = s.solve(q, window, warm)
        assert r.status is Status.BUDGET_EXHAUSTED and r.iterations == 20
        assert r.extras["backtracks"] == point["backtracks"]
        assert float(r.cost).hex() == point["cost"]
        assert [float(x).hex() for x in r.u] == point["u"]
