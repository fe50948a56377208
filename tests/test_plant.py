"""The simulated plant's mismatch keys (scenarios/plant.py, benchmarks/harness/plant.py): the same
draws for every solver and every repeat, a delay that applies each input late, an RK4 plant against
an independent fine integration, the plant's own parameters, the disturbance's bounds, the
measurement's bias, and bad values refused in one line."""

from __future__ import annotations

import numpy as np
import pytest
from guarantees_helpers import assert_one_line_error, cli
from scipy.integrate import solve_ivp

from benchmarks.harness.closed_loop import run_closed_loop
from benchmarks.harness.plant import Plant
from scenarios import load, scenario_names
from scenarios import plant as plant_keys
from solvers.problem.ocp import OCP

ROBOT_STATES = ["x", "y", "theta", "vx", "vy", "omega"]
ROBOT_INPUTS = ["ax", "ay", "atheta"]
CART_STATES = ["p", "theta", "v", "dtheta"]

#: A robot plant off in every way its model allows (it has no parameters), over ten steps.
ROBOT_OFF = {
    "duration": 0.5,
    "suboptimality": False,
    "seed": 7,
    "actuator_gain": {"uniform": [0.8, 1.2]},
    "noise_std": [0.01, 0.01, 0.005, 0.02, 0.02, 0.01],
    "noise_bias": [0.005, -0.01, 0.0, 0.0, 0.0, 0.02],
    "disturbance": [0.0, 0.0, 0.0, 0.02, 0.02, 0.05],
}
#: A cartpole plant with its masses drawn, over ten steps of a short horizon.
CART_OFF = {
    "duration": 0.2,
    "Np": 5,
    "Nc": 5,
    "q0": [0.1, 0.05, 0.0, 0.0],
    "suboptimality": False,
    "seed": 7,
    "plant": {
        "m": {"uniform": [0.7, 1.3], "relative": True},
        "M": {"normal": [1.0, 0.1], "relative": True},
    },
    "actuator_gain": {"uniform": [0.8, 1.2]},
    "disturbance": [0.0, 0.0, 0.01, 0.03],
}


def _loop(sc, solver):
    """``solver``'s closed loop of ``sc`` (its steps and each step's returned input)."""
    out = run_closed_loop(sc, solver, "t", OCP(sc.problem(solver)), None, call_cost_too=False)
    assert out.run_status == "done"
    return out


def _kicks(sc, steps, states, inputs):
    """What the plant's state got beyond its own step at each step: the next true state minus the
    step of a plant with the same draws and no disturbance from the recorded state and input."""
    calm = Plant(sc.with_overrides({"disturbance": [0.0] * len(states)}, "t"), len(steps))
    q, u = steps[states].to_numpy(), steps[inputs].to_numpy()
    return np.array([q[k + 1] - calm.step(k, q[k], u[k]) for k in range(len(q) - 1)])


# -- the same draws for every solver, and the same run twice ---------------------------------------
def test_every_solver_meets_the_same_plant_and_a_run_repeats():
    sc = load("eight").with_overrides(ROBOT_OFF, "t")
    rc, ip = _loop(sc, "rcprop").steps, _loop(sc, "ipopt").steps
    meas = [c + "_meas" for c in ROBOT_STATES]
    # the two solvers took different paths (the same draws are not the same trajectory)
    assert np.abs(rc[ROBOT_INPUTS].to_numpy() - ip[ROBOT_INPUTS].to_numpy()).max() > 1e-3
    offsets = rc[meas].to_numpy() - rc[ROBOT_STATES].to_numpy()
    ip_offsets = ip[meas].to_numpy() - ip[ROBOT_STATES].to_numpy()
    np.testing.assert_allclose(ip_offsets, offsets, atol=1e-14)
    # the documented streams: the noise from default_rng(seed), then the bias; the gains and the
    # disturbance each from their own
    noise = np.random.default_rng(7).standard_normal((10, 6)) * ROBOT_OFF["noise_std"]
    np.testing.assert_allclose(offsets, noise + ROBOT_OFF["noise_bias"], atol=1e-14)
    gains = [np.random.default_rng([7, 3, i]).uniform(0.8, 1.2) for i in range(3)]
    assert sc.as_dict()["plant_drawn"] == {"actuator_gain": gains}
    kicks = _kicks(sc, rc, ROBOT_STATES, ROBOT_INPUTS)
    np.testing.assert_allclose(_kicks(sc, ip, ROBOT_STATES, ROBOT_INPUTS), kicks, atol=1e-12)
    uniform = np.random.default_rng([7, 1, 0]).uniform(-1.0, 1.0, (10, 6))
    np.testing.assert_allclose(kicks, (uniform * ROBOT_OFF["disturbance"])[:9], atol=1e-12)
    assert np.abs(kicks[:, 3:]).min() > 0  # the disturbance was there
    again = _loop(sc, "ipopt").steps
    columns = [*ROBOT_STATES, *meas, *ROBOT_INPUTS]
    np.testing.assert_array_equal(again[columns].to_numpy(), ip[columns].to_numpy())
    other = sc.with_overrides({"seed": 8}, "t")
    assert not np.allclose(plant_keys.gains(other), gains)
    assert not np.allclose(plant_keys.measurement_offsets(other, 10), offsets)


