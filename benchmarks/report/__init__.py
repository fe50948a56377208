"""``nmpcbench report DIR``: the report of one results folder, as Markdown, PDF and PNG figures.

The last stage of the pipeline: it reads the folder described in :mod:`benchmarks.store.schema` and the
paper's figures (:file:`paper_figures.toml`), and writes ``DIR/report.md``, ``DIR/report.pdf`` and
``DIR/figures/*.png``. It never imports a solver backend. Sections, in order: the run (header and
completeness), the verdict (one line per claim of the paper), the paper's tables beside the measured
ones, the settings, the figures, and the known limitations. The same folder gives the same report,
apart from the line that dates the report itself.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import re
import shlex
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store import schema
from solvers.errors import ResultsError

PAPER_FIGURES = Path(__file__).with_name("paper_figures.toml")
REPORT_MD = "report.md"
REPORT_PDF = "report.pdf"
FIGURES_DIR = "figures"

#: The paper's three methods, in the paper's column order; other solvers follow, sorted by name.
PAPER_SOLVERS = ("rcprop", "ipopt", "active_set")
#: The benchmarks RCPROP is compared with in the paper's claims.
BENCHMARKS = ("ipopt", "active_set")
#: Step statuses that count as a failed solve (the others returned a usable input).
#: ``run_status`` values of summary.csv meaning the run finished normally.
OK_RUN_STATUSES = {"", "ok", "complete", "completed", "done", "finished", "nan"}
DASH = "—"
NOT_RECORDED = "not recorded"


# --------------------------------------------------------------------------------------------------
# Reading the folder


@dataclass
class Results:
    """The contents of one results folder, as read from disk."""

    folder: Path
    run: dict[str, Any]
    steps: pd.DataFrame
    iterations: pd.DataFrame
    summary: pd.DataFrame
    missing_files: list[str] = field(default_factory=list)


def load_results(folder: Path) -> Results:
    """Read a results folder; raise :class:`ResultsError` (one line) if it is not one."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ResultsError(f"{folder}: no such directory")
    run_path = folder / schema.RUN_JSON
    if not run_path.is_file():
        raise ResultsError(f"{folder}: not a results folder (no {schema.RUN_JSON})")
    try:
        run = json.loads(run_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ResultsError(f"{run_path}: not a results folder's run.json ({e})") from e
    if not isinstance(run, dict) or "schema_version" not in run:
        raise ResultsError(f"{run_path}: not a results folder's run.json (no schema_version)")
    if run["schema_version"] != schema.SCHEMA_VERSION:
        raise ResultsError(
            f"{run_path}: schema_version {run['schema_version']!r}, this report reads "
            f"{schema.SCHEMA_VERSION}"
        )
    missing = []
    tables = {}
    for name, columns in (
        (schema.STEPS_CSV, schema.STEP_COLUMNS),
        (schema.ITERATIONS_CSV, schema.ITERATION_COLUMNS),
        (schema.SUMMARY_CSV, schema.SUMMARY_COLUMNS),
    ):
        tables[name] = _read_table(folder / name, columns, missing)
    steps = tables[schema.STEPS_CSV]
    for col in ("success", "converged"):
        steps[col] = _as_bool(steps[col])
    return Results(
        folder=folder,
        run=run,
        steps=steps,
        iterations=tables[schema.ITERATIONS_CSV],
        summary=tables[schema.SUMMARY_CSV],
        missing_files=missing,
    )


def _read_table(path: Path, columns: Sequence[str], missing: list[str]) -> pd.DataFrame:
    if not path.is_file():
        missing.append(path.name)
        return pd.DataFrame({c: pd.Series(dtype=float) for c in columns})
    try:
        df = pd.read_csv(path, dtype={"scenario": str, "settings": str, "solver": str})
    except (OSError, ValueError) as e:
        raise ResultsError(f"{path}: unreadable ({str(e).splitlines()[0]})") from e
    lacking = [c for c in columns if c not in df.columns]
    if lacking:
        raise ResultsError(f"{path}: not a results table (no column {', '.join(lacking)})")
    for c in schema.KEY_COLUMNS:
        df[c] = df[c].fillna("").astype(str)
    if "status" in df.columns:
        df["status"] = df["status"].fillna("").astype(str)
    if "run_status" in df.columns:
        df["run_status"] = df["run_status"].fillna("").astype(str)
    return df


def _as_bool(values: pd.Series) -> pd.Series:
    if values.dtype == bool:
        return values
    return values.map(lambda v: str(v).strip().lower() in {"true", "1", "1.0", "yes"}).astype(bool)


def load_paper(path: Path = PAPER_FIGURES) -> dict[str, Any]:
    """The paper's figures and claims (:file:`paper_figures.toml`)."""
    with open(path, "rb") as f:
        return tomllib.load(f)


# --------------------------------------------------------------------------------------------------
# Formatting


def fmt_sig(value: Any, digits: int = 3) -> str:
    """``value`` to ``digits`` significant figures, without exponent for ordinary magnitudes."""
    v = _float(value)
    if v is None:
        return DASH
    if v == 0:
        return "0"
    if 1e-4 <= abs(v) < 10**digits:
        decimals = max(digits - 1 - math.floor(math.log10(abs(v))), 0)
        return f"{v:.{decimals}f}"
    if abs(v) >= 10**digits and abs(v) < 1e7:
        return f"{v:.0f}"
    return f"{v:.{digits - 1}e}"


def fmt_rms(value: Any) -> str:
    """An RMS error with the paper's four decimals (three significant figures below 1e-3)."""
    v = _float(value)
    if v is None:
        return DASH
    return f"{v:.4f}" if abs(v) >= 1e-3 or v == 0 else fmt_sig(v, 2)


def fmt_paper_rms(value: Any) -> str:
    """An RMS error of the paper, with the four decimals the paper prints."""
    v = _float(value)
    return DASH if v is None else f"{v:.4f}"


def fmt_ratio(value: Any) -> str:
    """A time ratio to one decimal."""
    v = _float(value)
    return DASH if v is None else f"{v:.1f}"


def fmt_ms(seconds: Any) -> str:
    """Seconds printed as milliseconds, three significant figures."""
    v = _float(seconds)
    return DASH if v is None else fmt_sig(v * 1e3)


def fmt_pct(fraction: Any) -> str:
    """A fraction printed as a percentage, two significant figures."""
    v = _float(fraction)
    return DASH if v is None else fmt_sig(v * 100.0, 2) + "%"


def truncated(value: Any) -> str:
    """A ratio truncated to a whole number, as the paper prints its ratios."""
    v = _float(value)
    return DASH if v is None else str(math.floor(v))


def fmt_value(value: Any) -> str:
    """A parameter value as readable text (lists in brackets, dicts as key=value pairs)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(fmt_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "; ".join(f"{k}={fmt_value(v)}" for k, v in value.items()) or "{}"
    return str(value)


def _float(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def md_table(title: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """A pipe table preceded by its one-line title (so two reports diff cleanly)."""
    lines = [f"**{title}**", "", "| " + " | ".join(_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join(" --- " for _ in header) + "|")
    for r in rows:
        lines.append("| " + " | ".join(_cell(c) for c in r) + " |")
    lines.append("")
    return lines


def display_name(solver: str) -> str:
    """The solver's printed name (the paper's methods by their usual names)."""
    from benchmarks.report.plots import display_name as name

    return name(solver)


# --------------------------------------------------------------------------------------------------
# What ran


def parse_settings(settings: str) -> dict[str, str]:
    """``"Np=20;Nc=10"`` -> ``{"Np": "20", "Nc": "10"}``; ``"default"`` -> ``{}``."""
    out: dict[str, str] = {}
    if settings in ("", "default"):
        return out
    for part in settings.split(";"):
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip()] = v.strip()
    return out


def _number(text: Any) -> Any:
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return text
    try:
        v = float(text)
    except (TypeError, ValueError):
        return text
    return int(v) if v.is_integer() and re.fullmatch(r"[+-]?\d+", str(text).strip()) else v


class Run:
    """The results folder, indexed the way the report needs it."""

    def __init__(self, results: Results, paper: dict[str, Any]) -> None:
        self.r = results
        self.paper = paper
        self.run = results.run
        self.summary = results.summary
        self.steps = results.steps
        self.iterations = results.iterations
        names: list[str] = []
        for src in (self._planned(), self.summary.to_dict("records")):
            for p in src:
                names.append(str(p.get("solver", "")))
        present = {n for n in names if n}
        self.solvers = [s for s in PAPER_SOLVERS if s in present] + sorted(
            present - set(PAPER_SOLVERS)
        )
        scen: list[str] = []
        for p in [*self._planned(), *self.summary.to_dict("records")]:
            s = str(p.get("scenario", ""))
            if s and s not in scen:
                scen.append(s)
        self.scenarios = scen

    def _planned(self) -> list[dict[str, Any]]:
        planned = self.run.get("planned") or []
        return [p for p in planned if isinstance(p, dict)]

    def settings_of(self, scenario: str) -> list[str]:
        """The settings keys of ``scenario`` in sweep order (planned first, then any others)."""
        out: list[str] = []
        for p in [*self._planned(), *self.summary.to_dict("records")]:
            if str(p.get("scenario")) == scenario and str(p.get("settings")) not in out:
                out.append(str(p.get("settings")))
        return out

    def ran(self, scenario: str) -> bool:
        """Whether any run of ``scenario`` is in summary.csv."""
        return bool((self.summary["scenario"] == scenario).any())

    def main_settings(self, scenario: str) -> str | None:
        """The settings the verdict, tables and trajectory figures use: "default" if it ran."""
        ran = list(
            dict.fromkeys(self.summary.loc[self.summary["scenario"] == scenario, "settings"])
        )
        if not ran:
            return None
        if "default" in ran:
            return "default"
        order = self.settings_of(scenario)
        return min(ran, key=lambda s: order.index(s) if s in order else len(order))

    def row(self, scenario: str, settings: str, solver: str) -> dict[str, Any] | None:
        """The summary.csv row of one run, or None when it did not run."""
        s = self.summary
        m = s[(s["scenario"] == scenario) & (s["settings"] == settings) & (s["solver"] == solver)]
        return None if m.empty else m.iloc[0].to_dict()

    def params(self, scenario: str, settings: str | None) -> dict[str, Any]:
        """The full parameter dict of one scenario and settings from run.json (empty if absent)."""
        scen = (self.run.get("scenarios") or {}).get(scenario) or {}
        if settings is not None and isinstance(scen.get(settings), dict):
            return scen[settings]
        return {}

    def ratio(self, scenario: str, settings: str, solver: str, metric: str) -> float | None:
        """``metric`` (ratio_mean/ratio_max/ratio_median) of ``solver`` against RCPROP."""
        row = self.row(scenario, settings, solver)
        if row is None:
            return None
        v = _float(row.get(metric))
        if v is not None:
            return v
        rc = self.row(scenario, settings, "rcprop")
        time_col = metric.replace("ratio_", "time_") + "_s"
        if rc is None:
            return None
        num, den = _float(row.get(time_col)), _float(rc.get(time_col))
        return num / den if num is not None and den else None

    def solver_option(self, solver: str, option: str, settings: str | None) -> Any:
        """The value of ``solver``'s ``option`` in ``settings`` (None when not recorded).

        run.json keeps options per settings (``{settings: {option: value}}``) or flat; without
        ``settings`` (or when it is absent) the recorded defaults answer.
        """
        info = (self.run.get("solvers") or {}).get(solver) or {}
        options = info.get("options") or {}
        if settings is not None and isinstance(options.get(settings), dict):
            return options[settings].get(option)
        if option in options and not isinstance(options[option], dict):
            return options[option]
        defaults = info.get("defaults") or {}
        if option in defaults:
            return defaults[option]
        for opts in options.values():
            if isinstance(opts, dict) and option in opts:
                return opts[option]
        return None

    def paper_tables_of(self, scenario: str) -> list[str]:
        """The paper's tables (as keys of paper_figures.toml) that ``scenario`` reproduces."""
        tables = []
        for key, t in self.paper.get("tables", {}).items():
            if scenario in t.get("scenarios", []):
                tables.append(key)
        for settings in self.settings_of(scenario):
            declared = self.params(scenario, settings).get("paper_table")
            for n in re.findall(r"\d+", fmt_value(declared)) if declared is not None else []:
                if n in self.paper.get("tables", {}) and n not in tables:
                    tables.append(n)
        return sorted(tables, key=int)

    def scenarios_of_table(self, table: str) -> list[str]:
        """The scenarios of this run that reproduce the paper's table ``table``, in run order."""
        return [s for s in self.scenarios if table in self.paper_tables_of(s) and self.ran(s)]


