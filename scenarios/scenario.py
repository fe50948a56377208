"""A scenario: one closed-loop tracking run, read from a TOML file and checked before anything runs.

A scenario file is flat: the model it runs (``model = "NAME"``, default the paper's robot; or a
``[model]`` table holding ``name`` and the model's physical parameters), the keys of the
optimal-control problem (the fields of :class:`~solvers.problem.spec.ProblemSpec` and the model's
limits: ``T``, ``Np``, ``Nc``, ``Q``, ``Q0``, ``R``, ``constraints``, ``mu``, the robot's ``vmax`` ..
``anmax``, ``blocking``, ``terminal_penalty``, ``integrator``), the scenario's own keys (the fields of
:class:`Scenario`; ``[plant]``, the plant's parameters apart from the controller's, is one of them:
:mod:`scenarios.plant`), and two more tables:
``[solvers.NAME]`` holds options for one solver and ``[weights.NAME]`` gives one solver its own
``Q``/``Q0``/``R`` (only the paper's per-method-weights scenario uses it: there solvers get
different problems, and the report says so). Every default and every check is declared once, on its
field (:mod:`solvers.checks`), a model's defaults on its declaration
(:attr:`~solvers.problem.model.ModelInfo.defaults`); unknown keys, wrong types and out-of-range values raise
:class:`~solvers.errors.ConfigError` naming the file and the key. See ``scenarios/eight.toml`` for a
commented example.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scenarios import plant as plant_keys
from scenarios.references import from_csv, is_file_reference
from scenarios.tables import check_model as _check_model
from scenarios.tables import check_reference as _check_reference
from scenarios.tables import check_solvers as _check_solvers
from scenarios.tables import check_weights as _check_weights
from solvers.checks import check_value, checked, default_of
from solvers.errors import ConfigError
from solvers.problem.library import DEFAULT_MODEL
from solvers.problem.model import ModelInfo
from solvers.problem.spec import ProblemSpec
from solvers.registry import resolve_options, solver_class

SCENARIO_DIR = Path(__file__).resolve().parent



@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs.

    Attributes: ``spec`` the problem every solver gets (unless ``weights`` gives one its own),
    ``reference`` (one of the model's references or a CSV file), ``period``
    (s), ``duration`` (s; 0: one period), ``q0`` initial state, ``suboptimality`` (solve each step
    again with the tight reference; off for long sweeps), and what makes the plant differ from
    the controller's model (:mod:`scenarios.plant`, every draw from ``seed``, the same for every
    solver): ``noise_std`` and ``noise_bias`` (Gaussian noise and a bias on the state the
    controller measures), ``actuator_gain`` (the plant applies this times the input), ``plant``
    (the plant's physical parameters), ``delay`` (samples before an input reaches the plant),
    ``plant_integrator`` and ``plant_substeps`` (how the plant integrates a sample) and
    ``disturbance`` (bounds of a uniform draw added to the state each step). ``replay``: empty for
    a closed loop; a solver's name to solve, instead,
    the recorded (state, reference window) sequence of that solver's closed loop on the same scenario
    (:mod:`benchmarks.harness.replay`): every solver then solves the same problems. How tracking is
    judged: ``settle_s``, the seconds from the start that the settled RMS errors leave out (the
    start-up transient); ``lost_track``, a bound on each state's tracking error ``|x - x_ref|`` in
    its unit (0: none), whose passing ends a closed loop as lost (:meth:`track_bounds`).
    """

    name: str
    spec: ProblemSpec = field(default_factory=ProblemSpec)
    title: str = checked("")
    description: str = checked("")
    paper_table: int = checked(0, ge=0, le=4, note="0: not a paper table")
    reference: str = "eight"  # checked by _check_reference; the model's first by default
    period: float = checked(24.0, gt=0)
    duration: float = checked(0.0, ge=0, note="0: one period")
    q0: tuple[float, ...] = checked((-0.35, -0.2, 0.0, 0.0, 0.0, 0.0), size="nx")
    suboptimality: bool = checked(True)
    # the plant keys (scenarios/plant.py, docs/robustness.md): every draw from ``seed``
    noise_std: tuple[float, ...] = checked((0.0,) * 6, size="nx", ge=0, plant=True)
    noise_bias: tuple[float, ...] = checked((0.0,) * 6, size="nx", plant=True)
    actuator_gain: Any = checked((1.0,) * 3, size="nu", plant=True)  # numbers or distributions
    plant: dict[str, Any] = checked(factory=dict, plant=True)  # [plant]: the plant's parameters
    delay: int = checked(0, ge=0, le=1000, plant=True, note="samples")
    plant_integrator: str = checked("controller", choices=plant_keys.PLANT_INTEGRATORS, plant=True)
    plant_substeps: int = checked(1, ge=1, le=1000, plant=True)
    disturbance: tuple[float, ...] = checked((0.0,) * 6, size="nx", ge=0, plant=True)
    seed: int = checked(0, ge=0)  # of every draw: the same for every solver
    replay: str = checked("")  # "": closed loop; a solver's name: replay its closed loop's states
    settle_s: float = checked(0.0, ge=0)  # s: rms_settled_<state> leaves out t < settle_s
    lost_track: tuple[float, ...] = checked((0.0,) * 6, size="nx", ge=0, note="0: no bound")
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
    def model(self) -> ModelInfo:
        """The declaration of the scenario's model."""
        return self.spec.system.info

    @property
    def plant_off_nominal(self) -> bool:
        """Whether the simulated plant differs from the controller's model."""
        return bool(self.off_nominal_keys)

    @property
    def off_nominal_keys(self) -> list[str]:
        """The plant fields that make the simulated plant differ from the controller's model: off
        their default, or for those whose default means "as the controller" (``plant``,
        ``actuator_gain``, ``plant_integrator``: :data:`scenarios.plant.NOMINAL`) with another
        effect than the controller's."""
        sizes = _sizes(self.model)

        def off(f: dataclasses.Field) -> bool:
            if f.name in plant_keys.NOMINAL:
                return not plant_keys.NOMINAL[f.name](self)
            return getattr(self, f.name) != _sized_default(f, sizes)

        return [f.name for f in dataclasses.fields(self) if f.metadata.get("plant") and off(f)]

    def track_bounds(self) -> np.ndarray:
        """The bound ``lost_track`` puts on each state's tracking error, in the state's unit;
        infinity where it sets none (0)."""
        b = np.asarray(self.lost_track, dtype=float)
        return np.where(b > 0, b, np.inf)

    def lost_track_bounds(self) -> dict[str, float]:
        """The states ``lost_track`` bounds, with their bounds (for a run's mark)."""
        return {
            name: float(b)
            for name, b in zip(self.model.state_names, self.lost_track, strict=True)
            if b > 0
        }

    def problem(self, solver: str | None = None) -> ProblemSpec:
        """The problem ``solver`` gets: the scenario's, with its own weights if ``[weights.solver]``,
        and with ``constraints = "native"`` the limits hard if it takes constraints, else as
        penalties (no solver: the hard form)."""
        given = dict(self.weights.get(solver or "", {}))
        if self.spec.constraints == "native":
            hard = solver is None or solver_class(solver).info.hard_constraints
            given["constraints"] = "hard" if hard else "penalty"
        return dataclasses.replace(self.spec, **given)

    def solver_options(self, solver: str) -> dict[str, Any]:
        """The options given for ``solver`` (its defaults fill the rest)."""
        return dict(self.solvers.get(solver, {}))

    def reference_trajectory(self, n: int) -> np.ndarray:
        """The reference at ``t = 0, T, .., (n-1) T``, shape ``(n, nx)``."""
        t = np.arange(n) * self.spec.T
        if is_file_reference(self.reference):
            return from_csv(self.reference, t, self.model.state_names)
        return self.spec.system.reference(self.reference, t, self.period)

    def as_dict(self) -> dict[str, Any]:
        """Every parameter as one flat, JSON-ready dict (for run.json and the report)."""
        d = self.to_data()
        d = {"name": self.name, **d}
        d["duration"] = self.run_duration
        d["n_steps"] = self.n_steps
        d["plant_off_nominal"] = self.plant_off_nominal
        d["plant_off_nominal_keys"] = self.off_nominal_keys
        d["plant_drawn"] = plant_keys.drawn(self)
        return d

    def to_data(self) -> dict[str, Any]:
        """The scenario as a file would hold it: flat keys, a deep copy."""
        d = {f.name: getattr(self, f.name) for f in _own_fields()}
        d["reference"] = self.reference
        d.update(_problem_data(self.spec))
        d["solvers"] = {s: dict(o) for s, o in self.solvers.items()}
        d["weights"] = {s: dict(w) for s, w in self.weights.items()}
        return copy.deepcopy({k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()})

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, name: str, data: dict[str, Any], where: str) -> Scenario:
        """Check every key and value of ``data`` and build the scenario.

        Raises:
            ConfigError: naming ``where`` and the offending key.
        """
        try:
            model, parameters = _check_model(data.get("model", DEFAULT_MODEL))
            info = model.info
            sizes = _sizes(info)
            own = {f.name: f for f in _own_fields()}
            problem = {f.name: f for f in _problem_fields(info)}
            valid = ["model", *own, *problem, "solvers", "weights"]
            data = {**_model_defaults(info), **data}
            kw: dict[str, Any] = {}
            spec_kw: dict[str, Any] = {}
            for key, value in data.items():
                if key == "model":
                    continue
                if key == "plant":
                    kw[key] = plant_keys.check_plant_table(value, info, parameters)
                elif key == "actuator_gain":
                    kw[key] = plant_keys.check_gain(value, own[key], sizes)
                elif key in own:
                    kw[key] = check_value(key, value, own[key], sizes)
                elif key in problem:
                    spec_kw[key] = check_value(key, value, problem[key], sizes)
                elif key == "reference":
                    kw[key] = _check_reference(info, value)
                elif key == "solvers":
                    kw[key] = _check_solvers(value)
                elif key == "weights":
                    kw[key] = _check_weights(value, problem, sizes)
                else:
                    raise ConfigError(f"unknown key {key!r}; valid: {', '.join(valid)}")
            names = {f.name for f in info.limit_fields}
            limits = {k: spec_kw.pop(k) for k in list(spec_kw) if k in names}
            spec = ProblemSpec(
                **spec_kw,
                model=info.name,
                limits=info.limits(**limits),
                parameters=parameters,
            )
            if spec.Nc > spec.Np:
                raise ConfigError(f"Nc must be in 1..Np (Np = {spec.Np}), got {spec.Nc}")
            sc = cls(name=name, spec=spec, **kw)
            if sc.replay:
                solver_class(sc.replay)  # an unknown solver: one line naming the known ones
            _check_start(sc)
            if not sc.period >= spec.T:
                raise ConfigError(
                    f"period must be >= T (at least one sample a period), got {sc.period:g} with "
                    f"T = {spec.T:g}"
                )
            for solver, opts in sc.solvers.items():
                resolve_options(solver, opts)
            plant_keys.plant_parameters(sc)  # a normal draw outside its parameter's range: one line
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        return sc

    def with_overrides(self, overrides: dict[str, Any], where: str) -> Scenario:
        """A copy with ``overrides`` applied: ``KEY`` for a field, ``SOLVER.OPTION`` for an option."""
        data = self.to_data()
        for key, value in overrides.items():
            if key.startswith("model."):  # a parameter of the model
                table = data["model"] if isinstance(data["model"], dict) else {"name": data["model"]}
                data["model"] = {**table, key.split(".", 1)[1]: value}
            elif key.startswith("plant."):  # a parameter of the plant
                data["plant"] = {**data["plant"], key.split(".", 1)[1]: value}
            elif "." in key:
                solver, opt = key.split(".", 1)
                data.setdefault("solvers", {}).setdefault(solver, {})[opt] = value
            else:
                data[key] = value
        return Scenario.from_dict(self.name, data, where)