def test_every_solver_meets_the_same_drawn_parameters():
    sc = load("cartpole_balance").with_overrides(CART_OFF, "t")
    ip, aset = _loop(sc, "ipopt").steps, _loop(sc, "active_set").steps
    m = 0.1 * np.random.default_rng([7, 2, 1]).uniform(0.7, 1.3)
    M = 1.0 * np.random.default_rng([7, 2, 0]).normal(1.0, 0.1)
    gain = np.random.default_rng([7, 3, 0]).uniform(0.8, 1.2)
    assert sc.as_dict()["plant_drawn"] == {"parameters": {"m": m, "M": M}, "actuator_gain": [gain]}
    assert Plant(sc, 10).model.parameters == plant_keys.plant_parameters(sc)
    # each loop's plant stepped with those parameters and gain: what is left is the disturbance
    kicks = plant_keys.disturbances(sc, 10)[:9]
    np.testing.assert_allclose(_kicks(sc, ip, CART_STATES, ["F"]), kicks, atol=1e-12)
    np.testing.assert_allclose(_kicks(sc, aset, CART_STATES, ["F"]), kicks, atol=1e-12)
    other = sc.with_overrides({"seed": 8}, "t")
    assert plant_keys.plant_parameters(other) != plant_keys.plant_parameters(sc)


def test_one_effect_switched_on_leaves_the_others_draws_alone():
    base = load("cartpole_balance").with_overrides({k: CART_OFF[k] for k in ("seed", "plant")}, "t")
    more = base.with_overrides({k: CART_OFF[k] for k in ("actuator_gain", "disturbance")}, "t")
    assert plant_keys.plant_parameters(more) == plant_keys.plant_parameters(base)
    noisy = more.with_overrides({"noise_std": [0.01] * 4}, "t")
    kicks = plant_keys.disturbances(noisy, 5)
    np.testing.assert_array_equal(kicks, plant_keys.disturbances(more, 5))
    np.testing.assert_array_equal(plant_keys.gains(noisy), plant_keys.gains(more))
    # a longer run of the seed starts with the same steps
    longer = plant_keys.measurement_offsets(noisy, 50)[:5]
    np.testing.assert_array_equal(longer, plant_keys.measurement_offsets(noisy, 5))
    np.testing.assert_array_equal(plant_keys.disturbances(noisy, 50)[:5], kicks)


# -- the delay -------------------------------------------------------------------------------------
@pytest.mark.parametrize("d", [0, 1, 2])
def test_a_delay_applies_each_input_d_steps_late(d):
    sc = load("eight").with_overrides({"duration": 0.5, "suboptimality": False, "delay": d}, "t")
    out = _loop(sc, "rcprop")
    applied = out.steps[ROBOT_INPUTS].to_numpy()
    computed = np.array([u[:3] for u in out.returned])
    assert len(applied) == 10
    assert np.all(np.abs(np.diff(computed, axis=0)).max(axis=1) > 0)  # a shift would show
    np.testing.assert_array_equal(applied[d:], computed[: len(computed) - d])
    np.testing.assert_array_equal(applied[:d], np.zeros((d, 3)))  # the robot's steady input
    # the plant moved under the applied input (the controller's Euler model, no other mismatch)
    q = out.steps[ROBOT_STATES].to_numpy()
    model = OCP(sc.problem()).model
    for k in range(len(q) - 1):
        np.testing.assert_allclose(q[k + 1], model.plant_step(q[k], applied[k], 0.05), atol=1e-15)
    assert sc.off_nominal_keys == (["delay"] if d else [])