# --------------------------------------------------------------------------------------------------
# 1. Header and completeness


def section_header(run: Run, generated: str) -> list[str]:
    """Title, the run's provenance (run.json) and what is missing from the folder."""
    r = run.run
    paper = run.paper["paper"]
    lines = [
        f"# NMPC solver benchmark: report of {run.r.folder.name}",
        "",
        (
            f'Reproduction of {paper["authors"]}, "{paper["title"]}", {paper["venue"]}, '
            f"doi {paper['doi']}."
        ),
        "",
        "## 1. Run",
        "",
    ]
    machine = r.get("machine") if isinstance(r.get("machine"), dict) else {}
    mem = _float(machine.get("memory_gib"))
    cores = machine.get("cores")
    packages = r.get("packages") if isinstance(r.get("packages"), dict) else {}
    command = r.get("command")
    if isinstance(command, list):
        command_text = f"`{shlex.join(str(c) for c in command)}`"
    elif command:
        command_text = f"`{command}`"
    else:
        command_text = NOT_RECORDED
    items = [
        f"Report generated: {generated}",
        (
            f"Run started: {r.get('started') or NOT_RECORDED}; finished: "
            f"{r.get('finished') or 'not finished'}"
        ),
        (
            f"Machine: {machine.get('cpu') or 'CPU ' + NOT_RECORDED}, "
            f"{cores if cores is not None else '? '} cores, "
            f"{fmt_sig(mem) + ' GiB' if mem is not None else 'memory ' + NOT_RECORDED}"
        ),
        f"OS: {machine.get('os') or NOT_RECORDED}",
        f"Python: {machine.get('python') or NOT_RECORDED}",
        "Packages: "
        + (", ".join(f"{k} {v}" for k, v in packages.items()) if packages else NOT_RECORDED),
        f"Git commit: {r.get('git_commit') or NOT_RECORDED}",
        f"Command: {command_text}",
    ]
    invocations = [i for i in r.get("invocations") or [] if isinstance(i, dict)]
    if len(invocations) > 1:
        for k, inv in enumerate(invocations, 1):
            cmd = inv.get("command")
            cmd = shlex.join(str(c) for c in cmd) if isinstance(cmd, list) else str(cmd)
            items.append(
                f"Invocation {k}: `{cmd}` ({inv.get('started', '?')} to "
                f"{inv.get('finished') or 'interrupted'})"
            )
    lines += [f"- {i}" for i in items] + [""]
    lines += completeness(run)
    return lines


