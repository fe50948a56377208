"""Sweeps: ``--set`` overrides, their cartesian product, and the plan checked before the first solve.

Syntax of ``--set`` (each may be given several times; separate ``--set`` form a cartesian product):

- ``--set KEY=V1,V2,...``: sweep one key, e.g. ``--set Np=6,20,50,100``, ``--set T=0.05,0.1``,
  ``--set rcprop.I_max=10,20,50`` (``SOLVER.OPTION`` for a solver's option).
- ``--set KEY=A..B``: the integers A to B, both included, e.g. ``--set seed=0..31``; a range is one
  item of the list, so ``--set seed=0..3,10`` sweeps 0, 1, 2, 3 and 10.
- ``--set K1:K2=A1:B1,A2:B2``: sweep keys in step, e.g. ``--set Np:Nc=6:3,20:10,50:25,100:50``.
- Values are TOML values: ``20``, ``0.05``, ``true``, ``"exact"`` or ``exact``, ``[1, 2, 3]`` (commas inside
  brackets do not split).

Each run's overrides are its :class:`~benchmarks.store.keys.SweepPoint` (the keys with their TOML
values, kept as data through the results folder); the ``settings`` column of every table is the
point's label, e.g. ``Np=20;Nc=10``, or ``default`` without overrides, made from it for display.
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from dataclasses import dataclass, field
from typing import Any

from benchmarks.harness.ranges import parse_range
from benchmarks.store.keys import RunKey, SweepPoint, option_owner
from benchmarks.store.meta import Signals, Tracking, signals_of
from benchmarks.store.summary import RATIO_BASE
from scenarios import Scenario, load
from solvers.checks import SHOWN_CHARS
from solvers.errors import ConfigError
from solvers.registry import resolve_options, solver_class

DEFAULT_SOLVERS = ("rcprop", "ipopt", "active_set")


@dataclass(frozen=True)
class RunSpec:
    """One (scenario, settings, solver) run of a sweep, at sweep point ``point``."""

    scenario: Scenario
    point: SweepPoint  # its overrides: the swept scenario keys and this solver's own options
    solver: str
    options: dict[str, Any]  # the solver's full, checked options

    @property
    def settings(self) -> str:
        """The label of its point (:attr:`~benchmarks.store.keys.SweepPoint.label`)."""
        return self.point.label

    @property
    def key(self) -> RunKey:
        return RunKey(self.scenario.name, self.settings, self.solver)

    def mark(self) -> tuple[Signals, Tracking]:
        """What its mark records of its model (the form of the limits its solver solves) and of
        the rules its tracking is judged by."""
        sc = self.scenario
        signals = signals_of(sc.spec.system, sc.problem(self.solver).constraints)
        return signals, Tracking(sc.settle_s, sc.lost_track_bounds())


def split_top(text: str, sep: str) -> list[str]:
    """Split on ``sep`` outside brackets and quotes (the text of one ``--set``); in a ``"..."``
    string a backslash escapes the next character (TOML's basic strings: ``"a\\"b"``)."""
    parts, depth, quote, cur = [], 0, "", []
    escape = False
    for ch in text:
        if escape:
            escape = False
        elif quote:
            escape = quote == '"' and ch == "\\"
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
    except RecursionError:
        raise ConfigError(f"{where}: value nested too deeply") from None
    except tomllib.TOMLDecodeError:
        if text.replace("_", "").replace("-", "").isalnum():
            return text
        hint = ""
        if "." in text or "/" in text:
            hint = f" (text with other characters than letters, digits, - and _ needs quotes: '\"{text}\"')"
        raise ConfigError(f"{where}: cannot read value {text!r}{hint}") from None


def parse_set(expr: str, flag: str = "--set") -> list[dict[str, Any]]:
    """One ``--set`` expression (or another ``flag``'s) as the list of override dicts it sweeps."""
    where = f"{flag} {expr}"
    if "=" not in expr:
        raise ConfigError(f"{where}: expected KEY=V1,V2,... or K1:K2=A1:B1,A2:B2")
    lhs, rhs = expr.split("=", 1)
    keys = [k.strip() for k in lhs.split(":")]
    if not all(keys):
        raise ConfigError(f"{where}: empty key")
    if len(set(keys)) != len(keys):
        twice = next(k for k in keys if keys.count(k) > 1)
        raise ConfigError(f"{where}: {twice} is named twice")
    points = []
    for item in split_top(rhs, ","):
        span = parse_range(item, where) if len(keys) == 1 else None
        if span is not None:
            points += [{keys[0]: v} for v in span]
            continue
        vals = split_top(item, ":") if len(keys) > 1 else [item]
        if len(vals) != len(keys):
            raise ConfigError(f"{where}: {item!r} has {len(vals)} values for {len(keys)} keys")
        points.append({k: parse_value(v, where) for k, v in zip(keys, vals)})
    return points


def settings_key(overrides: dict[str, Any]) -> str:
    """The label of one sweep point (:attr:`~benchmarks.store.keys.SweepPoint.label`)."""
    return SweepPoint(overrides).label


@dataclass(frozen=True)
class PlanLimits:
    """Sizes beyond which a plan is taken for a typo and refused before anything is written; each
    is raised by its command-line option (a cluster sweep of many runs is meant, 10^12 steps not)."""

    max_runs: int = 100_000  # --max-runs
    max_steps: int = 1_000_000  # --max-steps: closed-loop steps of one run
    max_horizon: int = 1_000  # --max-horizon: Np


def _axis_keys(axes: list[list[dict[str, Any]]], sets: list[str]) -> list[list[str]]:
    """The keys each ``--set`` sweeps; a key swept by two of them is refused."""
    seen: dict[str, str] = {}
    out = []
    for axis, expr in zip(axes, sets):
        keys = list(axis[0]) if axis else []
        for k in keys:
            if k in seen:
                raise ConfigError(
                    f"--set {expr}: {k} is already swept by --set {seen[k]}; sweep each key in one "
                    "--set (K1:K2=A1:B1,A2:B2 to vary keys together)"
                )
            seen[k] = expr
        out.append(keys)
    return out


_owner = option_owner


@dataclass(frozen=True)
class Precision:
    """A work-precision study (``run --precision``): every solver swept over its accuracy ladder.

    ``source``: the solver whose closed loop is replayed. ``ladders``: ``{solver: {option:
    values}}`` replacing the solvers' declared ladders (``info.ladder`` of each backend) option by
    option. ``closed_loop``: each setup also runs in closed loop without the reference (the
    closed-loop panel's points); without it the rungs run on replayed states only, and the panel
    has the default setups' closed loops alone.
    """

    source: str = "ipopt"
    ladders: dict[str, dict[str, tuple[Any, ...]]] = field(default_factory=dict)
    closed_loop: bool = True

    def ladder(self, solver: str) -> dict[str, tuple[Any, ...]]:
        """``solver``'s accuracy ladder: its declared one, with this study's replacements."""
        out = {k: tuple(v) for k, v in solver_class(solver).info.ladder.items()}
        out.update(self.ladders.get(solver, {}))
        return out


def parse_ladder(expr: str) -> tuple[str, str, tuple[Any, ...]]:
    """``--ladder SOLVER.OPTION=V1,V2,..`` as (solver, option, values)."""
    points = parse_set(expr, "--ladder")
    keys = list(points[0]) if points else []
    if len(keys) != 1 or _owner(keys[0]) is None:
        raise ConfigError(f"--ladder {expr}: expected SOLVER.OPTION=V1,V2,...")
    solver, option = keys[0].split(".", 1)
    return solver, option, tuple(p[keys[0]] for p in points)


def _precision_entries(
    points: list[dict[str, Any]], names: list[str], precision: Precision
) -> list[tuple[dict[str, Any], list[str]]]:
    """The runs of a work-precision study, per point of the scenario sweep: every solver at its
    own options in closed loop (``default``: the report's tables), replayed (``replay``), and in
    closed loop without the reference (the closed-loop panel's base); then each rung of each
    solver's ladder, replayed and in closed loop without the reference, for that solver alone.
    Without ``precision.closed_loop`` neither the rungs nor the defaults run that extra closed
    loop."""
    replay = {"replay": precision.source}
    loops = [{"suboptimality": False}] if precision.closed_loop else []
    out: list[tuple[dict[str, Any], list[str]]] = []
    for p in points:
        out += [(p, names), ({**p, **replay}, names), *(({**p, **lp}, names) for lp in loops)]
        for solver in names:
            for option, values in precision.ladder(solver).items():
                for v in values:
                    rung = {f"{solver}.{option}": v}
                    out += [({**p, **replay, **rung}, [solver])]
                    out += [({**p, **lp, **rung}, [solver]) for lp in loops]
    return out


def plan(
    scenarios: list[str],
    solvers: list[str] | None,
    sets: list[str],
    limits: PlanLimits = PlanLimits(),
    precision: Precision | None = None,
) -> list[RunSpec]:
    """Every run of the sweep, each fully checked: nothing runs unless all of it is valid.

    A sweep of one solver's option varies that solver alone: each solver's settings are the swept
    scenario keys and its own options, so the others run once per remaining settings; a sweep of
    RCPROP's own options keeps its base run (the scenario's own RCPROP options), the one every
    ratio of those settings is taken against. With ``precision`` the plan is a work-precision study
    (:func:`_precision_entries`) at each point of the scenario keys ``sets`` sweeps.

    Raises:
        ConfigError: an unknown scenario, solver or key, a bad value, a key swept twice, an option
            of a solver that is not selected, a solver that cannot take the problem (RCPROP with
            hard constraints), a plan beyond ``limits``.
    """
    try:
        os.getcwd()
    except FileNotFoundError:
        raise ConfigError("the working directory no longer exists; cd to one that does") from None
    if not scenarios:
        raise ConfigError("name at least one scenario (nmpcbench list shows them)")
    twice = [s for i, s in enumerate(scenarios) if s in scenarios[:i]]
    if twice:
        raise ConfigError(f"scenario {twice[0]} is named twice")
    names = list(dict.fromkeys(solvers or DEFAULT_SOLVERS))
    for name in names:
        solver_class(name)
    axes = [parse_set(s) for s in sets]
    axis_keys = _axis_keys(axes, sets)
    for keys, expr in zip(axis_keys, sets):
        for k in keys:
            owner = _owner(k)
            if owner is not None:
                solver_class(owner)
                if owner not in names:
                    raise ConfigError(
                        f"--set {expr}: {owner} is not among the solvers run ({', '.join(names)})"
                    )
                if precision is not None:
                    raise ConfigError(
                        f"--set {expr}: a --precision study sweeps solver options by their "
                        "ladders; change one with --ladder SOLVER.OPTION=V1,V2,..."
                    )
            elif precision is not None and k in ("replay", "suboptimality"):
                raise ConfigError(f"--set {expr}: a --precision study sets {k} itself")
    if precision is not None:
        _check_precision(precision, names)
        rungs = sum(len(v) for s in names for v in precision.ladder(s).values())
        count = len(scenarios) * math.prod(len(a) for a in axes) * (3 * len(names) + 2 * rungs)
    else:
        # runs per solver: the product of the axes that sweep a scenario key or its own options
        count = len(scenarios) * sum(
            math.prod(
                len(axis)
                for axis, keys in zip(axes, axis_keys)
                if any(_owner(k) in (None, s) for k in keys)
            )
            for s in names
        )
    if count > limits.max_runs:
        raise ConfigError(
            f"the plan has {count} runs, above the limit of {limits.max_runs} (raise it with "
            "--max-runs)"
        )
    # only now, below the limit, the points themselves
    points = [dict(kv for d in combo for kv in d.items()) for combo in itertools.product(*axes)]
    if precision is not None:
        entries = _precision_entries(points, names, precision)
    else:
        entries = [(over, names) for over in points]
    runs: dict[RunKey, RunSpec] = {}
    for name in scenarios:
        base = load(name)
        checked_scenarios: dict[str, Scenario] = {}

        for over, who in entries:
            for solver in who:
                mine = {k: v for k, v in over.items() if _owner(k) in (None, solver)}
                wanted = [mine]
                if solver == RATIO_BASE and len(mine) > len(own := _scenario_keys(mine)):
                    wanted.insert(0, own)  # the base run every ratio of these settings needs
                for o in wanted:
                    point = SweepPoint(o)
                    key = RunKey(name, point.label, solver)
                    if key not in runs:
                        if key.settings not in checked_scenarios:  # once per scenario settings
                            where = _where(name, key.settings)
                            sc = base.with_overrides(o, where) if o else base
                            _check_size(sc, where, limits)
                            checked_scenarios[key.settings] = sc
                        runs[key] = _run(checked_scenarios[key.settings], point, solver)
    return list(runs.values())


def _check_precision(precision: Precision, names: list[str]) -> None:
    try:
        solver_class(precision.source)
    except ConfigError as e:
        raise ConfigError(f"--replay-source {precision.source}: {e}") from None
    for solver, ladder in precision.ladders.items():
        if solver not in names:
            raise ConfigError(
                f"--ladder {solver}.{next(iter(ladder))}: {solver} is not among the solvers run "
                f"({', '.join(names)})"
            )
        for option in ladder:
            if option not in solver_class(solver).info.defaults:
                raise ConfigError(f"--ladder {solver}.{option}: {solver} has no option {option}")


def _scenario_keys(over: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in over.items() if _owner(k) is None}


def _check_size(sc: Scenario, where: str, limits: PlanLimits) -> None:
    steps = sc.run_duration / sc.spec.T
    if not steps <= limits.max_steps:
        raise ConfigError(
            f"{where}: {sc.run_duration:g} s at T = {sc.spec.T:g} s is {steps:.3g} steps, above "
            f"the limit of {limits.max_steps} (raise it with --max-steps)"
        )
    if sc.spec.Np > limits.max_horizon:
        raise ConfigError(
            f"{where}: Np = {sc.spec.Np} is above the limit of {limits.max_horizon} (raise it with "
            "--max-horizon)"
        )


def _where(name: str, settings: str) -> str:
    """Where a message points: the scenario and its settings (cut: a value may be huge)."""
    if settings == "default":
        return name
    cut = settings if len(settings) <= SHOWN_CHARS else settings[: SHOWN_CHARS - 4] + " ..."
    return f"{name} with {cut}"


def _run(sc: Scenario, point: SweepPoint, solver: str) -> RunSpec:
    where = _where(sc.name, point.label)
    if sc.spec.constraints == "hard" and not solver_class(solver).info.hard_constraints:
        raise ConfigError(
            f'{where}: solver {solver} has no hard constraints (constraints = "hard"); '
            'use "penalty" or leave it out with --solver'
        )
    try:
        opts = resolve_options(solver, sc.solver_options(solver))
        solver_class(solver).check_problem(sc.problem(solver), opts)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    if sc.replay:
        _check_source(sc, where)
    return RunSpec(sc, point, solver, opts)


def _check_source(sc: Scenario, where: str) -> None:
    """Refuse a replay whose source cannot run the scenario's closed loop: every replayed run of
    it would fail, each only after its own build (the source runs at its default options,
    :mod:`benchmarks.harness.replay`)."""
    source = sc.replay
    how = "replay another solver (--replay-source SOLVER, or replay = SOLVER)"
    if sc.spec.constraints == "hard" and not solver_class(source).info.hard_constraints:
        raise ConfigError(
            f'{where}: the replay source {source} has no hard constraints (constraints = "hard"), '
            f"so there is no closed loop of it to replay; {how}"
        )
    try:
        resolve_options(source, {})
    except ConfigError as e:
        raise ConfigError(
            f"{where}: the replay source {source} cannot run here ({e}); {how}"
        ) from None
