"""The solver contract (solvers/base.py): every backend's declaration is complete and consistent,
its options are checked by their declared fields with one-line messages, an incomplete backend is
refused with one line when the registry loads it, and no module probes a solver's members."""

from __future__ import annotations

import ast
import dataclasses
import inspect
from pathlib import Path

import pytest
from guarantees_helpers import assert_one_line_error, cli

from solvers.base import NoOptions, Solver, SolverInfo
from solvers.checks import check_value
from solvers.compiled.loop import CompiledLoop
from solvers.errors import ConfigError
from solvers.nlpsol.backend import NlpsolBackend
from solvers.registry import available_solvers, register, resolve_options, solver_class

ROOT = Path(__file__).resolve().parent.parent
SOLVERS = available_solvers()


# -- every registered backend ---------------------------------------------------------------------
@pytest.mark.parametrize("solver", SOLVERS)
def test_every_declaration_is_complete_and_consistent(solver):
    cls = solver_class(solver)
    assert issubclass(cls, Solver) and not inspect.isabstract(cls)
    info = cls.info
    assert isinstance(info, SolverInfo) and info.name == solver
    for text in (info.description, info.notes):
        assert text and "\n" not in text
    assert dataclasses.is_dataclass(info.options) and info.options.__dataclass_params__.frozen
    fields = {f.name: f for f in dataclasses.fields(info.options)}
    assert list(info.defaults) == list(fields)  # every option declared, in order
    assert resolve_options(solver, {}) == info.defaults
    for name, f in fields.items():
        check = f.metadata["check"]  # every option is a checked field
        default = info.defaults[name]
        assert check_value(f"{solver}.{name}", default, f) == default
        if check.choices and isinstance(default, str):
            assert default in check.choices
        if check.at_least:
            assert check.at_least in fields
    for option, values in info.ladder.items():
        assert option in fields and values
        for value in values:
            assert resolve_options(solver, {option: value})[option] == value
    for option, plugins in info.choices.items():
        # the option accepts exactly the plugins declared to work here
        working = tuple(p.name for p in plugins if p.works)
        assert fields[option].metadata["check"].choices == working
    if issubclass(cls, NlpsolBackend):
        assert cls.PLUGIN in [p.name for p in info.plugins]
    if issubclass(cls, CompiledLoop):
        assert {"cost", "measure"} <= set(cls.TRACE_FIELDS)
        assert not info.hard_constraints  # the compiled loops take penalties only


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_option_refuses_a_value_of_another_type_naming_it(solver):
    for name in solver_class(solver).info.defaults:
        with pytest.raises(ConfigError) as e:
            resolve_options(solver, {name: [1, 2]})  # no option is a list
        assert str(e.value).startswith(f"{solver}.{name} must be ")
        assert "\n" not in str(e.value)


# -- the messages: the declared-field mechanism of the scenario keys ----------------------------
@pytest.mark.parametrize(
    "solver,given,message",
    [
        ("rcprop", {"eta_plus": 1.0}, "rcprop.eta_plus must be > 1, got 1.0"),
        ("rcprop", {"eta_minus": 1}, "rcprop.eta_minus must be in (0, 1), got 1.0"),
        ("rcprop", {"I_max": 0}, "rcprop.I_max must be >= 1, got 0"),
        ("rcprop", {"I_max": 0.5}, "rcprop.I_max must be an integer, got 0.5"),
        ("rcprop", {"delta": float("inf")}, "rcprop.delta must be a finite number, got inf"),
        (
            "rcprop",
            {"Delta_min": 1.0, "Delta_max": 0.5},
            "rcprop.Delta_max must be >= Delta_min, got 0.5",
        ),
        ("rcprop", {"gradient": "x"}, "rcprop.gradient must be codegen | handwritten, got 'x'"),
        ("rprop", {"variant": "irprop+"}, "rprop.variant must be rprop | irprop-, got 'irprop+'"),
        ("ipopt", {"jit": 1}, "ipopt.jit must be true or false, got 1"),
        ("ipopt", {"native": 1}, "ipopt.native must be a table, got 1"),
        ("ipopt", {"linear_solver": "ma\n27"}, "ipopt.linear_solver must hold no control"),
        ("sqp", {"tol_du": 0}, "sqp.tol_du must be > 0, got 0.0"),
        (
            "sqp",
            {"qpsol": "nope"},
            "sqp.qpsol must be qpoases | daqp | qrqp | piqp | osqp, got 'nope'",
        ),
        (
            "sqp",
            {"qpsol": "hpipm"},
            "sqp.qpsol=hpipm is unavailable here: segfaults on the dense single-shooting QP",
        ),
        (
            "active_set",
            {"qpsol": "daqp"},
            (
                "active_set.qpsol must be qpoases (active_set is sqp with qpOASES; use sqp.qpsol "
                "for another), got 'daqp'"
            ),
        ),
        (
            "alpaqa",
            {"native": {"alm": {}, "print_level": 1}},
            "alpaqa.native takes alm, panoc and lbfgs tables only, got ['print_level']",
        ),
        ("gd", {"accel": "heavy"}, "gd.accel must be none | nesterov, got 'heavy'"),
        ("gauss_newton", {"lm": -1}, "gauss_newton.lm must be >= 0, got -1.0"),
        (
            "rcprop",
            {"nope": 1},
            (
                "unknown option rcprop.nope; valid: Delta_0, Delta_max, Delta_min, I_max, delta, "
                "eta_minus, eta_plus, gradient"
            ),
        ),
    ],
)
def test_a_refused_option_is_one_line_naming_it(solver, given, message):
    with pytest.raises(ConfigError) as e:
        resolve_options(solver, given)
    assert str(e.value).startswith(message), str(e.value)
    assert "\n" not in str(e.value)