def completeness(run: Run) -> list[str]:
    """What is missing: unfinished runs, absent tables or solvers, failed steps, failed runs."""
    r = run.run
    problems: list[str] = []
    planned = run._planned()
    done = [d for d in r.get("done") or [] if isinstance(d, dict)]

    def key(d: dict[str, Any]) -> tuple[str, str, str]:
        return (str(d.get("scenario")), str(d.get("settings")), str(d.get("solver")))

    done_keys = {key(d) for d in done} | {
        key(d) for d in run.summary[schema.KEY_COLUMNS].to_dict("records")
    }
    missing_runs = [key(p) for p in planned if key(p) not in done_keys]
    if not r.get("complete", False) or missing_runs:
        text = (
            f"Unfinished sweep: {len(planned) - len(missing_runs)} of {len(planned)} planned runs "
            "are on disk"
        )
        if missing_runs:
            text += "; missing: " + ", ".join(f"{s}/{st}/{so}" for s, st, so in missing_runs)
        else:
            text += " (run.json is not marked complete)"
        problems.append(text + ". Resume the sweep with its command and `--resume`.")
    if run.r.missing_files:
        problems.append("Missing tables: " + ", ".join(run.r.missing_files) + ".")
    absent = [s for s in PAPER_SOLVERS if s not in run.solvers]
    if absent:
        problems.append(
            "The paper's solvers absent from this run: "
            + ", ".join(absent)
            + "; their measured columns and ratios stay empty."
        )
    for scen in run.scenarios:
        if not run.ran(scen):
            problems.append(f"Scenario {scen} was planned but no run of it finished.")
    s = run.summary
    if not s.empty:
        for rec in s.to_dict("records"):
            status = str(rec.get("run_status", "")).strip()
            if status.lower() not in OK_RUN_STATUSES:
                problems.append(
                    f"Run {rec['scenario']}/{rec['settings']}/{rec['solver']} ended with "
                    f"status {status}."
                )
    steps = run.steps
    if not steps.empty:
        failed = steps[~steps["success"]]
        for (scen, sett, solver), d in failed.groupby(schema.KEY_COLUMNS, sort=False):
            n = int((steps[schema.KEY_COLUMNS] == [scen, sett, solver]).all(axis=1).sum())
            statuses = ", ".join(
                f"{k} {v}" for k, v in d["status"].value_counts().sort_index().items()
            )
            problems.append(
                f"Failed steps: {solver} on {scen}/{sett}: {len(d)} of {n} ({statuses}); "
                "they keep their measured time in every statistic."
            )
    lines = ["**Completeness.**", ""]
    if problems:
        lines += [f"- {p}" for p in problems]
    else:
        lines.append(
            f"Complete: every one of the {len(planned)} planned runs finished, with no failed step."
        )
    return lines + [""]


# --------------------------------------------------------------------------------------------------
# 2. Verdict


def section_verdict(run: Run) -> list[str]:
    """One generated line per claim of the paper, its words quoted, the measured figure beside."""
    lines = [
        "## 2. Verdict",
        "",
        (
            "One line per claim of the paper: its words in quotes, the paper's figure, then "
            "this run's. Ratios are a benchmark's time per step over RCPROP's in the same "
            "scenario and settings of this run. The paper prints its ratios as truncated whole "
            "numbers of its own times (0.0121 / 0.0014 = 8.6 is printed 8), so each measured "
            "ratio is truncated the same way for the comparison, like with like, and also given "
            "to one decimal."
        ),
        "",
    ]
    for claim in run.paper.get("claims", []):
        lines.append("- " + verdict_line(run, claim))
    return lines + [""]


def verdict_line(run: Run, claim: dict[str, Any]) -> str:
    """The verdict line of one claim of paper_figures.toml: label, quote, paper's and measured."""
    table = str(claim["table"])
    names = run.paper["paper"].get("names", {})
    label = claim.get("label", claim["kind"])
    if claim["kind"] == "speed":
        solver = claim["solver"]
        label = f"{names.get(solver, solver)} / {names.get('rcprop', 'RCPROP')} {label}"
    head = f'**Table {table}, {label}.** Paper: "{claim["quote"]}"'
    paper_fig = _paper_figure(run, claim)
    head += f", {paper_fig}." if paper_fig else "."
    scenarios = run.scenarios_of_table(table)
    if not scenarios:
        planned = ", ".join(run.paper["tables"][table].get("scenarios", []))
        return f"{head} Not measured: {planned} did not run."
    parts = []
    for scen in scenarios:
        settings = run.main_settings(scen)
        where = scen + ("" if settings == "default" else f" ({settings})")
        parts.append(f"Measured on {where}: {_verdict_measure(run, claim, scen, settings)}.")
    return head + " " + " ".join(parts)


_AXIS_UNIT = {"x": "m", "y": "m", "theta": "rad"}
_AXIS_SYM = {"x": "Mx", "y": "My", "theta": "Mθ"}


def _paper_figure(run: Run, claim: dict[str, Any]) -> str:
    """The paper's own figure for a claim, computed from its table like the measured one."""
    table = run.paper["tables"][str(claim["table"])]
    if claim["kind"] == "speed":
        col = claim["metric"].replace("ratio_", "time_") + "_s"
        exact = table[col][claim["solver"]] / table[col]["rcprop"]
        return f"printed {claim['paper']} ({exact:.1f} from its times)"
    rms = {s: {a: table.get(f"rms_{a}", {}).get(s) for a in _AXIS_UNIT} for s in PAPER_SOLVERS}
    text, _ = _rms_judgement(claim, rms["rcprop"], {s: rms[s] for s in BENCHMARKS})
    return f"its tables give {text}"


