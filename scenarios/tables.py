"""The checks of a scenario file's values that are tables or names of other things: its model (a
name or a ``[model]`` table), its reference (a name the model declares or a CSV file), its
``[solvers.NAME]`` and ``[weights.NAME]`` tables. Each raises
:class:`~solvers.errors.ConfigError` naming the key (:mod:`scenarios.scenario` adds the file)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.references import from_csv, is_file_reference
from solvers.checks import check_value
from solvers.errors import ConfigError
from solvers.problem.library import DEFAULT_MODEL, model_class
from solvers.problem.model import ModelInfo
from solvers.registry import solver_class

#: The keys a ``[weights.NAME]`` table may hold: one solver's own weights.
WEIGHT_KEYS = ("Q", "Q0", "R")


def check_model(value: Any) -> tuple[Any, Any]:
    """The model class a scenario's ``model`` names, and its parameters (``[model]`` table:
    ``name`` and the parameters to set; ``model = "NAME"``: the nominal ones)."""
    table = dict(value) if isinstance(value, dict) else {"name": value}
    name = table.pop("name", DEFAULT_MODEL)
    if not isinstance(name, str):
        raise ConfigError(f"model must be a model's name or a [model] table, got {value!r}")
    cls = model_class(name)
    fields = {f.name: f for f in cls.info.parameter_fields}
    kw = {}
    for key, v in table.items():
        if key not in fields:
            valid = ", ".join(["name", *fields]) if fields else "name (it has no parameters)"
            raise ConfigError(f"unknown key model.{key} of model {name!r}; valid: {valid}")
        kw[key] = check_value(f"model.{key}", v, fields[key])
    return cls, cls.info.parameters(**kw)


def check_reference(info: ModelInfo, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"reference must be a string, got {value!r}")
    if is_file_reference(value):
        path = str(Path(value).resolve())  # a file's own relative path was resolved by load()
        from_csv(path, np.zeros(1), info.state_names)  # exists, has the columns: raises otherwise
        return path
    if value not in info.references:
        raise ConfigError(
            f"reference must be {' | '.join(info.references)} | a .csv file, got {value!r}"
        )
    return value


def check_solvers(value: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise ConfigError(f"solvers must be a table of tables [solvers.NAME], got {value!r}")
    for solver in value:
        try:
            solver_class(solver)
        except ConfigError as e:
            raise ConfigError(f"solvers.{solver}: {e}") from None
    return {s: dict(o) for s, o in value.items()}


def check_weights(
    value: Any, problem: dict[str, dataclasses.Field], sizes: dict[str, int]
) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"weights must be a table of tables [weights.NAME], got {value!r}")
    out = {}
    for solver, w in value.items():
        try:
            solver_class(solver)
        except ConfigError as e:
            raise ConfigError(f"weights.{solver}: {e}") from None
        if not isinstance(w, dict) or set(w) - set(WEIGHT_KEYS):
            raise ConfigError(f"weights.{solver} may hold only Q, Q0, R")
        out[solver] = {
            k: check_value(f"weights.{solver}.{k}", v, problem[k], sizes) for k, v in w.items()
        }
    return out
