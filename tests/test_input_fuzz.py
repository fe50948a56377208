"""Random scenario files, ``--set`` values and engine and study options at the loading and
planning stage.

Every plan goes through ``nmpcbench run ... --dry-run``, which checks the whole sweep as a real run
does, prints the plan and writes nothing (``test_plan.py``). Whatever the input, the answer is
exit 0 (a valid plan) or one line ``nmpcbench: error: ...`` with exit 2; never a traceback, never
a file written. A NaN or an infinity anywhere in the input is always refused.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import pytest
from guarantees_helpers import ERROR_PREFIX, cli, snapshot
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

SCENARIOS = ["eight", "eight_constrained", "eight_heading", "nosuch"]
SOLVERS = ["rcprop", "rprop", "ipopt", "active_set", "nosuch"]

# -- values ---------------------------------------------------------------------------------------
special_floats = st.sampled_from(
    [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 1e-300, 5e-324, 1e12]
)
non_finite_floats = st.sampled_from([math.nan, math.inf, -math.inf])
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True), special_floats)
any_int = st.one_of(
    st.integers(-(10**6), 10**6), st.sampled_from([0, -1, 10**9, 10**15, 2**63, -(2**63)])
)
short_text = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=12)
scalar = st.one_of(any_float, any_int, st.booleans(), short_text)
anything = st.recursive(scalar, lambda inner: st.lists(inner, max_size=7), max_leaves=12)


def vec(n: int, lo: float, hi: float):
    return st.lists(st.floats(lo, hi), min_size=n, max_size=n)


#: Values that are often valid, so that many plans get through to the end of the checks.
PLAUSIBLE = {
    "title": short_text,
    "paper_table": st.integers(0, 4),
    "reference": st.sampled_from(["eight", "eight_heading", "nosuch", "missing.csv"]),
    "period": st.floats(1.0, 50.0),
    "duration": st.floats(0.0, 2.0),
    "T": st.floats(0.01, 0.2),
    "q0": vec(6, -1.0, 1.0),
    "Np": st.integers(1, 40),
    "Nc": st.integers(1, 20),
    "Q": vec(6, 0.0, 100.0),
    "Q0": vec(6, 0.0, 100.0),
    "R": vec(3, 0.0, 1.0),
    "constraints": st.sampled_from(["none", "penalty", "hard", "soft"]),
    "mu": st.floats(0.0, 1000.0),
    "vmax": st.floats(0.1, 5.0),
    "wmax": st.floats(0.1, 5.0),
    "atmax": st.floats(0.1, 5.0),
    "anmax": st.floats(0.1, 5.0),
    "blocking": st.sampled_from(["hold", "zero"]),
    "terminal_penalty": st.booleans(),
    "suboptimality": st.booleans(),
    "noise_std": vec(6, 0.0, 0.1),
    "actuator_gain": vec(3, 0.5, 1.5),
    "seed": st.integers(0, 1000),
}
OPTIONS = {
    "rcprop.I_max": st.integers(1, 50),
    "rcprop.eta_plus": st.floats(1.01, 3.0),
    "rcprop.eta_minus": st.floats(0.1, 0.9),
    "rcprop.Delta_0": st.floats(1e-3, 1.0),
    "rcprop.gradient": st.sampled_from(["codegen", "handwritten", "other"]),
    "ipopt.tol": st.floats(1e-10, 1e-4),
    "ipopt.hessian": st.sampled_from(["exact", "gauss_newton", "limited-memory"]),
    "active_set.max_iter": st.integers(1, 100),
}


def _backend_options() -> dict[str, object]:
    """Every option of every installed backend, each drawn near its default or off its type."""
    from solvers.registry import available_solvers, solver_class

    out: dict[str, object] = {}
    for name in available_solvers():
        for option, default in solver_class(name).info.defaults.items():
            if isinstance(default, bool):
                near = st.booleans()
            elif isinstance(default, int):
                near = st.integers(max(0, default // 4), default * 4 + 1)
            elif isinstance(default, float):
                near = st.floats(default / 10, default * 10 + 1e-3)
            elif isinstance(default, str):
                near = st.sampled_from([default, "other"])
            else:
                near = st.just(default)
            out.setdefault(f"{name}.{option}", st.one_of(near, anything))
    return out


OPTIONS = {**_backend_options(), **OPTIONS}
KEYS = sorted(PLAUSIBLE) + sorted(OPTIONS) + ["nosuch", "rcprop.nosuch", "nosolver.x"]


VECTORS = {"q0": 6, "Q": 6, "Q0": 6, "R": 3, "noise_std": 6, "actuator_gain": 3}


@st.composite
def spoiled_vector(draw, n: int, non_finite_only: bool = False):
    """A vector of the right length with one special number (NaN, inf, huge, tiny, negative)."""
    v = draw(vec(n, 0.0, 10.0))
    special = non_finite_floats if non_finite_only else special_floats
    v[draw(st.integers(0, n - 1))] = draw(special)
    return v


def value_for(key: str):
    """Mostly plausible values, often one special number where a plausible one would go, now and
    then anything at all."""
    plausible = PLAUSIBLE[key] if key in PLAUSIBLE else OPTIONS.get(key)
    if plausible is None:
        return anything
    if key in VECTORS:
        spoiled = spoiled_vector(VECTORS[key])
    else:
        spoiled = st.one_of(special_floats, any_int)
    return weighted((6, plausible), (3, spoiled), (1, anything))


def weighted(*choices):
    """One of the strategies, each drawn with its weight."""
    total = sum(w for w, _ in choices)

    def pick(i):
        for w, strategy in choices:
            if i < w:
                return strategy
            i -= w
        raise AssertionError(i)

    return st.integers(0, total - 1).flatmap(pick)


# -- TOML text ------------------------------------------------------------------------------------
def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def non_finite(v) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, list):
        return any(non_finite(x) for x in v)
    return False


#: Every key that holds numbers that must be finite.
NUMERIC = sorted(VECTORS) + [
    "period",
    "duration",
    "T",
    "mu",
    "vmax",
    "wmax",
    "atmax",
    "anmax",
    "rcprop.eta_plus",
    "rcprop.eta_minus",
    "rcprop.Delta_0",
    "ipopt.tol",
]


@st.composite
def one_non_finite(draw):
    """(key, value): a NaN or an infinity where a number is wanted."""
    key = draw(st.sampled_from(NUMERIC))
    if key in VECTORS:
        return key, draw(spoiled_vector(VECTORS[key], non_finite_only=True))
    return key, draw(non_finite_floats)


def rarely(draw, one_in: int) -> bool:
    # not 0: Hypothesis draws small integers far more often than the others
    return draw(st.integers(0, one_in - 1)) == one_in // 2


@st.composite
def scenario_files(draw):
    """(TOML text, whether it holds a NaN or an infinity): mostly plausible keys, often with one
    vector spoiled by a special number, now and then anything or plain garbage."""
    if rarely(draw, 20):
        return draw(st.text(st.characters(min_codepoint=9, max_codepoint=126), max_size=80)), None
    top, tables = [], {}
    bad = False
    items = [
        (k, draw(value_for(k)))
        for k in draw(st.lists(st.sampled_from(KEYS), max_size=4, unique=True))
    ]
    if draw(st.booleans()):  # plausible but for one NaN or infinity
        items = [
            (k, draw(PLAUSIBLE[k] if k in PLAUSIBLE else OPTIONS.get(k, anything)))
            for k, _ in items
        ]
        key, spoiled = draw(one_non_finite())
        items = [(k, v) for k, v in items if k != key] + [(key, spoiled)]
    for key, v in items:
        bad |= non_finite(v)
        if "." in key:
            solver, option = key.split(".", 1)
            tables.setdefault(solver, []).append(f"{option} = {toml_value(v)}")
        else:
            top.append(f"{key} = {toml_value(v)}")
    text = "\n".join(top) + "\n"
    for solver, lines in tables.items():
        text += f"\n[solvers.{solver}]\n" + "\n".join(lines) + "\n"
    return text, bad


def set_value_text(v) -> str:
    return toml_value(v).replace(" ", "")


@st.composite
def set_options(draw):
    """(--set expressions, whether any holds a NaN or an infinity)."""
    sets, bad = [], False
    for _ in range(draw(st.integers(0, 3))):
        if rarely(draw, 20):  # garbage
            sets.append(
                draw(st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=30))
            )
            continue
        if rarely(draw, 5):  # one NaN or infinity where a number is wanted
            key, v = draw(one_non_finite())
            sets.append(f"{key}={set_value_text(v)}")
            bad = True
            continue
        if rarely(draw, 6):  # keys in step
            pairs = draw(
                st.lists(st.tuples(st.integers(1, 30), st.integers(1, 30)), min_size=1, max_size=3)
            )
            sets.append("Np:Nc=" + ",".join(f"{a}:{b}" for a, b in pairs))
            continue
        key = draw(st.sampled_from(KEYS))
        values = draw(st.lists(value_for(key), min_size=1, max_size=3))
        bad |= any(non_finite(v) for v in values)
        sets.append(f"{key}=" + ",".join(set_value_text(v) for v in values))
    return sets, bad


@st.composite
def engine_and_study(draw):
    """The options of the newer features: a work-precision study (``--precision``, ``--ladder``,
    ``--replay-source``), a Dask engine (``--cluster``, ``--scheduler``) and the measurement
    (``--rounds``, ``--max-rounds``, ``--block``, ``--cpu``), valid or not; and text values holding
    control characters."""
    argv: list[str] = []
    if draw(st.booleans()):
        argv.append("--precision")
    for _ in range(draw(st.integers(0, 2))):
        key = draw(st.sampled_from([k for k in OPTIONS if "." in k] + ["nosuch.x", "rcprop"]))
        values = draw(st.lists(OPTIONS.get(key, anything), min_size=1, max_size=3))
        argv += ["--ladder", f"{key}=" + ",".join(set_value_text(v) for v in values)]
    if draw(st.booleans()):
        argv += ["--replay-source", draw(st.sampled_from(SOLVERS))]
    engine = draw(st.integers(0, 2))
    if engine == 1:
        argv += ["--cluster", draw(st.sampled_from(CLUSTERS))]
    elif engine == 2:
        argv += ["--scheduler", draw(st.sampled_from(SCHEDULERS))]
    for option, values in TIMING_OPTIONS.items():
        if draw(st.booleans()):
            argv += [option, draw(st.sampled_from(values))]
    if draw(st.booleans()):
        text = draw(st.text(st.characters(min_codepoint=0, max_codepoint=0x2030), max_size=8))
        argv += ["--set", f"{draw(st.sampled_from(['title', 'description']))}={json.dumps(text)}"]
    return argv


TIMING_OPTIONS = {
    "--rounds": ["1", "3", "100", "0", "-1", "101", "1000000000", "x", "2.5"],
    "--max-rounds": ["3", "9", "100", "2", "0", "101", "x"],
    "--block": ["1", "40", "0", "-5", "x"],
    "--cpu": ["0", "-1", "4096", "x"],
}
CLUSTERS = ["local:1", "local:2", "local:0", "local:-1", "local:100000", "local:x", "foo", ""]
SCHEDULERS = [
    "tcp://127.0.0.1:8786",
    "127.0.0.1:8786",
    "garbage",
    "tcp://127.0.0.1:abc",
    "foo://127.0.0.1:8786",
    "inproc://xyz",
    "tcp://127.0.0.1:99999",
    "tcp://[::1]:8786",
    "",
]


# -- the test -------------------------------------------------------------------------------------
def _dry_run(argv, folder: Path):
    out = folder / "out"
    before = snapshot(folder)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        res = cli([*argv, "--dry-run", "--out", out], timeout=10)
    finally:
        os.chdir(cwd)
    assert "Traceback" not in res.err, res.err[-3000:]
    assert not out.exists(), "a dry run wrote its --out folder"
    after = snapshot(folder)
    assert after == before, f"a dry run wrote {sorted(set(after) - set(before))}"
    return res


#: Known cases first (a NaN in a file, overlapping axes, odd numbers), then the random ones.
KNOWN = {
    "scenario file": {
        "scenario": ("duration = 0.2\nQ = [nan, 1.0, 1.0, 1.0, 1.0, 1.0]\n", True),
        "sets": (["Np:Nc=6:3,8:4", "Np=10"], False),
        "solvers": ["rcprop"],
    },
    "built-in scenario": {
        "scenario": "eight",
        "sets": (["actuator_gain=[inf,1,1]", "duration=1e300", "T=1e-300"], True),
        "solvers": ["rcprop"],
    },
}


@pytest.mark.parametrize("kind", list(KNOWN))
def test_random_plans_are_a_plan_or_one_line(kind, tmp_path):
    first = _dry_run(["run", "eight", "--solver", "rcprop"], tmp_path)
    assert first.code == 0, f"nmpcbench run has no working --dry-run: {first.err.strip()}"

    def check(scenario, sets, solvers):
        folder = Path(tempfile.mkdtemp(dir=tmp_path))
        bad = False
        if isinstance(scenario, tuple):
            text, bad_file = scenario
            bad = bool(bad_file)
            f = folder / "fuzzed.toml"
            f.write_text(text, encoding="utf-8")
            name = str(f)
        else:
            name = scenario
        set_args, bad_sets = sets
        bad |= bad_sets
        argv = ["run", name]
        for s in solvers:
            argv += ["--solver", s]
        for s in set_args:
            argv += ["--set", s]
        res = _dry_run(argv, folder)
        assert res.code in (0, 2), f"exit {res.code}: {res.err[-2000:]}"
        if res.code == 2:
            assert len(res.lines) == 1 and res.lines[0].startswith(ERROR_PREFIX), res.err[-2000:]
        elif bad:
            pytest.fail(f"a NaN or an infinity was accepted: {argv}")

    strategies = given(
        scenario=scenario_files() if kind == "scenario file" else st.sampled_from(SCENARIOS),
        sets=set_options(),
        solvers=st.lists(st.sampled_from(SOLVERS), max_size=2),
    )
    run = settings(
        max_examples=50,
        deadline=None,
        derandomize=True,  # the same examples on every run: CI stays reproducible
        database=None,
        suppress_health_check=list(HealthCheck),
    )(example(**KNOWN[kind])(strategies(check)))
    run()


def test_random_engine_and_study_options_are_a_plan_or_one_line(tmp_path, monkeypatch):
    """A dry run checks the engine's options and plans the study without connecting to or
    starting any Dask worker."""
    monkeypatch.delenv("NMPCBENCH_SCHEDULER", raising=False)

    def check(flags, solvers, sets):
        folder = Path(tempfile.mkdtemp(dir=tmp_path))
        argv = ["run", "eight", "--set", "duration=0.2", *flags]
        for s in solvers:
            argv += ["--solver", s]
        for s in sets[0]:
            argv += ["--set", s]
        res = _dry_run(argv, folder)
        assert res.code in (0, 2), f"exit {res.code}: {res.err[-2000:]}"
        if res.code == 2:
            assert len(res.lines) == 1 and res.lines[0].startswith(ERROR_PREFIX), res.err[-2000:]
        else:
            assert not any(c in "".join(argv) for c in "\n\r\x00"), f"accepted: {argv}"

    run = settings(
        max_examples=60,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )(
        given(
            flags=engine_and_study(),
            solvers=st.lists(st.sampled_from(SOLVERS), max_size=2),
            sets=set_options(),
        )(check)
    )
    run()
