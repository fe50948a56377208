"""Which CasADi plugins work here: declared per backend, as data, and checked before a sweep.

A backend that depends on CasADi plugins declares them in its class (no CasADi import needed to
read them, so ``nmpcbench list`` stays light):

- ``PLUGINS``: the plugins it always needs (``Plugin("fatrop", "nlpsol")``);
- ``CHOICES``: for an option that names a plugin (``sqp.qpsol``), every plugin of the casadi wheel
  considered, the ones that do not work here with the reason.

A declaration is a claim about this machine's casadi, so ``tests/test_probe.py`` probes each one in a
subprocess (hpipm segfaults in-process) and fails when a declared-working plugin does not solve, or a
declared-failing one does (``probe`` holds the backend options under which its failure shows).
:func:`check` is called by the backends' ``check_options``: asking for a plugin that does not work,
or one missing from the installed casadi, is a :class:`~solvers.errors.ConfigError` (one line, exit
status 2), never a crash.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Literal

from solvers.errors import ConfigError


@dataclass(frozen=True)
class Plugin:
    """One CasADi plugin a backend may use, and whether it works on this problem here.

    Attributes:
        name: the plugin's name in CasADi (``nlpsol(..., name, ...)``, ``qpsol=name``).
        kind: ``nlpsol`` or ``conic`` (a QP solver).
        reason: empty when it works here; otherwise why not (shown by ``nmpcbench list`` and in
            the refusal).
        probe: backend options under which the probe reproduces ``reason`` (e.g. multiple shooting).
    """

    name: str
    kind: Literal["nlpsol", "conic"]
    reason: str = ""
    probe: Mapping[str, Any] = field(default_factory=dict)

    @property
    def works(self) -> bool:
        return not self.reason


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


def unavailable(cls: type) -> list[tuple[str, str]]:
    """``(what, why)`` for every plugin of backend ``cls`` that cannot be used here: declared not
    working, or missing from the installed casadi."""
    out = []
    for p in getattr(cls, "PLUGINS", ()):
        if not p.works:
            out.append((p.name, p.reason))
        elif not installed(p):
            out.append((p.name, f"the installed casadi has no {p.kind} plugin {p.name!r}"))
    for option, choices in getattr(cls, "CHOICES", {}).items():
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


def working(cls: type, option: str) -> tuple[str, ...]:
    """The declared-working plugin names of ``cls``'s option ``option``."""
    return tuple(p.name for p in cls.CHOICES[option] if p.works)


def check(cls: type, options: Mapping[str, Any]) -> None:
    """Refuse options that need a plugin that does not work here or is not installed.

    Raises:
        ConfigError: one line naming the backend, the plugin and the reason.
    """
    name = cls.name
    for p in getattr(cls, "PLUGINS", ()):
        if not p.works:
            raise ConfigError(f"{name} is unavailable here: {p.name} {p.reason}")
        if not installed(p):
            raise ConfigError(
                f"{name} is unavailable: the installed casadi has no {p.kind} plugin {p.name!r}"
            )
    for option, choices in getattr(cls, "CHOICES", {}).items():
        value = options.get(option)
        declared = {p.name: p for p in choices}
        if value not in declared:
            continue  # not a declared plugin: the backend's own check names the valid ones
        p = declared[value]
        if not p.works:
            raise ConfigError(f"{name}.{option}={value} is unavailable here: {p.reason}")
        if not installed(p):
            raise ConfigError(
                f"{name}.{option}={value} is unavailable: the installed casadi has no "
                f"{p.kind} plugin {value!r}"
            )