def _verdict_measure(run: Run, claim: dict[str, Any], scenario: str, settings: str | None) -> str:
    assert settings is not None  # scenarios_of_table keeps only scenarios that ran
    if claim["kind"] == "speed":
        return _verdict_speed(run, claim, scenario, settings)
    rc = run.row(scenario, settings, "rcprop")
    peers = {s: run.row(scenario, settings, s) for s in BENCHMARKS}
    peers = {s: p for s, p in peers.items() if p is not None}
    if rc is None or not peers:
        return "not measured (RCPROP and a benchmark must both run)"

    def as_rms(row: dict[str, Any]) -> dict[str, float | None]:
        return {a: _float(row.get(f"rms_{a}")) for a in _AXIS_UNIT}

    text, verdict = _rms_judgement(claim, as_rms(rc), {s: as_rms(p) for s, p in peers.items()})
    missing = [s for s in BENCHMARKS if s not in peers]
    if missing:
        text += f" ({', '.join(missing)} did not run)"
    return f"{text}: {verdict}"


def _rms_judgement(
    claim: dict[str, Any], rc: dict[str, float | None], peers: dict[str, dict[str, float | None]]
) -> tuple[str, str]:
    """The figure a tracking claim is about, and whether it holds, for RCPROP against ``peers``."""
    kind = claim["kind"]
    axes = claim.get("axes", ["x", "y"])

    def best(a: str) -> float:
        values = [p[a] for p in peers.values() if p.get(a) is not None]
        return min(values) if values else math.nan

    def mine(a: str) -> float:
        v = rc.get(a)
        return math.nan if v is None else v

    if kind == "rms_close":
        diffs = {a: mine(a) - best(a) for a in axes}
        text = "RCPROP minus the best benchmark " + ", ".join(
            f"{_AXIS_SYM[a]} {diffs[a]:+.4f} {_AXIS_UNIT[a]}" for a in axes
        )
        tol = float(claim.get("tolerance", 0.01))
        if not all(d <= tol for d in diffs.values()):
            return text, f"does not hold (read as: at most {tol:g} higher)"
        if any(d > 0 for d in diffs.values()):
            return text, f"holds (read as: at most {tol:g} higher)"
        return text, "holds: RCPROP is not higher at all"
    if kind == "rms_better":
        text = (
            "RCPROP "
            + ", ".join(
                f"{_AXIS_SYM[a]} {fmt_rms(mine(a))} against {fmt_rms(best(a))} {_AXIS_UNIT[a]}"
                for a in axes
            )
            + " (best benchmark)"
        )
        return text, "holds" if all(mine(a) < best(a) for a in axes) else "does not hold"
    reductions: list[float] = []
    texts = []
    for name, p in peers.items():
        red = []
        for a in axes:
            theirs = p.get(a)
            r = 1 - mine(a) / theirs if theirs else math.nan
            reductions.append(r)
            red.append(f"{a} {-r * 100:+.1f}%")
        texts.append(f"against {display_name(name)}: {', '.join(red)}")
    text = "RCPROP's RMS " + "; ".join(texts)
    finite = [r for r in reductions if math.isfinite(r)]
    if kind == "rms_reduction":
        target = float(claim.get("paper", 0.5))
        if finite and min(finite) >= 0.8 * target:
            return text, f"holds (read as: every reduction at least {0.8 * target:.0%})"
        if finite and min(finite) > 0:
            return text, "RCPROP lower, by less than the paper's"
        return text, "does not hold"
    tol = float(claim.get("tolerance", 0.25))
    ok = bool(finite) and all(abs(r) <= tol for r in finite)
    return text, f"{'holds' if ok else 'does not hold'} (comparable read as: within {tol:.0%})"


def _verdict_speed(run: Run, claim: dict[str, Any], scenario: str, settings: str) -> str:
    solver = claim["solver"]
    if run.row(scenario, settings, "rcprop") is None:
        return "not measured (rcprop did not run)"
    if run.row(scenario, settings, solver) is None:
        return f"not measured ({solver} did not run)"
    v = run.ratio(scenario, settings, solver, claim["metric"])
    if v is None:
        return "not measured (no times)"
    failed = {
        s: int(_float(run.row(scenario, settings, s).get("failures")) or 0)
        for s in ("rcprop", solver)
    }
    if any(failed.values()):
        # a failed solve is never counted as a fast one: a ratio over failed steps decides nothing
        which = ", ".join(f"{display_name(s)} {n}" for s, n in failed.items() if n)
        return f"{truncated(v)} ({fmt_ratio(v)}): not decided, failed steps ({which})"
    if math.floor(v) >= claim["paper"]:
        verdict = "holds"
    elif v > 1:
        verdict = "RCPROP faster, by less than the paper's factor"
    else:
        verdict = "does not hold: RCPROP is not faster"
    return f"{truncated(v)} ({fmt_ratio(v)}): {verdict}"


# --------------------------------------------------------------------------------------------------
# 3. Side-by-side tables


def section_tables(run: Run) -> list[str]:
    """The paper's tables beside the measured ones, for every paper table whose scenario ran."""
    lines = [
        "## 3. The paper's tables beside this run's",
        "",
        (
            "The paper's absolute times are MATLAB on its authors' computer; this run's are the "
            "harness's on the machine above: only the ratios compare. Times are milliseconds "
            'per NMPC step (the paper\'s "time per iteration"); RMS errors follow eq. 22 (Mx, My '
            "in m, Mθ in "
            'rad). "here" columns are this run\'s; rows below the RMS errors are measured only.'
        ),
        "",
    ]
    any_table = False
    for key, table in sorted(run.paper.get("tables", {}).items(), key=lambda kv: int(kv[0])):
        for scenario in run.scenarios_of_table(key):
            any_table = True
            lines += side_by_side(run, key, table, scenario)
    if not any_table:
        lines += ["None of the paper's scenarios ran.", ""]
    return lines


