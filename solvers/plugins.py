"""Which CasADi plugins work here: declared per backend, as data, and checked before a sweep.

A backend that depends on CasADi plugins declares them in its :class:`~solvers.base.SolverInfo`
(no CasADi import needed to read them, so ``nmpcbench list`` stays light):

- ``plugins``: the plugins it always needs (``Plugin("fatrop", "nlpsol")``);
- ``choices``: for an option that names a plugin (``sqp.qpsol``), every plugin of the casadi wheel
  considered, the ones that do not work here with the reason.

A declaration is a claim about this machine's casadi, so ``tests/test_probe.py`` probes each one in a
subprocess (hpipm segfaults in-process) and fails when a declared-working plugin does not solve, or a
declared-failing one does (``probe`` holds the backend options under which its failure shows).
:func:`check` is called when a backend's options are resolved (:func:`solvers.registry.resolve_options`):
asking for a plugin that does not work, or one missing from the installed casadi, is a
:class:`~solvers.errors.ConfigError` (one line, exit status 2), never a crash.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

from solvers.base import Plugin, SolverInfo
from solvers.errors import ConfigError


@cache
def _casadi_dir() -> Path | None:
    spec = importlib.util.find_spec("casadi")  # locates the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations)))


def installed(plugin: Plugin) -> bool:
    """Whether the installed casadi ships ``plugin`` (its shared library, found without importing
    casadi: ``libcasadi_<kind>_<name>.so``, ``.dylib`` or ``casadi_<kind>_<name>.dll``)."""
    return _installed(plugin.kind, plugin.name)


@cache
def _installed(kind: str, name: str) -> bool:
    root = _casadi_dir()
    if root is None:
        return False
    stem = f"casadi_{kind}_{name}"
    return any(root.glob(f"lib{stem}.*")) or any(root.glob(f"{stem}.*"))


def unavailable(info: SolverInfo) -> list[tuple[str, str]]:
    """``(what, why)`` for every plugin of the backend ``info`` declares that cannot be used here:
    declared not working, or missing from the installed casadi."""
    out = []
    for p in info.plugins:
        if not p.works:
            out.append((p.name, p.reason))
        elif not installed(p):
            out.append((p.name, f"the installed casadi has no {p.kind} plugin {p.name!r}"))
    for option, choices in info.choices.items():
        for p in choices:
            if not p.works:
                out.append((f"{option}={p.name}", p.reason))
            elif not installed(p):
                out.append(
                    (
                        f"{option}={p.name}",
                        f"the installed casadi has no {p.kind} plugin {p.name!r}",
                    )
                )
    return out


def check(info: SolverInfo, options: Mapping[str, Any]) -> None:
    """Refuse options that need a plugin that does not work here or is not installed (a value of
    a plugin option that is no declared plugin is left to the option's own check).

    Raises:
        ConfigError: one line naming the backend, the plugin and the reason.
    """
    name = info.name
    for p in info.plugins:
        if not p.works:
            raise ConfigError(f"{name} is unavailable here: {p.name} {p.reason}")
        if not installed(p):
            raise ConfigError(
                f"{name} is unavailable: the installed casadi has no {p.kind} plugin {p.name!r}"
            )
    for option, choices in info.choices.items():
        value = options.get(option)
        declared = {p.name: p for p in choices}
        if not isinstance(value, str) or value not in declared:
            continue  # not a declared plugin: the option's own check names the valid ones
        p = declared[value]
        if not p.works:
            raise ConfigError(f"{name}.{option}={value} is unavailable here: {p.reason}")
        if not installed(p):
            raise ConfigError(
                f"{name}.{option}={value} is unavailable: the installed casadi has no "
                f"{p.kind} plugin {value!r}"
            )
