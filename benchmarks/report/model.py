"""The results folder indexed the way the report reads it, and the paper's figures and claims.

:class:`Run` wraps what :meth:`benchmarks.store.ResultsFolder.read` returns (run.json as a typed
:class:`~benchmarks.store.RunMeta`, the tables built from ``runs/``) with the look-ups every
section needs: which solvers and scenarios ran, a run's summary row, a scenario's parameters. It
reads the folder's schema as the harness writes it: a parameter that should be there and is not is
one :class:`~solvers.errors.ResultsError`, never a guess.
"""

from __future__ import annotations

import re
import tomllib
from functools import cached_property
from pathlib import Path
from typing import Any

from benchmarks.report.fmt import NO_INTERVAL, Interval, escaped, interval_of, num
from benchmarks.report.names import solver_order
from benchmarks.report.signals import ROBOT, ROBOT_LIMIT_KEYS, ModelView, model_name
from benchmarks.store import Results, RunKey, RunMeta
from benchmarks.store.keys import SweepPoint
from solvers.errors import ResultsError

PAPER_FIGURES = Path(__file__).with_name("paper_figures.toml")

#: The summary columns holding the 95% interval of a statistic; a statistic not named here has
#: none (a mean or a maximum of step times).
INTERVAL_COLUMNS = {
    "time_median_s": ("time_median_lo_s", "time_median_hi_s"),
    "ratio_median": ("ratio_median_lo", "ratio_median_hi"),
}
#: What the brackets are, where run.json's ``timing`` entry has no ``interval`` text.
INTERVAL_RULE = "95% bootstrap interval over blocks of steps"


def load_paper(path: Path = PAPER_FIGURES) -> dict[str, Any]:
    """The paper's figures and claims (:file:`paper_figures.toml`)."""
    with open(path, "rb") as f:
        return tomllib.load(f)


def as_number(text: str) -> int | float | str:
    """A value as the number its text spells (``"20"`` -> 20, ``"0.05"`` -> 0.05), else the text
    (the precision tables' ``value`` column, to order a knob's values)."""
    try:
        v = float(text)
    except ValueError:
        return text
    return int(v) if re.fullmatch(r"[+-]?\d+", text.strip()) else v