def side_by_side(run: Run, key: str, table: dict[str, Any], scenario: str) -> list[str]:
    """One paper table next to the measured figures of ``scenario``'s main settings."""
    settings = run.main_settings(scenario)
    assert settings is not None
    paper_solvers = [s for s in PAPER_SOLVERS]
    extra = [s for s in run.solvers if s not in PAPER_SOLVERS]
    header = ["figure"]
    for s in paper_solvers:
        header += [f"{display_name(s)} paper", f"{display_name(s)} here"]
    header += [f"{display_name(s)} here" for s in extra]
    rows_of = {s: run.row(scenario, settings, s) for s in run.solvers}

    def measured(s: str, fn: Any) -> str:
        row = rows_of.get(s)
        return DASH if row is None else fn(s, row)

    def paper_value(metric: str, s: str, fmt: Any) -> str:
        values = table.get(metric)
        return fmt(values[s]) if values and s in values else DASH

    def paper_ratio_exact(metric: str, s: str) -> str:
        col = metric.replace("ratio_", "time_") + "_s"
        if col not in table:
            return DASH
        return fmt_ratio(table[col][s] / table[col]["rcprop"])

    spec: list[tuple[str, Any, Any]] = [
        (
            "Max time / step (ms)",
            lambda s: paper_value("time_max_s", s, fmt_ms),
            lambda s, r: fmt_ms(r["time_max_s"]),
        ),
        (
            "Max time ratio, truncated as printed",
            lambda s: paper_value("ratio_max", s, str),
            lambda s, r: truncated(run.ratio(scenario, settings, s, "ratio_max")),
        ),
        (
            "Max time ratio, one decimal",
            lambda s: paper_ratio_exact("ratio_max", s),
            lambda s, r: fmt_ratio(run.ratio(scenario, settings, s, "ratio_max")),
        ),
        (
            "Average time / step (ms)",
            lambda s: paper_value("time_mean_s", s, fmt_ms),
            lambda s, r: fmt_ms(r["time_mean_s"]),
        ),
        (
            "Average time ratio, truncated as printed",
            lambda s: paper_value("ratio_mean", s, str),
            lambda s, r: truncated(run.ratio(scenario, settings, s, "ratio_mean")),
        ),
        (
            "Average time ratio, one decimal",
            lambda s: paper_ratio_exact("ratio_mean", s),
            lambda s, r: fmt_ratio(run.ratio(scenario, settings, s, "ratio_mean")),
        ),
        (
            "Mx (m)",
            lambda s: paper_value("rms_x", s, fmt_paper_rms),
            lambda s, r: fmt_rms(r["rms_x"]),
        ),
        (
            "My (m)",
            lambda s: paper_value("rms_y", s, fmt_paper_rms),
            lambda s, r: fmt_rms(r["rms_y"]),
        ),
        (
            "Mθ (rad)",
            lambda s: paper_value("rms_theta", s, fmt_paper_rms),
            lambda s, r: fmt_rms(r["rms_theta"]),
        ),
    ]
    only: list[tuple[str, Any]] = [
        ("Median time / step (ms)", lambda s, r: fmt_ms(r["time_median_s"])),
        ("p95 time / step (ms)", lambda s, r: fmt_ms(r["time_p95_s"])),
        ("Shifted geometric mean time (ms)", lambda s, r: fmt_ms(r["time_shgeom_s"])),
        ("First (cold) step (ms)", lambda s, r: fmt_ms(r["time_cold_s"])),
        (
            "Median time ratio, one decimal",
            lambda s, r: fmt_ratio(run.ratio(scenario, settings, s, "ratio_median")),
        ),
        ("Iterations / step, mean", lambda s, r: fmt_sig(r["iterations_mean"])),
        ("Suboptimality, median", lambda s, r: fmt_pct(r["subopt_median"])),
        ("Suboptimality, max", lambda s, r: fmt_pct(r["subopt_max"])),
        ("Converged steps", lambda s, r: f"{_int(r['converged_steps'])} of {_int(r['steps'])}"),
        ("Budget-exhausted steps", lambda s, r: f"{_int(r['budget_exhausted_steps'])}"),
        ("Failed steps", lambda s, r: f"{_int(r['failures'])} of {_int(r['steps'])}"),
        ("Largest limit breach (unit of the limit)", lambda s, r: fmt_sig(r["max_violation"], 2)),
        ("Build time (s)", lambda s, r: fmt_sig(r["build_time_s"])),
    ]
    body = []
    for label, paper_fn, meas_fn in spec:
        row = [label]
        for s in paper_solvers:
            row += [paper_fn(s), measured(s, meas_fn)]
        row += [measured(s, meas_fn) for s in extra]
        body.append(row)
    for label, meas_fn in only:
        row = [label]
        for s in paper_solvers:
            row += [DASH, measured(s, meas_fn)]
        row += [measured(s, meas_fn) for s in extra]
        body.append(row)
    where = scenario + ("" if settings == "default" else f", settings {settings}")
    title = f"{table['title']}, beside scenario {where}."
    notes = []
    if not table.get("simulation", True):
        notes.append("The paper's figures here are the physical robot's; this run is a simulation.")
    if scenario.endswith("paper_weights"):
        notes.append("This scenario gives each method the paper's own weights (Table 3).")
    elif key in ("3", "4"):
        notes.append(
            "This scenario gives every solver the paper's RCPROP weights (the fair default); the "
            "paper gave IP and AS their own."
        )
    return (
        [f"### {table['title'].split(':')[0]}: scenario {scenario}", ""]
        + ([" ".join(notes), ""] if notes else [])
        + md_table(title, header, body)
    )


def _int(value: Any) -> str:
    v = _float(value)
    return DASH if v is None else str(int(v))


# --------------------------------------------------------------------------------------------------
# 4. Settings

#: The paper's open points the settings section must name, with where else to find their value.
OPEN_POINTS: list[tuple[str, tuple[str, ...], str | None, str | None]] = [
    ("sampling time T", ("sampling", "T"), "T", None),
    ("penalty weight mu", ("mu", "penalty"), "mu", None),
    ("RCPROP initial step Delta_0", ("delta_0", "delta0", "Delta_0"), None, "rcprop.Delta_0"),
    ("move blocking after Nc", ("blocking",), "blocking", None),
    ("warm start", ("warm",), None, "rcprop.warm_start"),
    ("RMS samples", ("rms",), None, None),
]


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


def section_settings(run: Run) -> list[str]:
    """Every scenario parameter, non-default solver option, open choice and the timing rules."""
    lines = ["## 4. Settings", ""]
    lines += ["### Scenarios", ""]
    lines += _scenario_settings(run)
    lines += ["### Solver options that differ from their defaults", ""]
    solvers = run.run.get("solvers") if isinstance(run.run.get("solvers"), dict) else {}
    all_settings = {s for scen in run.scenarios for s in run.settings_of(scen)}
    body = []
    notes = []
    for name in run.solvers:
        info = solvers.get(name) or {}
        nd = info.get("non_default")
        rows: list[list[str]] = []
        if isinstance(nd, dict):
            per_settings = bool(nd) and all(
                isinstance(v, dict) and k in all_settings for k, v in nd.items()
            )
            groups = nd.items() if per_settings else [("every settings", nd)]
            for settings, opts in groups:
                rows += [[name, settings, k, fmt_value(v)] for k, v in flatten(opts).items()]
        native = info.get("native")
        if isinstance(native, dict):
            rows += [
                [name, "every settings", f"native {k}", fmt_value(v)]
                for k, v in flatten(native).items()
            ]
        if nd is None and not rows:
            rows = [[name, "", NOT_RECORDED, ""]]
        elif not rows:
            rows = [[name, "every settings", "(none: every option at its default)", ""]]
        body += rows
        if info.get("notes"):
            notes.append(f"{name}: {info['notes']}")
        defaults = info.get("defaults")
        if isinstance(defaults, dict) and defaults:
            notes.append(f"{name} defaults: {fmt_value(flatten(defaults))}")
    lines += md_table(
        "Solver options that differ from their defaults (native: passed to the backend as is).",
        ["solver", "settings", "option", "value"],
        body,
    )
    if notes:
        lines += [f"- {n}" for n in notes] + [""]
    lines += ["### Choices the paper left open", ""]
    choices = run.run.get("choices") if isinstance(run.run.get("choices"), dict) else {}
    body = [[k, fmt_value(_choice_value(v))] for k, v in choices.items()]
    for label, aliases, param, option in OPEN_POINTS:
        if any(_matches(name, aliases) for name in choices):
            continue
        body.append([label, _fallback_value(run, param, option)])
    lines += md_table(
        "Choices the paper left open, with this run's values (reasons in section 6).",
        ["choice", "value"],
        body,
    )
    lines += ["### Timing", ""]
    timing = run.run.get("timing") if isinstance(run.run.get("timing"), dict) else {}
    if timing:
        lines += [f"- {k}: {fmt_value(v)}" for k, v in timing.items()]
    else:
        lines.append(f"- Timer boundary and timing hygiene: {NOT_RECORDED}.")
    blas = run.run.get("timing_blas")
    if blas:
        lines.append(f"- BLAS/OpenMP pools seen during the sweep: {fmt_value(blas)}")
    return lines + [""]


