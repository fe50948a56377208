"""Sweeps: ``--set`` overrides, their cartesian product, and the plan checked before the first solve.

Syntax of ``--set`` (each may be given several times; separate ``--set`` form a cartesian product):

- ``--set KEY=V1,V2,...``: sweep one key, e.g. ``--set Np=6,20,50,100``, ``--set T=0.05,0.1``,
  ``--set rcprop.I_max=10,20,50`` (``SOLVER.OPTION`` for a solver's option).
- ``--set K1:K2=A1:B1,A2:B2``: sweep keys in step, e.g. ``--set Np:Nc=6:3,20:10,50:25,100:50``.
- Values are TOML values: ``20``, ``0.05``, ``true``, ``"exact"`` or ``exact``, ``[1, 2, 3]`` (commas inside
  brackets do not split).

The ``settings`` column of every table is the readable key of one point of the sweep, e.g.
``Np=20;Nc=10``, or ``default`` without overrides.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from typing import Any

from benchmarks.store.keys import RunKey
from scenarios import Scenario, load
from solvers.registry import resolve_options, solver_class
from solvers.errors import ConfigError

DEFAULT_SOLVERS = ("rcprop", "ipopt", "active_set")


@dataclass(frozen=True)
class RunSpec:
    """One (scenario, settings, solver) run of a sweep."""

    scenario: Scenario
    settings: str
    solver: str
    options: dict[str, Any]  # the solver's full, checked options

    @property
    def key(self) -> RunKey:
        return RunKey(self.scenario.name, self.settings, self.solver)


def _split_top(text: str, sep: str) -> list[str]:
    """Split on ``sep`` outside brackets and quotes."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def parse_value(text: str, where: str) -> Any:
    """A TOML value; a bare word is a string."""
    text = text.strip()
    if not text:
        raise ConfigError(f"{where}: empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text.replace("_", "").replace("-", "").isalnum():
            return text
        raise ConfigError(f"{where}: cannot read value {text!r}") from None


def parse_set(expr: str) -> list[dict[str, Any]]:
    """One ``--set`` expression as the list of override dicts it sweeps over."""
    where = f"--set {expr}"
    if "=" not in expr:
        raise ConfigError(f"{where}: expected KEY=V1,V2,... or K1:K2=A1:B1,A2:B2")
    lhs, rhs = expr.split("=", 1)
    keys = [k.strip() for k in lhs.split(":")]
    if not all(keys):
        raise ConfigError(f"{where}: empty key")
    points = []
    for item in _split_top(rhs, ","):
        vals = _split_top(item, ":") if len(keys) > 1 else [item]
        if len(vals) != len(keys):
            raise ConfigError(f"{where}: {item!r} has {len(vals)} values for {len(keys)} keys")
        points.append({k: parse_value(v, where) for k, v in zip(keys, vals)})
    return points


def settings_key(overrides: dict[str, Any]) -> str:
    """The readable key of one sweep point."""
    if not overrides:
        return "default"
    return ";".join(f"{k}={_fmt(v)}" for k, v in overrides.items())


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_fmt(x) for x in v) + "]"
    return str(v)


def plan(scenarios: list[str], solvers: list[str] | None, sets: list[str]) -> list[RunSpec]:
    """Every run of the sweep, each fully checked: nothing runs unless all of it is valid.

    Raises:
        ConfigError: an unknown scenario, solver or key, a bad value, a solver that cannot take the
            problem (RCPROP with hard constraints).
    """
    if not scenarios:
        raise ConfigError("name at least one scenario (nmpcbench list shows them)")
    names = list(dict.fromkeys(solvers or DEFAULT_SOLVERS))
    for name in names:
        solver_class(name)
    axes = [parse_set(s) for s in sets]
    points = [dict(kv for d in combo for kv in d.items()) for combo in itertools.product(*axes)]
    runs: list[RunSpec] = []
    for name in scenarios:
        base = load(name)
        for over in points:
            key = settings_key(over)
            where = f"{name} with {key}" if over else name
            for k in over:
                if "." in k:
                    solver_class(k.split(".", 1)[0])
            sc = base.with_overrides(over, where) if over else base
            for solver in names:
                cls = solver_class(solver)
                if sc.spec.constraints == "hard" and not getattr(cls, "HARD_CONSTRAINTS", True):
                    raise ConfigError(
                        f'{where}: solver {solver} has no hard constraints (constraints = "hard"); '
                        'use "penalty" or leave it out with --solver'
                    )
                try:
                    opts = resolve_options(solver, sc.solver_options(solver))
                except ConfigError as e:
                    raise ConfigError(f"{where}: {e}") from None
                runs.append(RunSpec(sc, key, solver, opts))
    keys = [r.key for r in runs]
    if len(set(keys)) != len(keys):
        raise ConfigError("the sweep names the same (scenario, settings, solver) twice")
    return runs
