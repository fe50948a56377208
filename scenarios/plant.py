"""The simulated plant's mismatch with the controller's model: its keys' syntax, checks and draws.

A scenario's plant is the controller's own model unless its plant keys (the
:class:`~scenarios.scenario.Scenario` fields declared ``plant=True``) say otherwise;
docs/robustness.md says what each models:

- ``[plant]``: the plant's physical parameters apart from the controller's (``[model]``'s), each a
  number or a distribution (:func:`check_draw`), over the model's declared ``parameters``;
- ``actuator_gain``: the plant applies ``gain * u``; per input a number or a distribution;
- ``delay``: the input computed at step k reaches the plant at step ``k + delay``;
- ``plant_integrator``, ``plant_substeps``: how the plant integrates the continuous model over a
  sample (``plant_substeps`` steps of ``T / plant_substeps``);
- ``disturbance``: per step, a uniform draw in ``[-b, b]`` added to each state after the plant's
  step;
- ``noise_std``, ``noise_bias``: Gaussian noise and a constant bias on the measured state.

Every random number comes from the scenario's ``seed`` alone, never from the solver or the
trajectory: every solver of a scenario meets the same plant and the same sequences, and a run
repeats. Each quantity draws from its own stream (``numpy.random.default_rng([seed, stream,
index])``), so that switching one effect on leaves the others' draws as they were; the measurement
noise keeps the stream ``default_rng(seed)``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.checks import check_value, show
from solvers.errors import ConfigError
from solvers.problem.library import model_class
from solvers.problem.model import Model, ModelInfo

if TYPE_CHECKING:
    from scenarios.scenario import Scenario

#: The kinds of a distribution table: a fixed value, a uniform draw, a normal draw.
DRAW_KINDS = ("value", "uniform", "normal")
#: What a plant key's value must be, said in its messages.
DRAW_SYNTAX = (
    "a number or a table of one of value = X, uniform = [LO, HI], normal = [MEAN, STD] "
    "(and relative = true: factors of the nominal value)"
)
#: Plant integrators: ``controller`` integrates as the controller's model does (``integrator``).
PLANT_INTEGRATORS = ("controller", "euler", "rk4")

#: The streams of the seed (:func:`_rng`), one per drawn quantity.
_DISTURBANCE, _PARAMETER, _GAIN = 1, 2, 3


def _rng(seed: int, stream: int, index: int = 0) -> np.random.Generator:
    return np.random.default_rng([seed, stream, index])


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_draw(key: str, value: Any) -> float | dict[str, Any]:
    """A plant key's value: a finite number, or a distribution table holding one of ``value = X``,
    ``uniform = [LO, HI]`` (``LO <= HI``), ``normal = [MEAN, STD]`` (``STD >= 0``) and optionally
    ``relative = true`` (the numbers are factors of the nominal value). Returns the number as a
    float, or the table with float entries (``relative`` kept only when true).

    Raises:
        ConfigError: ``KEY must be ..., got VALUE``.
    """
    got = f", got {show(value)}"
    if _number(value):
        return float(value)
    if not isinstance(value, dict):
        raise ConfigError(f"{key} must be {DRAW_SYNTAX}{got}")
    kinds = [k for k in DRAW_KINDS if k in value]
    if len(kinds) != 1 or set(value) - {*DRAW_KINDS, "relative"}:
        raise ConfigError(f"{key} must be {DRAW_SYNTAX}{got}")
    kind = kinds[0]
    relative = value.get("relative", False)
    if not isinstance(relative, bool):
        raise ConfigError(f"{key}.relative must be true or false{got}")
    v = value[kind]
    if kind == "value":
        if not _number(v):
            raise ConfigError(f"{key}.value must be a finite number{got}")
        out: dict[str, Any] = {kind: float(v)}
    else:
        if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
            what = "[LO, HI]" if kind == "uniform" else "[MEAN, STD]"
            raise ConfigError(f"{key}.{kind} must be two finite numbers {what}{got}")
        a, b = float(v[0]), float(v[1])
        if kind == "uniform" and not a <= b:
            raise ConfigError(f"{key}.uniform must be [LO, HI] with LO <= HI{got}")
        if kind == "normal" and not b >= 0:
            raise ConfigError(f"{key}.normal must be [MEAN, STD] with STD >= 0{got}")
        out = {kind: [a, b]}
    if relative:
        out["relative"] = True
    return out


def draw(spec: float | dict[str, Any], nominal: float, rng: np.random.Generator) -> float:
    """One value of ``spec`` (:func:`check_draw`'s form), relative ones times ``nominal``."""
    if isinstance(spec, float):
        return spec
    scale = nominal if spec.get("relative") else 1.0
    if "value" in spec:
        x = spec["value"]
    elif "uniform" in spec:
        x = rng.uniform(*spec["uniform"])
    else:
        x = rng.normal(*spec["normal"])
    return float(scale * x)


def _ends(spec: float | dict[str, Any], nominal: float) -> list[float]:
    """The values a draw can take at its ends (a normal draw: none known before it is drawn)."""
    if isinstance(spec, float):
        return [spec]
    scale = nominal if spec.get("relative") else 1.0
    if "value" in spec:
        return [scale * spec["value"]]
    return [scale * x for x in spec["uniform"]] if "uniform" in spec else []


# -- the keys' checks ------------------------------------------------------------------------------
def check_plant_table(value: Any, info: ModelInfo, parameters: Any) -> dict[str, Any]:
    """A ``[plant]`` table: each key one of the model's parameters, each value :func:`check_draw`'s,
    every value a uniform draw or a fixed one can take valid for the parameter (relative ones
    against the controller's ``parameters``).

    Raises:
        ConfigError: naming the key and, for an unknown one, the model's parameters.
    """
    if not isinstance(value, dict):
        got = show(value)
        raise ConfigError(f"plant must be a table [plant] of the model's parameters, got {got}")
    fields = {f.name: f for f in info.parameter_fields}
    nominal = dataclasses.asdict(parameters)
    out: dict[str, Any] = {}
    for key, v in value.items():
        if key not in fields:
            valid = f"valid: {', '.join(fields)}" if fields else "it has no parameters"
            raise ConfigError(f"unknown parameter plant.{key} of model {info.name!r} ({valid})")
        out[key] = check_draw(f"plant.{key}", v)
        for x in _ends(out[key], nominal[key]):
            check_value(f"plant.{key}", x, fields[key])
    return out


def check_gain(value: Any, f: dataclasses.Field, sizes: dict[str, int]) -> Any:
    """``actuator_gain``: a list of ``nu`` numbers (checked as any vector key), a list of ``nu``
    entries each a number or a distribution table, or one distribution table (each input draws
    from it on its own)."""
    if isinstance(value, dict):
        return check_draw("actuator_gain", value)
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        if len(value) != sizes["nu"]:
            raise ConfigError(
                f"actuator_gain must be a list of {sizes['nu']} numbers or distribution tables, "
                f"or one distribution table, got {show(value)}"
            )
        return tuple(check_draw(f"actuator_gain[{i}]", v) for i, v in enumerate(value))
    return check_value("actuator_gain", value, f, sizes)


# -- the draws -------------------------------------------------------------------------------------
def plant_parameters(sc: Scenario) -> Any:
    """The plant's physical parameters: the controller's, with ``[plant]``'s values drawn (each
    parameter from its own stream of the seed).

    Raises:
        ConfigError: a normal draw outside the parameter's range, naming the seed.
    """
    ctrl = sc.spec.parameters
    nominal = dataclasses.asdict(ctrl)
    fields = {f.name: (i, f) for i, f in enumerate(sc.model.parameter_fields)}
    drawn = {}
    for key, spec in sc.plant.items():
        i, f = fields[key]
        x = draw(spec, nominal[key], _rng(sc.seed, _PARAMETER, i))
        try:
            drawn[key] = check_value(f"plant.{key}", x, f)
        except ConfigError as e:
            raise ConfigError(f"{e} (drawn from {show(spec)} with seed {sc.seed})") from None
    return dataclasses.replace(ctrl, **drawn)


def plant_model(sc: Scenario) -> Model:
    """The plant's own model instance: the scenario's model with :func:`plant_parameters` and the
    controller's limits (the plant never reads them; the violations are measured on them)."""
    return model_class(sc.spec.model)(plant_parameters(sc), sc.spec.limits)


def gains(sc: Scenario) -> np.ndarray:
    """The actuator gains, one per input (each drawn input from its own stream of the seed)."""
    nu = sc.model.nu
    g = sc.actuator_gain
    specs = [g] * nu if isinstance(g, dict) else list(g)
    return np.array([draw(s, 1.0, _rng(sc.seed, _GAIN, i)) for i, s in enumerate(specs)])


def measurement_offsets(sc: Scenario, n: int) -> np.ndarray:
    """What the controller's measurement adds to the true state at each of ``n`` steps,
    ``(n, nx)``: Gaussian noise of ``noise_std`` (the stream ``default_rng(seed)``) plus
    ``noise_bias``."""
    offsets = np.random.default_rng(sc.seed).standard_normal((n, sc.model.nx)) * np.asarray(
        sc.noise_std
    )
    return offsets + np.asarray(sc.noise_bias) if any(sc.noise_bias) else offsets


def disturbances(sc: Scenario, n: int) -> np.ndarray | None:
    """What is added to the plant's state after each of ``n`` steps, ``(n, nx)``: uniform in
    ``[-disturbance, disturbance]``; None without a disturbance."""
    if not any(sc.disturbance):
        return None
    b = np.asarray(sc.disturbance)
    return _rng(sc.seed, _DISTURBANCE).uniform(-1.0, 1.0, (n, sc.model.nx)) * b


def integrator(sc: Scenario) -> str:
    """The plant's integrator: ``plant_integrator``, or the controller's where it says so."""
    return sc.spec.integrator if sc.plant_integrator == "controller" else sc.plant_integrator


def drawn(sc: Scenario) -> dict[str, Any]:
    """The drawn values a run records (run.json): the ``[plant]`` parameters (under
    ``parameters``) and the actuator gains where a distribution gives them; empty otherwise."""
    out: dict[str, Any] = {}
    if sc.plant:
        p = dataclasses.asdict(plant_parameters(sc))
        out["parameters"] = {k: p[k] for k in sc.plant}
    g = sc.actuator_gain
    if isinstance(g, dict) or any(isinstance(s, dict) for s in g):
        out["actuator_gain"] = gains(sc).tolist()
    return out


#: The plant keys whose default means "as the controller": nominal when their effect is the
#: controller's (the other plant keys are nominal at their defaults).
NOMINAL = {
    "plant": lambda sc: plant_parameters(sc) == sc.spec.parameters,
    "actuator_gain": lambda sc: bool(np.all(gains(sc) == 1.0)),
    "plant_integrator": lambda sc: integrator(sc) == sc.spec.integrator,
}