def test_options_are_resolved_to_their_declared_types():
    opts = resolve_options("rcprop", {"eta_plus": 2, "I_max": 5})
    assert opts["eta_plus"] == 2.0 and type(opts["eta_plus"]) is float
    assert opts["I_max"] == 5 and type(opts["I_max"]) is int
    assert resolve_options("ipopt", {"native": {"mu_strategy": "adaptive"}})["native"] == {
        "mu_strategy": "adaptive"
    }
    assert resolve_options("rcprop", {})["Delta_max"] == 15.0  # the relation holds for defaults


# -- incomplete backends: refused with one line when loaded ---------------------------------------
CASES = '''
from dataclasses import dataclass

import numpy as np

from solvers.base import NoOptions, Solver, SolveResult, SolverInfo, Status
from solvers.checks import checked


class NoInfo(Solver):
    """Solves, but declares nothing."""

    def solve(self, state, ref_window, warm):
        return SolveResult(np.zeros(6), 0.0, Status.CONVERGED, 0)


class NoSolve(Solver):
    """Declares, but cannot solve."""

    info = SolverInfo("nosolve", "no solve", NoOptions)


class Plain:
    """Not a Solver: what a backend looked like before the contract had a base class."""

    name = "plain"
    DEFAULTS = {}
    NOTES = "plain"

    def solve(self, state, ref_window, warm):
        return SolveResult(np.zeros(6), 0.0, Status.CONVERGED, 0)


class Misnamed(NoInfo):
    """Registered as one name, declaring another."""

    info = SolverInfo("other", "misnamed", NoOptions)
'''

BAD_INFO = '''
from dataclasses import dataclass

from solvers.base import SolverInfo
from solvers.checks import checked


@dataclass(frozen=True)
class Options:
    n: int = checked(5, ge=1)


INFO = SolverInfo({name!r}, "bad", Options, {extra})
'''

UNCHECKED = '''
from dataclasses import dataclass

from solvers.base import SolverInfo


@dataclass(frozen=True)
class Options:
    n: int = 5


INFO = SolverInfo("unchecked", "bad", Options)
'''

#: entry point -> the class of CASES it names
CLASSES = {"noinfo": "NoInfo", "nosolve": "NoSolve", "plain": "Plain", "misnamed": "Misnamed"}
#: entry point -> (its module's text, or "cases"; what the one line the registry refuses it with
#: holds)
BROKEN = {
    "noinfo": ("cases", "cases:NoInfo does not define info (solvers.base.Solver)"),
    "nosolve": ("cases", "cases:NoSolve does not define solve (solvers.base.Solver)"),
    "plain": ("cases", "cases:Plain is not a subclass of solvers.base.Solver"),
    "misnamed": ("cases", "cases:Misnamed declares the name 'other'"),
    "badladder": (
        BAD_INFO.format(name="badladder", extra="ladder={'m': (1, 2)}"),
        "(ConfigError: solver 'badladder': info.ladder names no option 'm')",
    ),
    "badrung": (
        BAD_INFO.format(name="badrung", extra="ladder={'n': (1, 0)}"),
        "(ConfigError: solver 'badrung': ladder badrung.n must be >= 1, got 0)",
    ),
    "badchoice": (
        BAD_INFO.format(name="badchoice", extra="choices={'q': ()}"),
        "(ConfigError: solver 'badchoice': info.choices names no option 'q')",
    ),
    "badoptions": (
        BAD_INFO.format(name="badoptions", extra="").replace('"bad", Options', '"bad", dict'),
        "(ConfigError: solver 'badoptions': info.options must be a dataclass of checked fields)",
    ),
    "unchecked": (UNCHECKED, "(ConfigError: solver 'unchecked': option n is not a checked field)"),
}


