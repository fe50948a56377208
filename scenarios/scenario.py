"""A scenario: one closed-loop tracking run, read from a TOML file and checked before anything runs.

Every key of a scenario file is a field of :class:`Scenario` (see ``scenarios/eight.toml`` for a
commented example), plus two tables: ``[solvers.NAME]`` holds options for one solver and
``[weights.NAME]`` gives one solver its own ``Q``/``Q0``/``R`` (only the paper's per-method-weights
scenario uses it: there solvers get different problems, and the report says so). Unknown keys,
wrong types and out-of-range values raise :class:`~solvers.errors.ConfigError` naming the file and
the key.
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
from solvers.registry import resolve_options, solver_class
from solvers.errors import ConfigError
from solvers.spec import Limits, ProblemSpec

SCENARIO_DIR = Path(__file__).resolve().parent

_CHOICES = {
    "constraints": ("none", "penalty", "hard"),
    "blocking": ("hold", "zero"),
}
_VECTORS = {"q0": 6, "Q": 6, "Q0": 6, "R": 3, "noise_std": 6, "actuator_gain": 3}
_WEIGHT_KEYS = ("Q", "Q0", "R")


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs, with the SPEC's defaults.

    Attributes are the scenario file's keys: ``T`` sampling time (s), ``duration`` (s; default one
    ``period``), ``q0`` initial state, ``Np``/``Nc`` horizons, diagonal weights, ``constraints``
    (none | penalty | hard), penalty weight ``mu``, limits, move ``blocking``, ``terminal_penalty``,
    ``suboptimality`` (solve each step again with a tight IPOPT reference; off for long sweeps), and
    what makes the plant differ from the controller's model: ``noise_std`` (Gaussian noise on the
    state the controller measures, drawn from ``seed``, the same for every solver) and
    ``actuator_gain`` (the plant applies this times the commanded input).
    """

    name: str
    title: str = ""
    description: str = ""
    paper_table: int = 0  # 0: not a paper table
    reference: str = "eight"
    period: float = 24.0
    duration: float = 0.0  # 0: one period
    T: float = 0.05
    q0: tuple[float, ...] = (-0.35, -0.2, 0.0, 0.0, 0.0, 0.0)
    Np: int = 6
    Nc: int = 3
    Q: tuple[float, ...] = (75.0, 75.0, 75.0, 5.0, 5.0, 5.0)
    Q0: tuple[float, ...] = (75.0, 75.0, 75.0, 5.0, 5.0, 5.0)
    R: tuple[float, ...] = (0.01, 0.01, 0.01)
    constraints: str = "none"
    mu: float = 100.0
    vmax: float = 2.0
    wmax: float = 3.0
    atmax: float = 1.0
    anmax: float = 2.0
    blocking: str = "hold"
    terminal_penalty: bool = False
    suboptimality: bool = True
    noise_std: tuple[float, ...] = (0.0,) * 6  # std of Gaussian noise on the measured state
    actuator_gain: tuple[float, ...] = (1.0, 1.0, 1.0)  # the plant applies gain * commanded input
    seed: int = 0  # of the noise: the same sequence for every solver
    solvers: dict[str, dict[str, Any]] = field(default_factory=dict)
    weights: dict[str, dict[str, tuple[float, ...]]] = field(default_factory=dict)

    # -- derived -------------------------------------------------------------------------------
    @property
    def run_duration(self) -> float:
        return self.duration if self.duration > 0 else self.period

    @property
    def n_steps(self) -> int:
        """Closed-loop steps: the controller acts at ``t = 0, T, .., duration - T``."""
        return max(1, round(self.run_duration / self.T))

    @property
    def limits(self) -> Limits:
        return Limits(self.vmax, self.wmax, self.atmax, self.anmax)

    def problem(self, solver: str | None = None) -> ProblemSpec:
        """The problem ``solver`` gets: the scenario's, with its own weights if ``[weights.solver]``."""
        w = self.weights.get(solver or "", {})
        return ProblemSpec(
            T=self.T,
            Np=self.Np,
            Nc=self.Nc,
            Q=tuple(w.get("Q", self.Q)),
            Q0=tuple(w.get("Q0", self.Q0)),
            R=tuple(w.get("R", self.R)),
            constraints=self.constraints,  # type: ignore[arg-type]
            mu=self.mu,
            limits=self.limits,
            blocking=self.blocking,  # type: ignore[arg-type]
            terminal_penalty=self.terminal_penalty,
        )

    def solver_options(self, solver: str) -> dict[str, Any]:
        """The options given for ``solver`` (its defaults fill the rest)."""
        return dict(self.solvers.get(solver, {}))

    def reference_trajectory(self, n: int) -> np.ndarray:
        """The reference at ``t = 0, T, .., (n-1) T``, shape ``(n, 6)``."""
        t = np.arange(n) * self.T
        if is_file_reference(self.reference):
            return from_csv(self.reference, t)
        return REFERENCES[self.reference](t, self.period)

    def as_dict(self) -> dict[str, Any]:
        """Every parameter, JSON-ready (for run.json and the report)."""
        d = dataclasses.asdict(self)
        d["duration"] = self.run_duration
        d["n_steps"] = self.n_steps
        return d

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, name: str, data: dict[str, Any], where: str) -> Scenario:
        """Check every key and value of ``data`` and build the scenario.

        Raises:
            ConfigError: naming ``where`` and the offending key.
        """
        fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "name"}
        kw: dict[str, Any] = {}
        for key, value in data.items():
            if key not in fields:
                raise ConfigError(f"{where}: unknown key {key!r}; valid: {', '.join(fields)}")
            kw[key] = _check_field(where, key, value, fields[key].default)
        sc = cls(name=name, **kw)
        sc._check_ranges(where)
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

    def to_data(self) -> dict[str, Any]:
        """The scenario as a file would hold it (a deep copy)."""
        d = dataclasses.asdict(self)
        d.pop("name")
        return d

    def _check_ranges(self, where: str) -> None:
        def bad(msg: str) -> ConfigError:
            return ConfigError(f"{where}: {msg}")

        for key in ("T", "period"):
            if not getattr(self, key) > 0:
                raise bad(f"{key} must be > 0, got {getattr(self, key)}")
        if self.duration < 0:
            raise bad(f"duration must be >= 0 (0: one period), got {self.duration}")
        if self.Np < 1:
            raise bad(f"Np must be >= 1, got {self.Np}")
        if not 1 <= self.Nc <= self.Np:
            raise bad(f"Nc must be in 1..Np (Np = {self.Np}), got {self.Nc}")
        for key in ("Q", "Q0", "R"):
            if any(v < 0 for v in getattr(self, key)):
                raise bad(f"{key} must be non-negative, got {list(getattr(self, key))}")
        for solver, w in self.weights.items():
            for key, v in w.items():
                if any(x < 0 for x in v):
                    raise bad(f"weights.{solver}.{key} must be non-negative, got {list(v)}")
        if any(v < 0 for v in self.noise_std):
            raise bad(f"noise_std must be non-negative, got {list(self.noise_std)}")
        if self.mu < 0:
            raise bad(f"mu must be >= 0, got {self.mu}")
        for key in ("vmax", "wmax", "atmax", "anmax"):
            if not getattr(self, key) > 0:
                raise bad(f"{key} must be > 0, got {getattr(self, key)}")
        if not all(math.isfinite(v) for v in self.q0):
            raise bad(f"q0 must be finite, got {list(self.q0)}")
        for solver, opts in self.solvers.items():
            try:
                resolve_options(solver, opts)
            except ConfigError as e:
                raise bad(str(e)) from None


