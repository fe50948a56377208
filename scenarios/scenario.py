"""A scenario: one closed-loop tracking run, read from a TOML file and checked before anything runs.

A scenario file is flat: the keys of the optimal-control problem (the fields of
:class:`~solvers.problem.spec.ProblemSpec` and its :class:`~solvers.problem.spec.Limits`: ``T``, ``Np``, ``Nc``,
``Q``, ``Q0``, ``R``, ``constraints``, ``mu``, ``vmax`` .. ``anmax``, ``blocking``,
``terminal_penalty``), the scenario's own keys (the fields of :class:`Scenario`), and two tables:
``[solvers.NAME]`` holds options for one solver and ``[weights.NAME]`` gives one solver its own
``Q``/``Q0``/``R`` (only the paper's per-method-weights scenario uses it: there solvers get
different problems, and the report says so). Every default and every check is declared once, on its
field (:mod:`solvers.checks`); unknown keys, wrong types and out-of-range values raise
:class:`~solvers.errors.ConfigError` naming the file and the key. See ``scenarios/eight.toml`` for a
commented example.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.references import REFERENCES, from_csv, is_file_reference
from solvers.checks import check_value, checked
from solvers.errors import ConfigError
from solvers.problem.model import NU, NX
from solvers.problem.spec import Limits, ProblemSpec
from solvers.registry import resolve_options, solver_class

SCENARIO_DIR = Path(__file__).resolve().parent

_WEIGHT_KEYS = ("Q", "Q0", "R")


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs.

    Attributes: ``spec`` the problem every solver gets (unless ``weights`` gives one its own),
    ``reference`` (a name of :data:`~scenarios.references.REFERENCES` or a CSV file), ``period``
    (s), ``duration`` (s; 0: one period), ``q0`` initial state, ``suboptimality`` (solve each step
    again with the tight reference; off for long sweeps), and what makes the plant differ from
    the controller's model: ``noise_std`` (Gaussian noise on the state the controller measures,
    drawn from ``seed``, the same for every solver) and ``actuator_gain`` (the plant applies this
    times the commanded input). ``replay``: empty for a closed loop; a solver's name to solve, instead,
    the recorded (state, reference window) sequence of that solver's closed loop on the same scenario
    (:mod:`benchmarks.harness.replay`): every solver then solves the same problems.
    """

    name: str
    spec: ProblemSpec = field(default_factory=ProblemSpec)
    title: str = checked("")
    description: str = checked("")
    paper_table: int = checked(0, ge=0, le=4, note="0: not a paper table")
    reference: str = "eight"  # checked by _check_reference
    period: float = checked(24.0, gt=0)
    duration: float = checked(0.0, ge=0, note="0: one period")
    q0: tuple[float, ...] = checked((-0.35, -0.2, 0.0, 0.0, 0.0, 0.0), size=NX)
    suboptimality: bool = checked(True)
    noise_std: tuple[float, ...] = checked((0.0,) * NX, size=NX, ge=0, plant=True)
    actuator_gain: tuple[float, ...] = checked((1.0,) * NU, size=NU, plant=True)
    seed: int = checked(0, ge=0)  # of the noise: the same sequence for every solver
    replay: str = checked("")  # "": closed loop; a solver's name: replay its closed loop's states
    solvers: dict[str, dict[str, Any]] = field(default_factory=dict)
    weights: dict[str, dict[str, tuple[float, ...]]] = field(default_factory=dict)

    # -- derived -------------------------------------------------------------------------------
    @property
    def run_duration(self) -> float:
        return self.duration if self.duration > 0 else self.period

    @property
    def n_steps(self) -> int:
        """Closed-loop steps: the controller acts at ``t = 0, T, .., duration - T``."""
        steps = self.run_duration / self.spec.T
        if not math.isfinite(steps):
            raise ConfigError(f"{self.name}: duration / T = {steps} steps")
        return max(1, round(steps))

    @property
    def plant_off_nominal(self) -> bool:
        """Whether the simulated plant differs from the controller's model (a plant field differs
        from its default)."""
        return any(
            f.metadata.get("plant") and getattr(self, f.name) != f.default
            for f in dataclasses.fields(self)
        )

    def problem(self, solver: str | None = None) -> ProblemSpec:
        """The problem ``solver`` gets: the scenario's, with its own weights if ``[weights.solver]``."""
        return dataclasses.replace(self.spec, **self.weights.get(solver or "", {}))

    def solver_options(self, solver: str) -> dict[str, Any]:
        """The options given for ``solver`` (its defaults fill the rest)."""
        return dict(self.solvers.get(solver, {}))

    def reference_trajectory(self, n: int) -> np.ndarray:
        """The reference at ``t = 0, T, .., (n-1) T``, shape ``(n, 6)``."""
        t = np.arange(n) * self.spec.T
        if is_file_reference(self.reference):
            return from_csv(self.reference, t)
        return REFERENCES[self.reference](t, self.period)

    def as_dict(self) -> dict[str, Any]:
        """Every parameter as one flat, JSON-ready dict (for run.json and the report)."""
        d = self.to_data()
        d = {"name": self.name, **d}
        d["duration"] = self.run_duration
        d["n_steps"] = self.n_steps
        d["plant_off_nominal"] = self.plant_off_nominal
        return d

    def to_data(self) -> dict[str, Any]:
        """The scenario as a file would hold it: flat keys, a deep copy."""
        d = {f.name: getattr(self, f.name) for f in _own_fields()}
        d["reference"] = self.reference
        d.update(_problem_data(self.spec))
        d["solvers"] = {s: dict(o) for s, o in self.solvers.items()}
        d["weights"] = {s: dict(w) for s, w in self.weights.items()}
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, name: str, data: dict[str, Any], where: str) -> Scenario:
        """Check every key and value of ``data`` and build the scenario.

        Raises:
            ConfigError: naming ``where`` and the offending key.
        """
        own = {f.name: f for f in _own_fields()}
        problem = {f.name: f for f in _problem_fields()}
        valid = [*own, *problem, "solvers", "weights"]
        kw: dict[str, Any] = {}
        spec_kw: dict[str, Any] = {}
        try:
            for key, value in data.items():
                if key in own:
                    kw[key] = check_value(key, value, own[key])
                elif key in problem:
                    spec_kw[key] = check_value(key, value, problem[key])
                elif key == "reference":
                    kw[key] = _check_reference(where, value)
                elif key == "solvers":
                    kw[key] = _check_solvers(value)
                elif key == "weights":
                    kw[key] = _check_weights(value, problem)
                else:
                    raise ConfigError(f"unknown key {key!r}; valid: {', '.join(valid)}")
            limits = {k: spec_kw.pop(k) for k in list(spec_kw) if k in _LIMIT_KEYS}
            spec = ProblemSpec(**spec_kw, limits=Limits(**limits))
            if spec.Nc > spec.Np:
                raise ConfigError(f"Nc must be in 1..Np (Np = {spec.Np}), got {spec.Nc}")
            sc = cls(name=name, spec=spec, **kw)
            if sc.replay:
                solver_class(sc.replay)  # an unknown solver: one line naming the known ones
            if not sc.period >= spec.T:
                raise ConfigError(
                    f"period must be >= T (at least one sample a period), got {sc.period:g} with "
                    f"T = {spec.T:g}"
                )
            for solver, opts in sc.solvers.items():
                resolve_options(solver, opts)
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        return sc

    def with_overrides(self, overrides: dict[str, Any], where: str) -> Scenario:
        """A copy with ``overrides`` applied: ``KEY`` for a field, ``SOLVER.OPTION`` for an option."""
        data = self.to_data()
        for key, value in overrides.items():
            if "." in key:
                solver, opt = key.split(".", 1)
                data.setdefault("solvers", {}).setdefault(solver, {})[opt] = value
            else:
                data[key] = value
        return Scenario.from_dict(self.name, data, where)


