"""The first-order peers in RCPROP's call path: gd / nesterov (Armijo) and iRprop- (rprop variant).

Correctness only (never timing): the tight gradient methods reach IPOPT's optimum, every accepted
gradient step meets Armijo's test, iRprop-'s update rule on a hand-checked case and against a plain
numpy twin of rprop's and iRprop-'s rules, and RCPROP's (and default rprop's) results equal to the
last bit to those recorded before iRprop- and the first-order kernel were added.
"""

import ctypes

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


#: (scenario, solver) -> per fixed point (backtracks, cost, u), as float.hex, recorded with the
#: tree of commit 2cb80ac (before iRprop- and the first-order backends) on this project's machine.
#: Every solve ran its 20 iterations (BUDGET_EXHAUSTED). Another libm or C compiler may change the
#: last bits of the generated C's results; then re-record from a commit known to be unchanged.
RECORDED = {
    ("eight", "rcprop"): [
        (
            2,
            "0x1.22e04271ed4f1p+5",
            (
                "0x1.8103582be0b0fp+1",
                "0x1.bb2aa7c133383p+3",
                "-0x1.224485627765fp-1",
                "-0x1.cc9dbc5a01554p-1",
                "0x1.c45db5bcf07d0p+1",
                "0x1.ce146454d80d9p-4",
                "-0x1.748d9864b126ap+1",
                "-0x1.3f063ab028f12p+0",
                "0x1.0339bdb34bbedp-3",
            ),
        ),
        (
            5,
            "0x1.fc48ae945735ep-1",
            (
                "0x1.eb4bbfadf4fe1p+1",
                "0x1.36811f52a73d5p+0",
                "0x1.22603d2b11a17p+2",
                "0x1.ae11e9117f1e8p+0",
                "0x1.d8bfbba852d5dp-2",
                "0x1.1914c7c1ade0dp+1",
                "0x1.dbbcebb8cdb09p-4",
                "-0x1.4c528d14380eap-4",
                "-0x1.542d64d3d4cd2p-3",
            ),
        ),
        (
            3,
            "0x1.616bb0cbbfe60p+2",
            (
                "0x1.e658b5d77f2f2p+2",
                "0x1.0493e163fd303p+3",
                "0x1.20f0aa174079bp+3",
                "0x1.902df45855913p+1",
                "0x1.6ed1c2a3651eep+1",
                "0x1.a5bad8de5e16bp+1",
                "0x1.2741661577f1ep-1",
                "-0x1.20b012cb90870p-1",
                "-0x1.b536800d76d36p-3",
            ),
        ),
    ],
    ("eight_constrained", "rcprop"): [
        (
            8,
            "0x1.6d74e830643f9p+5",
            (
                "0x1.c7be32e9abe88p-4",
                "0x1.00953bbbedd77p+0",
                "-0x1.148844a9f57eep-4",
                "-0x1.fd0fb3f2ce4dep-1",
                "0x1.00953bbbedd77p+0",
                "-0x1.5e209cada036ep-5",
                "-0x1.00247d8dca589p+0",
                "0x1.00247d8dca589p+0",
                "-0x1.1114a5538c193p-7",
            ),
        ),
        (
            9,
            "0x1.204de44073dd7p+1",
            (
                "0x1.e58e30968742bp-1",
                "0x1.fe3dcc005191dp-1",
                "0x1.58275f4c40b52p-1",
                "0x1.37512cf597dd6p-1",
                "0x1.26b42de7b1150p-1",
                "0x1.18c2c8665c9b5p+0",
                "0x1.f1250c0049808p-1",
                "-0x1.0d4ea767b199ep-4",
                "0x1.ceab923b7b079p-1",
            ),
        ),
        (
            9,
            "0x1.04f0ccc1813ddp+4",
            (
                "0x1.ea94625c1f4b5p-1",
                "0x1.c497e350df93bp-2",
                "0x1.361a72e4b04a3p+0",
                "0x1.f8567504630e0p-1",
                "0x1.f6e89c35df21ap-1",
                "-0x1.761c30f8c9987p-3",
                "0x1.9cdb89f96b371p-1",
                "0x1.0088351538751p+0",
                "0x1.21e2913072880p+0",
            ),
        ),
    ],
    ("eight", "rprop"): [
        (
            19,
            "0x1.259e396f5e85ap+5",
            (
                "0x1.b356c18631581p+1",
                "0x1.9499eba4d0912p+3",
                "-0x1.9ecac6624f80ap-2",
                "-0x1.d7e4d8dd26616p-1",
                "0x1.8ba2eba7d94d9p+1",
                "-0x1.af8df7a4e7ab7p-5",
                "-0x1.820353c93525dp+1",
                "0x1.39cad71d407e6p-3",
                "0x1.39b598d3a0fc8p-3",
            ),
        ),
        (
            16,
            "0x1.02ea76ababb79p+0",
            (
                "0x1.afce23688a05fp+1",
                "0x1.3fe57fad0d98ep+0",
                "0x1.4dc98d7ecea68p+2",
                "0x1.9b344e3baf599p+0",
                "0x1.013038adbb586p-1",
                "0x1.5459485745068p+0",
                "0x1.fa85e8842b289p-2",
                "-0x1.03a00060fe122p-3",
                "-0x1.2bdf19208604cp-7",
            ),
        ),
        (
            15,
            "0x1.6ae2fd0153d0fp+2",
            (
                "0x1.bc6832fd3c399p+2",
                "0x1.e8ae5a7b750f0p+2",
                "0x1.219364632b628p+3",
                "0x1.3273487eec209p+2",
                "0x1.3de7f8ddb1adcp+1",
                "0x1.0201a9c75814bp+2",
                "0x1.2197c1f81d37ep-3",
                "0x1.2748b18fde100p-7",
                "0x1.41966b086797bp-3",
            ),
        ),
    ],
    ("eight_constrained", "rprop"): [
        (
            19,
            "0x1.6d4c44a9718b7p+5",
            (
                "0x1.70ca986a19a48p-1",
                "0x1.ffa7eb6bf4450p-1",
                "-0x1.7c44f4fc96bf0p-3",
                "-0x1.ffa7eb6bf4450p-1",
                "0x1.ffa7eb6bf4450p-1",
                "0x1.2839042d8c2acp-8",
                "-0x1.ffa7eb6bf4450p-1",
                "0x1.ffa7eb6bf4450p-1",
                "0x1.583a53b8e4b89p-5",
            ),
        ),
        (
            17,
            "0x1.a79babaaa2576p+0",
            (
                "0x1.fe46860176907p-1",
                "0x1.009f18c06f757p+0",
                "0x1.f6c8db7eadb05p+0",
                "0x1.0084b50669a78p+0",
                "0x1.23499dd98f1bdp-1",
                "0x1.fece267aa65fbp+0",
                "0x1.ff6106a6c719ep-1",
                "-0x1.9203af2302645p-5",
                "0x1.a6cc47e2144f8p-1",
            ),
        ),
        (
            17,
            "0x1.a905c55c5841bp+3",
            (
                "0x1.f9ffa186b7e97p-1",
                "0x1.f5c32f0e0c4a0p-1",
                "0x1.fa8e7449fb49ep+0",
                "0x1.fdd75730d74f0p-1",
                "0x1.01110ebc25223p+0",
                "0x1.f556fefe0cc4ep+0",
                "0x1.0014cfa3c8bc8p+0",
                "0x1.ffd2964e2a1bap-1",
                "0x1.fe7f535434256p+0",
            ),
        ),
    ],
}


@pytest.mark.parametrize("key", list(RECORDED), ids=[f"{a}-{b}" for a, b in RECORDED])
def test_rcprop_and_default_rprop_unchanged_to_the_bit(key):
    name, solver = key
    ocp, pts = _fixed_points(name)
    s = make_solver(solver, ocp, {})
    for (q, window, warm), (bt, cost, u) in zip(pts, RECORDED[key], strict=True):
        r = s.solve(q, window, warm)
        assert r.status is Status.BUDGET_EXHAUSTED and r.iterations == 20
        assert r.extras["backtracks"] == bt
        assert float(r.cost).hex() == cost
        assert [float(x).hex() for x in r.u] == list(u)