def test_a_delayed_plant_starts_from_the_steady_input():
    sc = load("quadrotor").with_overrides({"delay": 2}, "t")
    plant = Plant(sc, 4)
    hover = np.full(2, 0.5 * 0.027 * 9.8)  # the quadrotor's input_reference: half its weight a pair
    u = [np.array([0.1 * k, -0.1 * k]) for k in range(1, 5)]
    got = [plant.actuate(v) for v in u]
    np.testing.assert_allclose(got[0], hover)
    np.testing.assert_allclose(got[1], hover)
    assert got[2] is u[0] and got[3] is u[1]


# -- the RK4 plant against an independent integration ----------------------------------------------
def robot_f(t, x, u):
    th, vx, vy = x[2], x[3], x[4]
    return [
        vx * np.cos(th) - vy * np.sin(th),
        vx * np.sin(th) + vy * np.cos(th),
        x[5],
        u[0],
        u[1],
        u[2],
    ]


def cartpole_f(t, x, u, M=1.0, m=0.1, l=0.6, g=9.81):
    th, v, om = x[1], x[2], x[3]
    c, s = np.cos(th), np.sin(th)
    d = M + m - m * c * c
    return [
        v,
        om,
        (-m * l * s * om * om + m * g * c * s + u[0]) / d,
        (-m * l * c * s * om * om + u[0] * c + (M + m) * g * s) / (l * d),
    ]


#: (scenario, its overrides, the continuous model written here, a sample long enough for RK4's
#: error to show in one step)
PLANTS = [
    pytest.param("eight", {}, robot_f, 0.2, id="robot"),
    pytest.param("cartpole_balance", {"plant": {"l": 0.6}}, cartpole_f, 0.05, id="cartpole-l=0.6"),
]