def _own_fields() -> list[dataclasses.Field]:
    """The scenario's own checked keys (not the problem's, not the two tables, not its name)."""
    return [f for f in dataclasses.fields(Scenario) if "check" in f.metadata]


_LIMIT_KEYS = tuple(f.name for f in dataclasses.fields(Limits))


def _problem_fields() -> list[dataclasses.Field]:
    """The problem's keys as a scenario file writes them: ProblemSpec's, its limits flattened."""
    spec = [f for f in dataclasses.fields(ProblemSpec) if f.name != "limits"]
    return spec + list(dataclasses.fields(Limits))


def _problem_data(spec: ProblemSpec) -> dict[str, Any]:
    d = dataclasses.asdict(spec)
    return {**{k: v for k, v in d.items() if k != "limits"}, **d["limits"]}


def _check_reference(where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"reference must be a string, got {value!r}")
    if is_file_reference(value):
        path = str(Path(value).resolve())  # a file's own relative path was resolved by load()
        from_csv(path, np.zeros(1))  # exists, has the columns, parses: raises otherwise
        return path
    if value not in REFERENCES:
        raise ConfigError(
            f"reference must be {' | '.join(REFERENCES)} | a .csv file, got {value!r}"
        )
    return value


def _check_solvers(value: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise ConfigError(f"solvers must be a table of tables [solvers.NAME], got {value!r}")
    for solver in value:
        try:
            solver_class(solver)
        except ConfigError as e:
            raise ConfigError(f"solvers.{solver}: {e}") from None
    return {s: dict(o) for s, o in value.items()}


def _check_weights(value: Any, problem: dict[str, dataclasses.Field]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"weights must be a table of tables [weights.NAME], got {value!r}")
    out = {}
    for solver, w in value.items():
        try:
            solver_class(solver)
        except ConfigError as e:
            raise ConfigError(f"weights.{solver}: {e}") from None
        if not isinstance(w, dict) or set(w) - set(_WEIGHT_KEYS):
            raise ConfigError(f"weights.{solver} may hold only Q, Q0, R")
        out[solver] = {k: check_value(f"weights.{solver}.{k}", v, problem[k]) for k, v in w.items()}
    return out


# -- files -------------------------------------------------------------------------------------
def scenario_names() -> list[str]:
    """The scenarios shipped in ``scenarios/``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str) -> Scenario:
    """A shipped scenario by name, or a user's TOML file by path.

    Raises:
        ConfigError: unknown name, missing file, malformed TOML or bad content.
    """
    # a built-in name wins over a file or folder of that name in the working directory: only an
    # argument with a slash or ending in .toml is a path
    if "/" in name_or_path or name_or_path.endswith(".toml"):
        path = Path(name_or_path)
        if not path.exists():
            raise ConfigError(f"scenario file {name_or_path} does not exist")
        if not path.is_file():
            raise ConfigError(f"scenario file {name_or_path} is not a file")
        name = path.stem
    else:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ConfigError(
                f"unknown scenario {name_or_path!r}; known: {', '.join(scenario_names())} "
                "(or give a path: one with a slash or ending in .toml)"
            )
        name = name_or_path
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: malformed TOML: {e}") from None
    except RecursionError:
        raise ConfigError(f"{path}: malformed TOML: nested too deeply") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read: {e}") from None
    ref = data.get("reference")
    if isinstance(ref, str) and is_file_reference(ref) and not Path(ref).is_absolute():
        data["reference"] = str(path.parent / ref)  # relative to the scenario file
    return Scenario.from_dict(name, data, str(path))