def _check_field(where: str, key: str, value: Any, default: Any) -> Any:
    def bad(expected: str) -> ConfigError:
        return ConfigError(f"{where}: {key} must be {expected}, got {value!r}")

    if key in _VECTORS:
        return _vector(where, key, value, _VECTORS[key])
    if key == "solvers":
        if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
            raise bad("a table of tables [solvers.NAME]")
        for solver in value:
            try:
                solver_class(solver)
            except ConfigError as e:
                raise ConfigError(f"{where}: solvers.{solver}: {e}") from None
        return {s: dict(o) for s, o in value.items()}
    if key == "weights":
        if not isinstance(value, dict):
            raise bad("a table of tables [weights.NAME]")
        out = {}
        for solver, w in value.items():
            try:
                solver_class(solver)
            except ConfigError as e:
                raise ConfigError(f"{where}: weights.{solver}: {e}") from None
            if not isinstance(w, dict) or set(w) - set(_WEIGHT_KEYS):
                raise ConfigError(f"{where}: weights.{solver} may hold only Q, Q0, R")
            out[solver] = {
                k: _vector(where, f"weights.{solver}.{k}", v, _VECTORS[k]) for k, v in w.items()
            }
        return out
    if key == "reference":
        if not isinstance(value, str):
            raise bad("a string")
        if is_file_reference(value):
            path = str(Path(value).resolve())  # a file's own relative path was resolved by load()
            try:
                from_csv(path, np.zeros(1))  # exists, has the columns, parses: raises otherwise
            except ConfigError as e:
                raise ConfigError(f"{where}: {e}") from None
            return path
        if value not in REFERENCES:
            raise bad(" | ".join(REFERENCES) + " | a .csv file")
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(default, int):
        if not (isinstance(value, int) and not isinstance(value, bool)):
            raise bad("an integer")
        return value
    if isinstance(default, float):
        if not _is_num(value) or not math.isfinite(value):
            raise bad("a finite number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
        if key in _CHOICES and value not in _CHOICES[key]:
            raise bad(" | ".join(_CHOICES[key]))
        return value
    return value  # pragma: no cover


def _vector(where: str, key: str, value: Any, n: int) -> tuple[float, ...]:
    if not (
        isinstance(value, (list, tuple)) and len(value) == n and all(_is_num(v) for v in value)
    ):
        raise ConfigError(f"{where}: {key} must be a list of {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# -- files -------------------------------------------------------------------------------------
def scenario_names() -> list[str]:
    """The scenarios shipped in ``scenarios/``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str) -> Scenario:
    """A shipped scenario by name, or a user's TOML file by path.

    Raises:
        ConfigError: unknown name, missing file, malformed TOML or bad content.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"scenario file {name_or_path} does not exist")
        name = path.stem
    else:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ConfigError(
                f"unknown scenario {name_or_path!r}; known: {', '.join(scenario_names())} "
                "(or give a path to a .toml file)"
            )
        name = name_or_path
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: malformed TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read: {e}") from None
    ref = data.get("reference")
    if isinstance(ref, str) and is_file_reference(ref) and not Path(ref).is_absolute():
        data["reference"] = str(path.parent / ref)  # relative to the scenario file
    return Scenario.from_dict(name, data, str(path))