#: Parameters printed as text above the scenario table rather than in a cell of it.
_PROSE_KEYS = ("title", "description")


def _scenario_settings(run: Run) -> list[str]:
    """One table of every parameter (rows) of every scenario (columns), then what varies."""
    lines: list[str] = []
    shared: dict[str, dict[str, Any]] = {}
    varying: dict[str, list[str]] = {}
    for scenario in run.scenarios:
        settings = run.settings_of(scenario)
        dicts = {s: flatten(run.params(scenario, s)) for s in settings}
        keys: list[str] = []
        for d in dicts.values():
            keys += [k for k in d if k not in keys]
        common: dict[str, Any] = {}
        varying[scenario] = []
        for k in keys:
            values = {fmt_value(d.get(k, NOT_RECORDED)) for d in dicts.values()}
            if len(values) == 1:
                common[k] = next(iter(values))
            else:
                common[k] = "varies (below)"
                varying[scenario].append(k)
        shared[scenario] = common
    described = [
        f"{s}: {shared[s].get('title', NOT_RECORDED)}"
        + (f" ({shared[s]['description']})" if "description" in shared[s] else "")
        for s in run.scenarios
    ]
    lines += [f"- {d}" for d in described] + [""]
    keys = []
    for common in shared.values():
        keys += [k for k in common if k not in keys and k not in _PROSE_KEYS]
    if keys:
        lines += md_table(
            "Scenario parameters (every settings of a scenario, unless marked as varying).",
            ["parameter", *run.scenarios],
            [[k] + [shared[s].get(k, DASH) for s in run.scenarios] for k in keys],
        )
    for scenario in run.scenarios:
        settings = run.settings_of(scenario)
        override_keys: list[str] = []
        for s in settings:
            override_keys += [k for k in parse_settings(s) if k not in override_keys]
        cols = varying[scenario] + [
            k for k in override_keys if k not in varying[scenario] and k not in shared[scenario]
        ]
        if len(settings) < 2 or not cols:
            continue
        body = []
        for s in settings:
            d = flatten(run.params(scenario, s))
            over = parse_settings(s)
            body.append([s] + [fmt_value(d[k]) if k in d else over.get(k, "default") for k in cols])
        lines += md_table(
            f"Scenario {scenario}: parameters that vary between settings.",
            ["settings", *cols],
            body,
        )
    return lines


def _choice_value(v: Any) -> Any:
    return v.get("value", NOT_RECORDED) if isinstance(v, dict) else v


def _matches(name: str, aliases: Sequence[str]) -> bool:
    low = name.lower()
    for a in aliases:
        if len(a) == 1:
            if name == a or name.startswith((a + "_", a + " ")):
                return True
        elif a.lower() in low:
            return True
    return False


def _fallback_value(run: Run, param: str | None, option: str | None) -> str:
    if param is not None:
        values = []
        for scen in run.scenarios:
            p = run.params(scen, run.main_settings(scen) or "default")
            if param in p:
                values.append(f"{scen}: {fmt_value(p[param])}")
        if values:
            return "; ".join(values)
    if option is not None:
        solver, opt = option.split(".", 1)
        value = run.solver_option(solver, opt, None)
        if value is not None:
            return fmt_value(value)
    return NOT_RECORDED


# --------------------------------------------------------------------------------------------------
# 5. Figures


@dataclass
class Figures:
    """Numbered figures written so far: file names relative to the results folder, captions."""

    folder: Path
    items: list[tuple[str, str]] = field(default_factory=list)

    def add(self, name: str, caption: str) -> Path:
        """Reserve ``figures/<name>.png`` with its caption; return where to draw it."""
        rel = f"{FIGURES_DIR}/{name}.png"
        self.items.append((rel, caption))
        return self.folder / rel


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", text)


class _Deferred:
    """Stands in for :mod:`benchmarks.report.plots` while the section is written: each drawing call is
    recorded, and :meth:`draw` runs them all at the end, in worker processes when there are several
    (the figures are independent, and drawing them is the slowest part of a report)."""

    def __init__(self, module: Any) -> None:
        self._module = module
        self.calls: list[tuple[str, tuple, dict]] = []

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._module, name)
        if name not in self._module.DRAWERS:
            return attr
        return lambda *args, **kw: self.calls.append((name, args, kw))

    def draw(self) -> None:
        jobs = min(os.cpu_count() or 1, len(self.calls))
        if jobs <= 1 or len(self.calls) < 4:
            for call in self.calls:
                _draw(call)
            return
        from benchmarks.workers import spawn_pool

        with spawn_pool(jobs) as pool:
            list(pool.map(_draw, self.calls))


def _draw(call: tuple[str, tuple, dict]) -> None:
    from benchmarks.report import plots as figures

    name, args, kw = call
    getattr(figures, name)(*args, **kw)


def section_figures(run: Run, folder: Path) -> list[str]:
    """Draw every figure and return the figures section that embeds them."""
    from benchmarks.report import plots as figures

    fg = _Deferred(figures)

    out = folder / FIGURES_DIR
    out.mkdir(exist_ok=True)
    for old in out.glob("*.png"):
        old.unlink()
    lines = ["## 5. Figures", ""]
    lines.append(
        "One colour and line style per solver in every figure: "
        + ", ".join(f"{display_name(s)} {fg.solver_style(s)['color']}" for s in run.solvers)
        + "; the reference is a black dotted line, limits grey dashed lines."
    )
    lines.append("")
    number = 0
    for scenario in run.scenarios:
        settings = run.main_settings(scenario)
        if settings is None:
            continue
        figs = Figures(folder)
        _scenario_figures(run, scenario, settings, figs, fg)
        _sweep_figures(run, scenario, figs, fg)
        if not figs.items:
            continue
        lines += [f"### Scenario {scenario}", ""]
        for rel, caption in figs.items:
            number += 1
            lines += [f"![Figure {number}]({rel})", "", f"*Figure {number}. {caption}*", ""]
    if number == 0:
        lines += ["No run finished, so there is nothing to draw.", ""]
    fg.draw()
    return lines