def flatten(params: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as dotted keys (``solvers.rcprop.I_max``); an empty dict stays one entry."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = "none" if isinstance(v, dict) else v
    return out


def plant_off_nominal(params: dict[str, Any]) -> bool:
    """Whether a scenario's simulated plant differs from the controller's own model.

    The scenario layer declares it (``plant_off_nominal`` in each parameter dict of run.json).
    Folders written before it did: the two plant keys scenarios have, ``noise_std`` (zeros) and
    ``actuator_gain`` (ones), against those defaults. Drop the fallback once no such folder matters.
    """
    declared = params.get("plant_off_nominal")
    if declared is not None:
        return bool(declared)
    return any(v != 0 for v in params["noise_std"]) or any(v != 1 for v in params["actuator_gain"])


#: What the report reads of run.json beyond RunMeta's own fields; the harness writes all of it.
_MACHINE_KEYS = ("cpu", "cores", "memory_gib", "os", "python")
_SOLVER_KEYS = ("defaults", "notes", "options", "non_default", "native")
_CHOICE_KEYS = ("value", "why")
#: (noise_std, actuator_gain: see plant_off_nominal; the robot's limit keys in a robot's dict)
_PARAM_KEYS = ("title", "description", "paper_table", "constraints", "weights", "T", "settle_s")


def check_schema(
    meta: RunMeta, keys: list[RunKey], where: Path, points: dict[str, SweepPoint]
) -> None:
    """Raise one ResultsError naming the first entry of run.json that the report reads and that is
    not there: the sections then index run.json as the harness writes it, without fallbacks.
    ``points``: the sweep point of each settings label (run.json's and the marks')."""

    def need(entry: Any, names: tuple[str, ...] | list[str], what: str) -> None:
        lacking = [n for n in names if not isinstance(entry, dict) or n not in entry]
        if lacking:
            raise ResultsError(f"{where}: run.json: {what} has no {', '.join(lacking)}")

    need(meta.machine, _MACHINE_KEYS, "machine")
    for name, choice in meta.choices.items():
        need(choice, _CHOICE_KEYS, f"choice {name}")
    for k in keys:
        need(points, [k.settings], "points")
        need(meta.scenarios.get(k.scenario), [k.settings], f"scenarios.{k.scenario}")
        params = meta.scenarios[k.scenario][k.settings]
        robot = isinstance(params, dict) and model_name(params) == ROBOT
        need(
            params,
            _PARAM_KEYS + (ROBOT_LIMIT_KEYS if robot else ()),
            f"scenarios.{k.scenario}.{k.settings}",
        )
        need(meta.solvers, [k.solver], "solvers")
        need(meta.solvers[k.solver], _SOLVER_KEYS, f"solvers.{k.solver}")


class Run:
    """One results folder (``results``) and the paper (``paper``), indexed for the sections."""

    def __init__(
        self, results: Results, paper: dict[str, Any], precision: Results | None = None
    ) -> None:
        self.results = results
        #: a work-precision study of the same commit and machine whose equal-accuracy lines the
        #: verdict carries (``report --precision-from``), or None: this run's own replayed steps
        self.precision = precision
        self.paper = paper
        self.meta = results.meta
        self.summary = results.summary
        self.steps = results.steps
        self.iterations = results.iterations
        # planned first (sweep order), then any finished run a later plan no longer names
        self.keys: list[RunKey] = list(
            dict.fromkeys([*self.meta.planned, *(r.key for r in results.records)])
        )
        self.solvers = solver_order({k.solver for k in self.keys})
        self.scenarios = list(dict.fromkeys(k.scenario for k in self.keys))
        self._rows = {RunKey.of(r): r for r in self.summary.to_dict("records")}
        #: the sweep point of every settings label (run.json's and the marks')
        self.points = results.points
        check_schema(self.meta, self.keys, results.path, self.points)

    @property
    def name(self) -> str:
        return self.results.path.name

    def settings_of(self, scenario: str) -> list[str]:
        """The settings keys of ``scenario`` in sweep order."""
        return list(dict.fromkeys(k.settings for k in self.keys if k.scenario == scenario))

    def ran_settings(self, scenario: str) -> list[str]:
        """The settings of ``scenario`` with at least one finished run, in run order."""
        return list(dict.fromkeys(k.settings for k in self._rows if k.scenario == scenario))

    def ran(self, scenario: str) -> bool:
        """Whether any run of ``scenario`` finished."""
        return bool(self.ran_settings(scenario))

    def main_settings(self, scenario: str) -> str | None:
        """The settings the verdict, tables and trajectory figures use: "default" if it ran, else
        the first that ran in sweep order; None when nothing of ``scenario`` ran."""
        ran = self.ran_settings(scenario)
        if not ran:
            return None
        if "default" in ran:
            return "default"
        order = self.settings_of(scenario)
        return min(ran, key=order.index)

    def row(self, scenario: str, settings: str, solver: str) -> dict[str, Any] | None:
        """The summary row of one run, or None when it did not finish."""
        return self._rows.get(RunKey(scenario, settings, solver))

    def ratio(self, scenario: str, settings: str, solver: str, metric: str) -> float | None:
        """``metric`` (ratio_mean/ratio_max/ratio_median/ratio_solver_median) of ``solver`` against
        RCPROP."""
        row = self.row(scenario, settings, solver)
        return None if row is None else num(row[metric])

    def interval(self, scenario: str, settings: str, solver: str, metric: str) -> Interval:
        """The 95% interval of ``metric`` (a summary column of :data:`INTERVAL_COLUMNS`) of one
        run; None where the run did not finish, the statistic has no interval or the run none."""
        cols = INTERVAL_COLUMNS.get(metric)
        return None if cols is None else interval_of(self.row(scenario, settings, solver), *cols)

    @property
    def interval_note(self) -> str:
        """The line under a table that prints intervals: what its brackets are (run.json's
        ``timing`` entry ``interval`` where the harness wrote one)."""
        rule = self.meta.timing.get("interval") or INTERVAL_RULE
        return (
            f'In brackets: {escaped(rule)}; "{NO_INTERVAL}" where the run has none (each step '
            "timed once). Only the medians on the harness's clock have one: a mean, a maximum "
            "or an own-clock figure has none."
        )

    def point(self, settings: str) -> SweepPoint:
        """The sweep point whose label is ``settings``: the overrides of its runs, as data."""
        return self.points[settings]

    def params(self, scenario: str, settings: str) -> dict[str, Any]:
        """The full parameter dict of one scenario and settings (run.json writes one per plan)."""
        return self.meta.scenarios[scenario][settings]

    @cached_property
    def _views(self) -> dict[tuple[str, str], ModelView]:
        records = self.results.records
        return {(r.key.scenario, r.key.settings): ModelView.of(r.signals) for r in records}

    def view(self, scenario: str, settings: str | None = None) -> ModelView:
        """The names of ``scenario``'s model (at ``settings``, else its main settings), as its runs'
        marks record them; a settings none of whose runs finished has its model's name alone."""
        settings = settings or self.main_settings(scenario) or self.settings_of(scenario)[0]
        found = self._views.get((scenario, settings))
        return found or ModelView.unknown(model_name(self.params(scenario, settings)))

    @property
    def robot_only(self) -> bool:
        """Whether every scenario of the folder is of the paper's robot."""
        return all(self.view(s).is_robot for s in self.scenarios)

    @property
    def has_robot(self) -> bool:
        """Whether any scenario of the folder is of the paper's robot (the paper's claims, tables
        and solvers concern it alone)."""
        return any(self.view(s).is_robot for s in self.scenarios)

    def formulation(self, scenario: str, settings: str, solver: str) -> str:
        """Which form of the limits ``solver`` solved (``none``, ``penalty``, ``hard``), as its
        run's mark records it (``signals.formulation``: with ``constraints = "native"``, ``hard``
        where the solver takes constraints, ``penalty`` elsewhere); the scenario's ``constraints``
        for a run that did not finish."""
        key = RunKey(scenario, settings, solver)
        for r in self.results.records:
            if r.key == key:
                return r.signals.formulation
        return str(self.params(scenario, settings)["constraints"])

    def solver_info(self, solver: str) -> dict[str, Any]:
        """run.json's entry of ``solver``: defaults, notes, options, non_default, native."""
        return self.meta.solvers[solver]

    def option(self, solver: str, option: str, settings: str) -> Any:
        """The value ``solver``'s ``option`` had in ``settings`` (None: not an option of it)."""
        return self.solver_info(solver)["options"].get(settings, {}).get(option)

    @cached_property
    def _tables_of(self) -> dict[str, list[str]]:
        tables = self.paper["tables"]
        out: dict[str, list[str]] = {}
        for scenario in self.scenarios:
            found = [key for key, t in tables.items() if scenario in t["scenarios"]]
            for settings in self.settings_of(scenario):
                declared = str(self.params(scenario, settings)["paper_table"])
                if declared in tables and declared not in found:
                    found.append(declared)
            out[scenario] = sorted(found, key=int)
        return out

    def paper_tables_of(self, scenario: str) -> list[str]:
        """The paper's tables (keys of paper_figures.toml) that ``scenario`` reproduces."""
        return self._tables_of[scenario]

    def scenarios_of_table(self, table: str) -> list[str]:
        """The scenarios that reproduce the paper's table ``table`` and ran, in run order."""
        return [s for s in self.scenarios if table in self.paper_tables_of(s) and self.ran(s)]
