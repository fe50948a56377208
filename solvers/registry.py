"""The solver registry: backends found by name through the ``nmpcbench.solvers`` entry points.

nmpcbench's own backends are entry points of its ``pyproject.toml``; a third-party distribution adds
one the same way, without editing nmpcbench::

    [project.entry-points."nmpcbench.solvers"]
    mine = "my_package.my_module:MySolver"

A backend's options are declared in its class (``DEFAULTS``, checked by ``check_options``);
:func:`resolve_options` fills and checks them, :func:`make_solver` builds one.
"""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from solvers.checks import show
from solvers.errors import ConfigError

if TYPE_CHECKING:
    from solvers.problem.ocp import OCP


#: The entry-point group backends register under (``pyproject.toml`` of nmpcbench or of any
#: other installed distribution): ``name = "package.module:Class"``.
ENTRY_POINT_GROUP = "nmpcbench.solvers"

#: Backends registered in this process with :func:`register` (tests, notebooks); they win over
#: entry points of the same name.
SOLVERS: dict[str, type] = {}
_LOADED: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: add a backend to this process's registry under ``cls.name``."""
    SOLVERS[cls.name] = cls
    return cls


def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available_solvers() -> list[str]:
    """Every solver name: the installed entry points (sorted), then those registered in-process."""
    names = sorted(_entry_points())
    return names + [n for n in SOLVERS if n not in names]


def solver_class(name: str) -> type:
    """The backend class of ``name``, loading its entry point on first use.

    A backend's module imports nothing heavy at module level (CasADi and numba load when it is
    built), so asking for its options, defaults and notes costs nothing.

    Raises:
        ConfigError: no such solver, or its entry point cannot be loaded.
    """
    if name in SOLVERS:
        return SOLVERS[name]
    if name in _LOADED:
        return _LOADED[name]
    eps = _entry_points()
    if name not in eps:
        known = ", ".join(available_solvers())
        raise ConfigError(f"unknown solver {name!r}; known: {known}")
    try:
        cls = eps[name].load()
    except Exception as e:  # noqa: BLE001 -- a broken third-party plugin is one clear line
        raise ConfigError(
            f"solver {name!r}: cannot load {eps[name].value} ({type(e).__name__}: {e})"
        ) from None
    _LOADED[name] = cls
    return cls


def resolve_options(name: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The backend's defaults updated by ``given``, type-checked and range-checked.

    Raises:
        ConfigError: an unknown option (naming the valid ones), a wrong type, or a value the backend's
            ``check_options`` rejects.
    """
    cls = solver_class(name)
    opts = dict(cls.DEFAULTS)
    for key, value in given.items():
        if key not in cls.DEFAULTS:
            raise ConfigError(
                f"unknown option {name}.{key}; valid: {', '.join(sorted(cls.DEFAULTS))}"
            )
        opts[key] = _coerce(f"{name}.{key}", value, cls.DEFAULTS[key])
    check = getattr(cls, "check_options", None)
    if check is not None:
        check(opts)
    return opts


def _coerce(where: str, value: Any, default: Any) -> Any:
    """``value`` in the type of ``default`` (ints are accepted as floats, never the reverse)."""
    kind = type(default)
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{where} must be a finite number, got {value!r}")
            return float(value)
    elif kind is str:
        if isinstance(value, str):
            return value
    elif kind is dict:
        if isinstance(value, dict):
            return dict(value)
    else:
        return value
    raise ConfigError(f"{where} must be {kind.__name__}, got {show(value)}")


def require(cond: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``cond``."""
    if not cond:
        raise ConfigError(message)


def make_solver(name: str, ocp: OCP, options: Mapping[str, Any] | None = None) -> Any:
    """Build backend ``name`` for ``ocp`` with ``options`` (validated against its defaults)."""
    opts = resolve_options(name, options or {})
    return solver_class(name)(ocp, opts)


def non_default(name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The options of backend ``name`` that differ from its ``DEFAULTS``."""
    cls = solver_class(name)
    return {k: v for k, v in options.items() if cls.DEFAULTS.get(k, object()) != v}