def _paper_fig(run: Run, scenario: str, kind: str) -> str:
    ref = (run.paper.get("figures", {}).get(scenario) or {}).get(kind)
    return f"; cf. the paper's {ref}" if ref else "; no counterpart in the paper"


def _limits(params: dict[str, Any]) -> tuple[dict[str, float], dict[str, float]]:
    constrained = params.get("constraints")
    if not constrained or str(constrained).lower() in {"none", "false", "off", "no"}:
        return {}, {}

    def get(k: str) -> float | None:
        return _float(params.get(k))

    states = {c: get(k) for c, k in (("vx", "vmax"), ("vy", "vmax"), ("omega", "wmax"))}
    inputs = {c: get(k) for c, k in (("ax", "atmax"), ("ay", "atmax"), ("atheta", "anmax"))}
    return (
        {c: v for c, v in states.items() if v is not None},
        {c: v for c, v in inputs.items() if v is not None},
    )


def _scenario_figures(run: Run, scenario: str, settings: str, figs: Figures, fg: Any) -> None:
    steps = run.steps
    d = steps[(steps["scenario"] == scenario) & (steps["settings"] == settings)]
    if d.empty:
        return
    d = d.sort_values(["solver", "step"])
    order = run.solvers
    where = scenario + ("" if settings == "default" else f" ({settings})")
    state_lim, input_lim = _limits(run.params(scenario, settings))
    base = _safe(f"{scenario}-{settings}")
    fg.path_plane(
        d,
        order,
        figs.add(
            f"{base}-path",
            (
                f"Reference and closed-loop paths in the x-y plane, {where}, every solver"
                + _paper_fig(run, scenario, "path")
                + "."
            ),
        ),
    )
    fg.states_time(
        d,
        order,
        figs.add(
            f"{base}-states",
            (
                f"Positions (left) and robot-frame velocities (right) against time, {where}"
                + (", limits dashed" if state_lim else "")
                + _paper_fig(run, scenario, "states")
                + "."
            ),
        ),
        limits=state_lim,
    )
    fg.inputs_time(
        d,
        order,
        figs.add(
            f"{base}-inputs",
            (
                f"Applied inputs against time, {where}"
                + (", limits dashed" if input_lim else ", unconstrained (no limits)")
                + _paper_fig(run, scenario, "inputs")
                + "."
            ),
        ),
        limits=input_lim,
    )
    fg.errors_time(
        d,
        order,
        figs.add(
            f"{base}-errors",
            (
                f"Tracking errors (system minus reference) against time, {where}"
                + _paper_fig(run, scenario, "errors")
                + "."
            ),
        ),
    )
    fg.step_time_distribution(
        d,
        order,
        figs.add(
            f"{base}-time-distribution",
            (
                f"Distribution of the time per step per solver on a log axis, {where}, "
                "failed steps "
                "included; beyond the paper."
            ),
        ),
    )
    fg.step_time_along_run(
        d,
        order,
        figs.add(
            f"{base}-time-along-run",
            (
                f"Time per step along the run, {where}: the start-up transient's cost; beyond the "
                "paper."
            ),
        ),
    )
    if np.isfinite(d["suboptimality"].to_numpy(dtype=float)).any():
        fg.suboptimality_along_run(
            d,
            order,
            figs.add(
                f"{base}-suboptimality",
                (
                    f"Suboptimality against the tight IPOPT reference along the run, {where} "
                    f"(values at or below {fg.SUBOPT_FLOOR * 100:g}% drawn at that floor); "
                    "beyond the "
                    "paper."
                ),
            ),
        )
    it = run.iterations
    it = it[(it["scenario"] == scenario) & (it["settings"] == settings)]
    if not it.empty:
        chosen = _representative_steps(d, it)
        if chosen:
            fg.convergence_traces(
                it,
                order,
                chosen,
                figs.add(
                    f"{base}-convergence",
                    (
                        f"Convergence within representative steps of {where}: cost above the "
                        "step's best and each solver's own optimality measure against iteration; "
                        "beyond the paper."
                    ),
                ),
            )