def _check_start(sc: Scenario) -> None:
    """Refuse a ``lost_track`` bound that the start already passes: the closed loop would end at
    its first step."""
    error = np.abs(np.asarray(sc.q0, dtype=float) - sc.reference_trajectory(1)[0])
    beyond = np.flatnonzero(error > sc.track_bounds())
    if len(beyond):
        i = beyond[0]
        name = sc.model.state_names[i]
        raise ConfigError(
            f"lost_track: q0 is {error[i]:g} from the reference in {name} at t = 0, beyond its "
            f"bound {sc.lost_track[i]:g}"
        )


def _own_fields() -> list[dataclasses.Field]:
    """The scenario's own checked keys (not the problem's, not the two tables, not its name)."""
    return [f for f in dataclasses.fields(Scenario) if "check" in f.metadata]


def _problem_fields(info: ModelInfo) -> list[dataclasses.Field]:
    """The problem's keys as a scenario file writes them: ProblemSpec's, the model's limits
    flattened (the model, its parameters and limits are not keys of their own)."""
    spec = [f for f in dataclasses.fields(ProblemSpec) if "check" in f.metadata]
    return [f for f in spec if f.name != "model"] + list(info.limit_fields)


def _problem_data(spec: ProblemSpec) -> dict[str, Any]:
    own = {f.name for f in dataclasses.fields(ProblemSpec) if "check" in f.metadata} - {"model"}
    d = {k: v for k, v in dataclasses.asdict(spec).items() if k in own}
    d.update(dataclasses.asdict(spec.limits))
    params = dataclasses.asdict(spec.parameters)
    d["model"] = {"name": spec.model, **params} if params else spec.model
    return d


def _sizes(info: ModelInfo) -> dict[str, int]:
    return {"nx": info.nx, "nu": info.nu}


def _sized_default(f: dataclasses.Field, sizes: dict[str, int]) -> Any:
    """A field's default at the model's size: as declared when it fits, else one value repeated
    (a declared default of one value throughout) or zeros."""
    default = default_of(f)
    size = f.metadata["check"].size if "check" in f.metadata else 0
    if not isinstance(size, str) or len(default) == sizes[size]:
        return default
    fill = default[0] if len(set(default)) == 1 else 0.0
    return (fill,) * sizes[size]


def _model_defaults(info: ModelInfo) -> dict[str, Any]:
    """The keys a scenario of this model starts from where it gives none: the model's declared
    defaults, its first reference, and every vector field at the model's size."""
    sizes = _sizes(info)
    out: dict[str, Any] = {}
    for f in [*_own_fields(), *_problem_fields(info)]:
        if isinstance(f.metadata["check"].size, str):
            out[f.name] = list(_sized_default(f, sizes))
    if "eight" not in info.references:
        out["reference"] = info.references[0]
    return {**out, **info.defaults}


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