@pytest.fixture
def broken_backends(tmp_path, monkeypatch):
    """A third-party distribution whose entry points name backends that break the contract."""
    pkg = "nmpcbench_contract_cases"
    info = tmp_path / f"{pkg}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {pkg}\nVersion: 0.1\n")
    lines = []
    (tmp_path / f"{pkg}_cases.py").write_text(CASES)
    for name, (text, _) in BROKEN.items():
        if text == "cases":
            target = f"{pkg}_cases:{CLASSES[name]}"
        else:
            (tmp_path / f"{pkg}_{name}.py").write_text(text)
            target = f"{pkg}_{name}:INFO"
        lines.append(f"{name} = {target}")
    (info / "entry_points.txt").write_text("[nmpcbench.solvers]\n" + "\n".join(lines) + "\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return pkg


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_a_backend_breaking_the_contract_is_refused_in_one_line_when_loaded(name, broken_backends):
    with pytest.raises(ConfigError) as e:
        solver_class(name)
    line = str(e.value)
    assert line.startswith(f"solver {name!r}: ") and "\n" not in line
    assert BROKEN[name][1] in line, line


def test_a_run_asking_for_one_is_one_line_and_the_list_shows_every_other(broken_backends, tmp_path):
    out = tmp_path / "o"
    res = cli(["run", "eight", "--solver", "nosolve", "--set", "duration=0.2", "--out", out])
    assert_one_line_error(res, "solver 'nosolve'", "does not define solve")
    assert not out.exists()
    res = cli(["list"])
    assert res.code == 0 and res.err == "", res.err
    listed, unavailable = res.out.split("unavailable here:\n")
    assert "  rcprop" in listed and "  toy_lbfgs" in listed
    refused = {line.split()[0] for line in unavailable.splitlines()}
    assert set(BROKEN) <= refused


def test_register_refuses_an_incomplete_backend():
    class Plain:
        name = "plain"

    class NoSolve(Solver):
        info = SolverInfo("nosolve", "no solve", NoOptions)

    with pytest.raises(ConfigError, match=r"\.Plain is not a subclass of solvers\.base\.Solver$"):
        register(Plain)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"\.NoSolve does not define solve"):
        register(NoSolve)
    assert "plain" not in available_solvers() and "nosolve" not in available_solvers()


def test_a_compiled_backend_must_declare_its_trace_and_its_kernel():
    class Bare(CompiledLoop):
        pass

    # solve is CompiledLoop's own; what each compiled backend adds is declared, not described
    assert Bare.__abstractmethods__ == {"info", "TRACE_FIELDS", "kernel_setup"}


# -- no probing -----------------------------------------------------------------------------------
#: Every getattr/hasattr call of the packages, as (function, object, attribute): none is of a
#: solver (a solver's members are declared in solvers/base.py and read as attributes).
NOT_A_SOLVER = {
    ("getattr", "args", "name"): "an argparse namespace (cli: --rounds, --block checks)",
    ("getattr", "args", "'print_markdown'"): "an argparse namespace (report)",
    ("getattr", "args", "'jobs'"): "an argparse namespace (report)",
    ("getattr", "args", "'precision_from'"): "an argparse namespace (report)",
    ("hasattr", "os", "'sched_setaffinity'"): "the platform (timing: CPU pinning)",
    ("hasattr", "signal", "'pthread_sigmask'"): "the platform (workers)",
    ("hasattr", "plots", "figure.drawer"): "a report module (draw)",
    ("getattr", "module", "figure.drawer"): "a report module (draw)",
    ("getattr", "lib", "symbol"): "a ctypes library (codegen)",
    ("getattr", "self", "f.name"): "a Scenario's dataclass fields (scenario)",
}
PROBES = ("getattr", "hasattr", "getattr_static", "attrgetter")


def _probes() -> dict[tuple[str, str, str], list[str]]:
    found: dict[tuple[str, str, str], list[str]] = {}
    for top in ("benchmarks", "solvers", "scenarios"):
        for path in sorted((ROOT / top).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not isinstance(node, ast.Call):
                    continue
                f = node.func
                name = f.attr if isinstance(f, ast.Attribute) else ""
                name = f.id if isinstance(f, ast.Name) else name
                if name in PROBES:
                    args = [ast.unparse(a) for a in node.args[:2]] + ["", ""]
                    where = f"{path.relative_to(ROOT)}:{node.lineno}"
                    found.setdefault((name, args[0], args[1]), []).append(where)
    return found


def test_no_module_probes_a_solver_with_getattr_or_hasattr():
    found = _probes()
    assert ("getattr", "lib", "symbol") in found  # the scan sees the calls there are
    unknown = {k: v for k, v in found.items() if k not in NOT_A_SOLVER}
    assert not unknown, f"getattr/hasattr calls that may probe a solver: {unknown}"