def _representative_steps(steps: pd.DataFrame, it: pd.DataFrame) -> list[tuple[int, str]]:
    """The first step, the slowest later step and the middle step, where iterations were kept."""
    have = sorted(int(s) for s in it["step"].dropna().unique())
    if not have:
        return []
    chosen: list[tuple[int, str]] = [(have[0], f"step {have[0]} (first)")]
    later = steps[steps["step"].isin(have[1:])]
    if not later.empty:
        slow = int(later.loc[later["solve_time_s"].astype(float).idxmax(), "step"])
        chosen.append((slow, f"step {slow} (slowest)"))
    mid = have[len(have) // 2]
    if mid not in [c[0] for c in chosen]:
        chosen.append((mid, f"step {mid} (mid-run)"))
    return sorted(chosen)


def swept_parameters(run: Run, scenario: str) -> dict[str, dict[str, Any]]:
    """Parameters whose value varies across the settings of ``scenario`` that ran.

    Returns ``{parameter: {settings: value}}``; a settings key that does not name the parameter
    takes the scenario's or the solver's recorded value (the default it ran with).
    """
    ran = list(dict.fromkeys(run.summary.loc[run.summary["scenario"] == scenario, "settings"]))
    if len(ran) < 2:
        return {}
    keys: list[str] = []
    for s in ran:
        keys += [k for k in parse_settings(s) if k not in keys]
    swept = {}
    for k in keys:
        values = {}
        for s in ran:
            over = parse_settings(s)
            if k in over:
                values[s] = _number(over[k])
                continue
            p = run.params(scenario, s)
            if k in p and isinstance(p[k], (int, float, str)):
                values[s] = p[k]
            elif "." in k:
                solver, opt = k.split(".", 1)
                value = run.solver_option(solver, opt, s)
                if value is not None:
                    values[s] = value
        if len({fmt_value(v) for v in values.values()}) >= 2:
            swept[k] = values
    return _merge_covarying(swept)


def _merge_covarying(swept: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Keys swept in step (``Np:Nc=6:3,20:10``) become one, named ``Np (with Nc)``."""
    merged: dict[str, dict[str, Any]] = {}
    partners: dict[str, list[str]] = {}
    for k, values in swept.items():

        def groups(v: dict[str, Any]) -> set[frozenset[str]]:
            by: dict[str, set[str]] = {}
            for settings, value in v.items():
                by.setdefault(fmt_value(value), set()).add(settings)
            return {frozenset(g) for g in by.values()}

        lead = next(
            (
                m
                for m in merged
                if merged[m].keys() == values.keys() and groups(merged[m]) == groups(values)
            ),
            None,
        )
        if lead is None:
            merged[k] = values
            partners[k] = []
        else:
            partners[lead].append(k)
    return {
        (k if not partners[k] else f"{k} (with {', '.join(partners[k])})"): v
        for k, v in merged.items()
    }


def _sweep_figures(run: Run, scenario: str, figs: Figures, fg: Any) -> None:
    s = run.summary[run.summary["scenario"] == scenario]
    for param, values in swept_parameters(run, scenario).items():
        fg.sweep(
            s,
            run.solvers,
            param,
            values,
            figs.add(
                _safe(f"{scenario}-sweep-{param.split(' ')[0]}"),
                (
                    f"Median time per step and RMS position errors against {param}, scenario "
                    f"{scenario}, per solver; beyond the paper."
                ),
            ),
        )


# --------------------------------------------------------------------------------------------------
# 6. Known limitations


_PLANT_KEYS = ("plant", "noise", "actuator", "disturbance", "mismatch", "slip", "delay", "latency")
#: Values of plant keys that leave the plant nominal (the controller's own model).
_NOMINAL = {"noise_std": 0.0, "actuator_gain": 1.0}


def _off_nominal(key: str, value: Any) -> bool:
    nominal = _NOMINAL.get(key.rsplit(".", 1)[-1])
    if nominal is None:
        return True
    values = value if isinstance(value, (list, tuple)) else [value]
    return any(_float(v) != nominal for v in values)


def section_limitations(run: Run) -> list[str]:
    """What simulation cannot reproduce, the paper's ambiguities, this machine's noise."""
    lines = ["## 6. Known limitations", ""]
    robot = [s for s in run.scenarios if set(run.paper_tables_of(s)) & {"3", "4"} and run.ran(s)]
    items = []
    if robot:
        effects = {}
        for s in robot:
            p = flatten(run.params(s, run.main_settings(s)))
            extra = {
                k: v
                for k, v in p.items()
                if any(w in k.lower() for w in _PLANT_KEYS) and _off_nominal(k, v)
            }
            effects[s] = fmt_value(extra) if extra else "the nominal model (no noise, slip or lag)"
        if len(set(effects.values())) == 1:
            plant = f"{next(iter(effects.values()))} in {', '.join(robot)}"
        else:
            plant = "; ".join(f"{k}: {v}" for k, v in effects.items())
        items.append(
            "Tables 3 and 4 come from the physical Robotino robot: floor irregularities, wheel "
            "slip, motor PID loops, sensor noise, bias and latency, and a 70 ms real-time loop "
            "whose control lag grew with solver time. The paper's robot took speed commands "
            "through added integrators, and IP and AS had their own weights. This run's plant is "
            f"{plant}, so its RMS errors measure the controllers on an idealised robot: a "
            "simulation can only approach the experiment, and a faster solver cannot buy "
            "tracking accuracy here as a shorter control lag could on the robot."
        )
    else:
        items.append(
            "No robot scenario (Tables 3-4) ran; in any case a simulation cannot reproduce the "
            "robot's floor, slip, sensor noise and latency."
        )
    items += _noise_items(run)
    lines += [f"- {i}" for i in items] + [""]
    choices = run.run.get("choices") if isinstance(run.run.get("choices"), dict) else {}
    if choices:
        lines += md_table(
            "Where the paper is ambiguous or silent: what this run chose, and why.",
            ["point", "chosen", "why"],
            [
                [name, fmt_value(_choice_value(v)), v.get("why", "") if isinstance(v, dict) else ""]
                for name, v in choices.items()
            ],
        )
    else:
        lines += [f"Where the paper is ambiguous, the choices made: {NOT_RECORDED}.", ""]
    return lines


def _noise_items(run: Run) -> list[str]:
    machine = run.run.get("machine") if isinstance(run.run.get("machine"), dict) else {}
    cores = machine.get("cores")
    spreads = []
    for scenario in run.scenarios:
        settings = run.main_settings(scenario)
        if settings is None:
            continue
        for solver in run.solvers:
            row = run.row(scenario, settings, solver)
            if row is None:
                continue
            med, p95, mx = (
                _float(row.get(c)) for c in ("time_median_s", "time_p95_s", "time_max_s")
            )
            if med and mx and p95:
                spreads.append((mx / med, p95 / med, scenario, solver))
    items = [
        (
            "The paper's absolute times are MATLAB on its authors' computer; only the ratios taken "
            "within this run compare with its tables."
        )
    ]
    if spreads:
        lo, hi = min(spreads), max(spreads)
        p95s = [s[1] for s in spreads]
        items.append(
            f"Timing noise on this machine ({cores if cores is not None else '?'} cores): a run's "
            f"maximum time per step is {fmt_ratio(lo[0])} to {fmt_ratio(hi[0])} times its median "
            f"(largest: {display_name(hi[3])} on {hi[2]}), its p95 {fmt_ratio(min(p95s))} to "
            f"{fmt_ratio(max(p95s))} times. A maximum is one sample, often an interruption by "
            "the operating system or the first (cold) step, so the max ratios of the verdict are "
            "far noisier than the average ones; the medians, p95 and shifted geometric means are "
            "the figures to trust, and the time-along-run figures show where the outliers fall."
        )
    return items


# --------------------------------------------------------------------------------------------------
# The command


def build_markdown(results: Results, generated: str, paper: dict[str, Any] | None = None) -> str:
    """Draw the figures into the results folder and return the report's Markdown."""
    run = Run(results, paper or load_paper())
    lines: list[str] = []
    lines += section_header(run, generated)
    lines += section_verdict(run)
    lines += section_tables(run)
    lines += section_settings(run)
    lines += section_figures(run, results.folder)
    lines += section_limitations(run)
    return "\n".join(lines).rstrip() + "\n"


def write_report(folder: Path, now: dt.datetime | None = None) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.pdf`` and ``figures/`` into ``folder``; return both paths."""
    from benchmarks.report.pdf import markdown_to_pdf

    results = load_results(Path(folder))
    now = now or dt.datetime.now().astimezone()
    generated = now.strftime("%Y-%m-%d %H:%M %Z").strip()
    markdown = build_markdown(results, generated)
    md_path = results.folder / REPORT_MD
    md_path.write_text(markdown, encoding="utf-8")
    pdf_path = results.folder / REPORT_PDF
    markdown_to_pdf(
        markdown, results.folder, pdf_path, title=f"nmpcbench report: {results.folder.name}"
    )
    return md_path, pdf_path


def _command(args: argparse.Namespace) -> int:
    md_path, pdf_path = write_report(Path(args.dir))
    n_fig = len(list((md_path.parent / FIGURES_DIR).glob("*.png")))
    print(f"report: {md_path}")
    print(f"report: {pdf_path} ({n_fig} figures in {md_path.parent / FIGURES_DIR})")
    return 0


def add_command(subparsers: Any) -> None:
    """Add ``nmpcbench report DIR`` to the command line."""
    p = subparsers.add_parser(
        "report",
        help="write DIR/report.md, DIR/report.pdf and DIR/figures/ from a results folder",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("dir", metavar="DIR", help="a results folder (made by nmpcbench run --out DIR)")
    p.set_defaults(func=_command)