@pytest.mark.parametrize("name,over,f,T", PLANTS)
def test_the_rk4_plant_matches_a_fine_integration(name, over, f, T):
    base = load(name).with_overrides({"T": T, "period": 24.0, **over}, "t")
    rng = np.random.default_rng(3)
    nx, nu = base.model.nx, base.model.nu
    errors = {}
    for n in (1, 8):
        plant = Plant(base.with_overrides({"plant_integrator": "rk4", "plant_substeps": n}, "t"), 1)
        assert plant.integrator == "rk4" and plant.substeps == n
        worst = 0.0
        for _ in range(3):
            x, u = rng.uniform(-1, 1, nx), rng.uniform(-2, 2, nu)
            ref = solve_ivp(f, (0, T), x, args=(u,), method="DOP853", rtol=1e-12, atol=1e-12)
            worst = max(worst, np.abs(plant.step(0, x, u) - ref.y[:, -1]).max())
        errors[n] = worst
    assert errors[8] < 1e-8, errors
    assert errors[1] > 500 * errors[8], errors  # eight substeps: ~8^4 times closer, RK4's order
    # the controller's own step is another (Euler for the robot; the model's parameters)
    ctrl = base.spec.system
    x, u = np.full(nx, 0.5), np.full(nu, 0.5)
    ref = solve_ivp(f, (0, T), x, args=(u,), method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    assert np.abs(ctrl.plant_step(x, u, T, base.spec.integrator) - ref).max() > 1e-4


# -- the plant's own parameters --------------------------------------------------------------------
def test_a_plant_parameter_changes_the_plant_and_not_the_controller():
    short = {"duration": 0.1, "Np": 5, "Nc": 5, "suboptimality": False}
    nominal = load("cartpole_balance").with_overrides(short, "t")
    heavy = nominal.with_overrides({"plant.M": 1.5}, "t")
    assert heavy.plant == {"M": 1.5} and heavy.off_nominal_keys == ["plant"]
    assert heavy.spec.parameters == nominal.spec.parameters  # the controller's: M = 1 kg
    ocp = OCP(heavy.problem("ipopt"))
    assert ocp.model.parameters.M == 1.0
    assert Plant(heavy, 1).model.parameters.M == 1.5
    a, b = _loop(nominal, "ipopt"), _loop(heavy, "ipopt")
    np.testing.assert_array_equal(b.returned[0], a.returned[0])  # the same controller, same state
    qa, qb = a.steps[CART_STATES].to_numpy(), b.steps[CART_STATES].to_numpy()
    F = b.steps["F"].to_numpy()
    for M, q in ((1.5, qb), (1.0, qa)):  # each plant's first step: its cart, to RK4's 20 ms error
        ref = solve_ivp(
            cartpole_f, (0, 0.02), q[0], args=(F[:1], M, 0.1, 0.8), rtol=1e-12, atol=1e-12
        ).y[:, -1]
        np.testing.assert_allclose(q[1], ref, atol=1e-4)
    assert np.abs(qb[1] - qa[1]).max() > 0.1
    # a relative value is a factor of the controller's; one equal to it is the nominal plant
    both = load("cartpole_balance").with_overrides(
        {"model": {"name": "cartpole", "M": 1.5}, "plant": {"M": {"value": 1.2, "relative": True}}},
        "t",
    )
    assert plant_keys.plant_parameters(both).M == pytest.approx(1.8)
    same = nominal.with_overrides({"plant.M": {"value": 1.0, "relative": True}}, "t")
    assert not same.plant_off_nominal


def test_run_json_records_the_off_nominal_keys_and_the_draws():
    sc = load("eight").with_overrides(
        {"plant_integrator": "euler", "actuator_gain": [1.0, {"uniform": [0.9, 0.9]}, 1.0]}, "t"
    )
    d = sc.as_dict()
    assert d["plant_integrator"] == "euler"
    assert d["actuator_gain"] == [1.0, {"uniform": [0.9, 0.9]}, 1.0]
    assert d["plant_off_nominal"] and d["plant_off_nominal_keys"] == ["actuator_gain"]
    assert d["plant_drawn"] == {"actuator_gain": [1.0, 0.9, 1.0]}
    nominal = load("eight").as_dict()
    assert not nominal["plant_off_nominal"] and nominal["plant_off_nominal_keys"] == []
    assert nominal["plant_drawn"] == {}
    assert {"delay": 0, "plant_substeps": 1, "plant": {}}.items() <= nominal.items()


ROBUST = {
    "robust_eight_noise_low": ["noise_std"],
    "robust_eight_noise_high": ["noise_std"],
    "robust_eight_delay": ["delay"],
    "robust_eight_gain": ["actuator_gain"],
    "robust_eight_rk4": ["plant_integrator", "plant_substeps"],
    "robust_eight_robot_slip": ["disturbance"],
    "robust_cartpole_mass": ["plant"],
}


def test_the_robustness_scenarios_differ_from_their_base_only_in_the_plant():
    assert sorted(ROBUST) == [n for n in scenario_names() if n.startswith("robust_")]
    for name, keys in ROBUST.items():
        sc = load(name)
        assert sc.off_nominal_keys == keys, name
        base = {"cartpole": "cartpole_balance", "robot": "eight_constrained"}[sc.spec.model]
        base = "eight_robot" if name == "robust_eight_robot_slip" else base
        assert sc.spec == load(base).spec, name  # the controller's problem is the base's
        for key in ("q0", "duration", "period", "reference", "suboptimality", "seed"):
            assert getattr(sc, key) == getattr(load(base), key), (name, key)


# -- the disturbance and the bias ------------------------------------------------------------------
def test_the_disturbance_stays_in_its_bounds():
    sc = load("robust_eight_robot_slip")
    b = np.array(sc.disturbance)
    kicks = plant_keys.disturbances(sc, 5000)
    assert kicks.shape == (5000, 6)
    assert np.all(np.abs(kicks) <= b)
    assert np.all(kicks[:, :3] == 0)  # the positions and the heading get none
    np.testing.assert_allclose(np.abs(kicks[:, 3:]).max(axis=0), b[3:], rtol=2e-3)  # up to them
    assert np.all(np.abs(kicks[:, 3:].mean(axis=0)) < 0.03 * b[3:])  # around zero
    assert plant_keys.disturbances(load("eight_robot"), 5) is None


def test_a_bias_shifts_the_measured_state():
    bias = [0.01, -0.02, 0.03, 0.0, 0.0, 0.0]
    base = load("eight").with_overrides({"duration": 0.2, "suboptimality": False}, "t")
    biased = base.with_overrides({"noise_bias": bias}, "t")
    meas = [c + "_meas" for c in ROBOT_STATES]
    a, b = _loop(base, "rcprop"), _loop(biased, "rcprop")
    off = b.steps[meas].to_numpy() - b.steps[ROBOT_STATES].to_numpy()
    np.testing.assert_allclose(off, np.tile(bias, (4, 1)), atol=1e-15)
    assert np.abs(b.returned[0] - a.returned[0]).max() > 1e-3  # the controller acts on what it sees
    noisy = biased.with_overrides({"noise_std": [0.01] * 6}, "t")
    np.testing.assert_allclose(
        plant_keys.measurement_offsets(noisy, 4) - bias,
        plant_keys.measurement_offsets(noisy.with_overrides({"noise_bias": [0.0] * 6}, "t"), 4),
        atol=1e-15,
    )


# -- bad values: one line, exit 2 ------------------------------------------------------------------
QUICK = ["--solver", "rcprop", "--no-suboptimality", "--quiet", "--set", "duration=0.2"]

BAD_SETS = [
    ("delay=-1", "delay must be in 0..1000"),
    ("delay=1.5", "delay must be an integer"),
    ("plant_substeps=0", "plant_substeps must be in 1..1000"),
    ("plant_integrator=rk5", "plant_integrator must be controller | euler | rk4"),
    ("disturbance=[-0.1,0,0,0,0,0]", "disturbance must be non-negative"),
    ("disturbance=[0,0,0]", "disturbance must be a list of 6 numbers"),
    ("noise_bias=[nan,0,0,0,0,0]", "noise_bias must be finite"),
    ("actuator_gain={uniform=[1.2,0.8]}", "actuator_gain.uniform must be [LO, HI] with LO <= HI"),
    ("actuator_gain={normal=[1.0,-0.1]}", "actuator_gain.normal must be [MEAN, STD] with STD >= 0"),
    ("actuator_gain={gauss=[1.0,0.1]}", "actuator_gain must be a number or a table of one of"),
    ("actuator_gain=[1,{value=1},1,1]", "actuator_gain must be a list of 3 numbers or"),
    ("plant.m=0.2", "unknown parameter plant.m of model 'robot' (it has no parameters)"),
]


@pytest.mark.parametrize("expr,needle", BAD_SETS, ids=[b[0] for b in BAD_SETS])
def test_bad_plant_values_from_the_command_line_are_one_line(expr, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = cli(["run", "eight", *QUICK, "--set", expr, "--out", tmp_path / "out"])
    assert_one_line_error(res, needle)
    assert list(tmp_path.iterdir()) == []


BAD_TABLES = [
    ("mass = 0.2", "unknown parameter plant.mass of model 'cartpole' (valid: M, m, l, g)"),
    ("m = -0.1", "plant.m must be > 0, got -0.1"),
    ("m = { uniform = [0.0, 0.2] }", "plant.m must be > 0, got 0.0"),
    ("m = { uniform = [0.5, 1.5], relative = 1 }", "plant.m.relative must be true or false"),
    ("m = { value = 1.0, uniform = [0.9, 1.1] }", "plant.m must be a number or a table of one of"),
    ("m = { normal = [0.1] }", "plant.m.normal must be two finite numbers [MEAN, STD]"),
    ("m = { normal = [-1.0, 0.0] }", "plant.m must be > 0, got -1.0 (drawn from"),
    ("m = 'heavy'", "plant.m must be a number or a table"),
]


@pytest.mark.parametrize("table,needle", BAD_TABLES, ids=[b[0] for b in BAD_TABLES])
def test_bad_plant_tables_in_a_file_are_one_line(table, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "mine.toml"
    f.write_text(f'model = "cartpole"\nduration = 0.1\n[plant]\n{table}\n', encoding="utf-8")
    res = cli(["run", f, *QUICK, "--out", tmp_path / "out"])
    assert_one_line_error(res, needle, str(f))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]
