"""``nmpcbench check`` and ``nmpcbench baseline``: did a change make a solver slower, or RCPROP look faster?

Two kinds of figure per (scenario, settings, solver), compared with ``benchmarks/baseline.json``:

- **timing** (:data:`TIMING_FIGURES`): each solver's median and 95th-percentile step time over
  RCPROP's within one measurement. Each step's time is its best over the measurement's repeats (the
  solvers interleaved, so that a slow spell hits them alike), then the median and 95th percentile
  over the steps. Absolute times move by up to 2x between runs and between machines; these ratios
  moved by under 5% over ten runs on a loaded 2-core machine (docs/timing-check.md). The band is multiplicative, ``[value / f, value * f]``, both ways:
  ratios that rise mean RCPROP got faster relative to the others, which is as suspicious as slower.
  ``f`` is chosen by :func:`make_baseline` from the spread measured over many runs (at least
  :data:`MIN_FACTOR`).
- **deterministic** (:data:`DETERMINISTIC_BANDS`): iteration counts, success and convergence counts,
  RMS tracking errors and suboptimality. They do not depend on the clock, so their bands are tight:
  they catch an algorithmic regression however noisy the timing is.

``check`` exits 0 when every figure is inside its band and 1 otherwise, printing one line per figure
out of band (the figure, baseline value, new value, allowed band). A figure of the baseline that the
results lack counts as out of band; figures the baseline lacks are ignored.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store.provenance import git_commit, machine, packages
from benchmarks.regress.measure import DETERMINISTIC_DIR, MEASURE_JSON
from benchmarks.store.folder import RATIO_BASE, write_json
from benchmarks.store.schema import KEY_COLUMNS, RUN_JSON, STEPS_CSV, SUMMARY_CSV
from solvers.errors import ResultsError

BASELINE_PATH = Path(__file__).resolve().parent.parent / "baseline.json"
BASELINE_KIND = "nmpcbench-baseline"
BASELINE_VERSION = 1

#: Timing figures: each solver's median and 95th percentile over the steps of the per-step best time
#: over the repeats, over RCPROP's (:func:`timing_ratios`); the summary column of the same statistic.
TIMING_FIGURES = {"ratio_median": "time_median_s", "ratio_p95": "time_p95_s"}
#: The narrowest timing band: the issue's "factor of about 2" of run-to-run drift.
MIN_FACTOR = 2.0
#: A timing band's half-width (in log) is this many times the largest deviation from the median
#: seen over the baseline's runs: ten runs show roughly the 90th percentile of the noise, not its
#: worst case.
SAFETY = 2.0


Figure = tuple[str, str, str, str]  # (scenario, settings, solver, figure)


@dataclass(frozen=True)
class Band:
    """How far a new value may be from the baseline value.

    ``factor > 0``: multiplicative, ``value / factor <= new <= value * factor``. Otherwise additive,
    ``|new - value| <= atol + rtol * |value|``. A NaN baseline value accepts only NaN.
    """

    factor: float = 0.0
    atol: float = 0.0
    rtol: float = 0.0

    def bounds(self, value: float) -> tuple[float, float]:
        if self.factor > 0:
            return value / self.factor, value * self.factor
        w = self.atol + self.rtol * abs(value)
        return value - w, value + w

    def contains(self, value: float, new: float) -> bool:
        if math.isnan(value):
            return math.isnan(new)
        if math.isnan(new):
            return False
        lo, hi = self.bounds(value)
        return lo <= new <= hi

    def describe(self) -> str:
        if self.factor > 0:
            return f"x/ {self.factor:.3g}"
        parts = [f"atol {self.atol:g}"] if self.atol else []
        parts += [f"rtol {self.rtol:g}"] if self.rtol else []
        return " + ".join(parts) or "exact"

    def as_dict(self) -> dict[str, float]:
        if self.factor > 0:
            return {"factor": self.factor}
        return {"atol": self.atol, "rtol": self.rtol}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Band:
        return cls(
            float(d.get("factor", 0.0)), float(d.get("atol", 0.0)), float(d.get("rtol", 0.0))
        )


#: Deterministic figures and their bands. On one machine these figures repeat exactly; the bands
#: leave room for what another CPU or BLAS build may change by rounding, and no more:
#:
#: - ``steps``/``failures``: exact. One failed solve is a regression wherever it happens.
#: - ``converged_steps``/``budget_exhausted_steps``: one step may cross its solver's tolerance on a
#:   rounding difference; two may not.
#: - ``iterations_mean``: 0.05 iterations a step, i.e. six of the 120 steps of a check needing one
#:   iteration more or less. IPOPT's iterations doubled moves it by about 1.6, a Python-side change
#:   of RCPROP's budget by 1 or more.
#: - ``rms_*``: 1e-3 relative. The closed loop feeds rounding back, but the trajectories of two
#:   correct builds agree to ~1e-9; a change of the problem, the warm start or the plant moves RMS by
#:   percents.
#: - ``subopt_*``: 2e-2 relative plus 1e-8 absolute. RCPROP's suboptimality (1e-4..1e-2) is a small
#:   difference of two costs; IPOPT and sqpmethod sit at 1e-15..1e-9, below the absolute floor.
DETERMINISTIC_BANDS: dict[str, Band] = {
    "steps": Band(),
    "failures": Band(),
    "converged_steps": Band(atol=1),
    "budget_exhausted_steps": Band(atol=1),
    "iterations_mean": Band(atol=0.05),
    "rms_x": Band(atol=1e-6, rtol=1e-3),
    "rms_y": Band(atol=1e-6, rtol=1e-3),
    "rms_theta": Band(atol=1e-6, rtol=1e-3),
    "subopt_median": Band(atol=1e-8, rtol=2e-2),
    "subopt_max": Band(atol=1e-8, rtol=2e-2),
}


@dataclass
class Measured:
    """The figures of one results or measurement folder.

    Attributes:
        values: every figure's value.
        repeats: for timing figures, the per-repeat ratios the value is the median of.
        meta: machine, packages and commit of the folder.
    """

    values: dict[Figure, float]
    repeats: dict[Figure, list[float]] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)


def _read_summary(folder: Path) -> pd.DataFrame:
    f = folder / SUMMARY_CSV
    if not f.is_file():
        raise ResultsError(f"{folder}: no {SUMMARY_CSV} (not a finished results folder)")
    try:
        df = pd.read_csv(f, keep_default_na=True)
    except (OSError, pd.errors.ParserError) as e:
        raise ResultsError(f"{f}: unreadable: {e}") from None
    for c in ("scenario", "settings", "solver"):
        df[c] = df[c].astype(str)
    return df


def _read_json(f: Path) -> dict[str, Any]:
    try:
        return json.loads(f.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise ResultsError(f"{f}: unreadable: {e}") from None


def _read_steps(folder: Path) -> pd.DataFrame:
    f = folder / STEPS_CSV
    if not f.is_file():
        raise ResultsError(f"{folder}: no {STEPS_CSV} (not a finished results folder)")
    try:
        df = pd.read_csv(f, usecols=[*KEY_COLUMNS, "step", "solve_time_s"])
    except (OSError, ValueError, pd.errors.ParserError) as e:
        raise ResultsError(f"{f}: unreadable: {e}") from None
    for c in KEY_COLUMNS:
        df[c] = df[c].astype(str)
    return df


def best_step_times(folders: list[Path]) -> pd.Series:
    """Each step's best (lowest) solve time over the repeats, by (scenario, settings, solver, step).

    The closed loop is deterministic, so step ``j`` of every repeat solves the same problem; its
    lowest time is the one least disturbed by the machine (another job taking the core, an
    interrupt), and a preemption hits a 1 ms IPOPT solve far more often than a 25 us RCPROP one,
    which no ratio would cancel.
    """
    steps = pd.concat([_read_steps(f) for f in folders], ignore_index=True)
    return steps.groupby([*KEY_COLUMNS, "step"], sort=False)["solve_time_s"].min()


def timing_ratios(best: pd.Series) -> dict[Figure, float]:
    """Each solver's :data:`TIMING_FIGURES` over RCPROP's, from :func:`best_step_times`."""
    out: dict[Figure, float] = {}
    stats = {"ratio_median": np.median, "ratio_p95": lambda t: np.percentile(t, 95)}
    for (scenario, settings, solver), t in best.groupby(level=[0, 1, 2], sort=False):
        if solver == RATIO_BASE:
            continue
        try:
            base = best.loc[(scenario, settings, RATIO_BASE)].to_numpy(float)
        except KeyError:
            base = np.full(1, np.nan)
        for name, stat in stats.items():
            out[(scenario, settings, solver, name)] = float(stat(t.to_numpy(float)) / stat(base))
    return out


def repeat_ratios(summary: pd.DataFrame) -> dict[Figure, float]:
    """Per-repeat ratios of the summary's medians (kept to show the spread within a run)."""
    out: dict[Figure, float] = {}
    base = summary[summary["solver"] == RATIO_BASE].set_index(["scenario", "settings"])
    for row in summary.itertuples(index=False):
        if row.solver == RATIO_BASE:
            continue
        for name, col in TIMING_FIGURES.items():
            ref = base[col].get((row.scenario, row.settings), math.nan)
            out[(row.scenario, row.settings, row.solver, name)] = float(getattr(row, col)) / ref
    return out


def deterministic_figures(summary: pd.DataFrame) -> dict[Figure, float]:
    """The figures of :data:`DETERMINISTIC_BANDS` of every row of ``summary``."""
    out: dict[Figure, float] = {}
    for row in summary.to_dict("records"):
        for name in DETERMINISTIC_BANDS:
            out[(row["scenario"], row["settings"], row["solver"], name)] = float(row[name])
    return out


def collect(path: str | Path) -> Measured:
    """The figures of a measurement folder (``nmpcbench measure``) or of one results folder.

    A results folder of ``nmpcbench run`` counts as a measurement of one repeat whose deterministic
    figures come from the same runs.
    """
    path = Path(path)
    if (path / MEASURE_JSON).is_file():
        meta = _read_json(path / MEASURE_JSON)
        det = path / meta.get("deterministic", DETERMINISTIC_DIR)
        timing = [path / t for t in meta.get("timing", [])]
    elif (path / RUN_JSON).is_file():
        meta = _read_json(path / RUN_JSON)
        det, timing = path, [path]
    else:
        raise ResultsError(
            f"{path}: neither a measurement ({MEASURE_JSON}) nor a results folder ({RUN_JSON})"
        )
    if not timing:
        raise ResultsError(f"{path}: no timing repeats")
    values = deterministic_figures(_read_summary(det))
    values.update(timing_ratios(best_step_times(timing)))
    per_repeat: dict[Figure, list[float]] = {}
    for folder in timing:
        for key, v in repeat_ratios(_read_summary(folder)).items():
            per_repeat.setdefault(key, []).append(v)
    info = {
        k: meta.get(k)
        for k in (
            "machine",
            "packages",
            "git_commit",
            "started",
            "elapsed_s",
            "repeats",
            "duration_s",
            "scenarios",
            "solvers",
        )
    }
    return Measured(values, per_repeat, info)


def kind_of(figure: str) -> str:
    return "timing" if figure in TIMING_FIGURES else "deterministic"


@dataclass(frozen=True)
class OutOfBand:
    """A figure outside its band."""

    key: Figure
    value: float
    new: float | None
    band: Band

    def line(self) -> str:
        scenario, settings, solver, figure = self.key
        lo, hi = self.band.bounds(self.value)
        new = "missing" if self.new is None else f"{self.new:.6g}"
        return (
            f"{scenario} {settings} {solver} {figure}: baseline {self.value:.6g}, new {new}, "
            f"allowed {lo:.6g} .. {hi:.6g} ({self.band.describe()})"
        )


def compare(baseline: Mapping[str, Any], values: Mapping[Figure, float]) -> list[OutOfBand]:
    """Every figure of ``baseline`` that ``values`` misses or puts outside the figure's band."""
    bad = []
    for entry in baseline["figures"]:
        key = (entry["scenario"], entry["settings"], entry["solver"], entry["figure"])
        value = _num(entry["value"])
        band = Band.from_dict(entry["band"])
        new = values.get(key)
        if new is None or not band.contains(value, new):
            bad.append(OutOfBand(key, value, new, band))
    return bad


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def _clean(v: float) -> float | None:
    return None if not math.isfinite(v) else v


def make_baseline(
    runs: list[Measured],
    *,
    min_factor: float = MIN_FACTOR,
    safety: float = SAFETY,
    command: list[str] | None = None,
) -> dict[str, Any]:
    """A baseline from several measurements of one unchanged tree.

    Each figure's value is its median over ``runs``. A timing figure's band factor is
    ``max(min_factor, d ** safety)`` with ``d`` the largest factor by which a run strayed from that
    median; a deterministic figure keeps its :data:`DETERMINISTIC_BANDS` band, widened to twice the
    spread seen should the runs disagree (recorded, so the widening shows in review).
    """
    if not runs:
        raise ResultsError("a baseline needs at least one measurement")
    keys = [k for k in runs[0].values if all(k in r.values for r in runs)]
    figures = []
    for key in sorted(keys):
        vs = np.array([r.values[key] for r in runs], float)
        finite = vs[np.isfinite(vs)]
        value = float(np.median(finite)) if len(finite) == len(vs) else math.nan
        kind = kind_of(key[3])
        spread: dict[str, Any] = {
            "runs": len(vs),
            "min": _clean(float(np.min(vs))),
            "max": _clean(float(np.max(vs))),
        }
        if kind == "timing":
            dev = float(max(np.max(vs) / value, value / np.min(vs))) if len(finite) else math.nan
            within = [max(rs) / min(rs) for r in runs if (rs := r.repeats.get(key)) and min(rs) > 0]
            spread.update(
                {
                    "max_deviation_factor": _clean(dev),
                    "within_run_max_over_min": _clean(float(np.median(within))) if within else None,
                }
            )
            band = Band(factor=max(min_factor, dev**safety) if math.isfinite(dev) else min_factor)
        else:
            dev = float(np.max(np.abs(vs - value))) if len(finite) == len(vs) else 0.0
            spread["max_abs_deviation"] = dev
            band = DETERMINISTIC_BANDS[key[3]]
            lo, hi = band.bounds(value) if math.isfinite(value) else (0.0, 0.0)
            if math.isfinite(value) and dev > (hi - lo) / 4:
                band = Band(atol=band.atol + 2 * dev, rtol=band.rtol)
                spread["widened"] = True
        figures.append(
            {
                "scenario": key[0],
                "settings": key[1],
                "solver": key[2],
                "figure": key[3],
                "kind": kind,
                "value": _clean(value),
                "band": band.as_dict(),
                "spread": spread,
            }
        )
    first = runs[0].meta
    return {
        "kind": BASELINE_KIND,
        "version": BASELINE_VERSION,
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": command,
        "git_commit": git_commit(),
        "machine": machine(),
        "packages": packages(),
        "measurement": {k: first.get(k) for k in ("scenarios", "solvers", "duration_s", "repeats")}
        | {"runs": len(runs)},
        "measured_commits": sorted({str(r.meta.get("git_commit")) for r in runs}),
        "band_rule": {
            "timing": f"value = median over runs of (median over repeats of solver/{RATIO_BASE}); "
            f"band x/ max({min_factor:g}, d^{safety:g}), d = largest factor a run strayed "
            "from the value",
            "deterministic": "value = median over runs; fixed tolerances (benchmarks/regress/check.py "
            "DETERMINISTIC_BANDS), widened to twice the spread if runs disagree",
        },
        "figures": figures,
    }


def load_baseline(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such baseline (make bench-baseline writes one)")
    data = _read_json(path)
    if data.get("kind") != BASELINE_KIND or "figures" not in data:
        raise ResultsError(f"{path}: not an nmpcbench baseline")
    return data


def machine_notes(baseline: Mapping[str, Any], measured: Measured) -> list[str]:
    """Differences of machine and versions between the baseline and the new results."""
    notes = []
    bm, nm = baseline.get("machine") or {}, measured.meta.get("machine") or {}
    for k in ("cpu", "cores", "python"):
        if bm.get(k) != nm.get(k):
            notes.append(f"{k}: baseline {bm.get(k)!r}, new {nm.get(k)!r}")
    bp, npk = baseline.get("packages") or {}, measured.meta.get("packages") or {}
    for k in sorted(set(bp) & set(npk)):
        if k != "nmpcbench" and bp[k] != npk[k]:
            notes.append(f"{k}: baseline {bp[k]}, new {npk[k]}")
    return notes


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check", help="compare a measurement with the baseline; exit 1 on regression"
    )
    p.add_argument(
        "results",
        metavar="RESULTS",
        help="a measurement folder (nmpcbench measure) or a results folder",
    )
    p.add_argument(
        "--baseline",
        default=str(BASELINE_PATH),
        metavar="FILE",
        help="the baseline (default: benchmarks/baseline.json)",
    )
    p.add_argument("--all", action="store_true", help="also print the figures within their bands")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("baseline", help="write a baseline from measurements of an unchanged tree")
    p.add_argument(
        "measurements",
        nargs="+",
        metavar="MEASUREMENT",
        help="measurement folders (nmpcbench measure), ideally ten or more",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="the baseline file to write")
    p.add_argument(
        "--min-factor",
        type=float,
        default=MIN_FACTOR,
        help=f"narrowest timing band factor (default {MIN_FACTOR:g})",
    )
    p.set_defaults(func=cmd_baseline)


def cmd_check(args: argparse.Namespace) -> int:
    baseline = load_baseline(args.baseline)
    measured = collect(args.results)
    bad = compare(baseline, measured.values)
    for note in machine_notes(baseline, measured):
        print(f"note: {note}")
    if args.all:
        flagged = {b.key for b in bad}
        for entry in baseline["figures"]:
            key = (entry["scenario"], entry["settings"], entry["solver"], entry["figure"])
            if key not in flagged:
                new = measured.values.get(key, math.nan)
                print(f"ok: {' '.join(key)}: baseline {_num(entry['value']):.6g}, new {new:.6g}")
    for b in bad:
        print(f"REGRESSED {b.line()}")
    n = len(baseline["figures"])
    if bad:
        print(
            f"check: {len(bad)} of {n} figures out of band (baseline {args.baseline}); "
            "see docs/timing-check.md"
        )
        return 1
    print(f"check: all {n} figures within their bands (baseline {args.baseline})")
    return 0


def cmd_baseline(args: argparse.Namespace) -> int:
    runs = [collect(m) for m in args.measurements]
    data = make_baseline(runs, min_factor=args.min_factor, command=getattr(args, "argv", None))
    write_json(Path(args.out), data)
    print_spread(data["figures"])
    wide = [f for f in data["figures"] if f["kind"] == "timing" and f["band"]["factor"] >= 3]
    for f in wide:
        print(
            f"warning: {f['scenario']} {f['solver']} {f['figure']}: band x/ "
            f"{f['band']['factor']:.3g} is too noisy to catch RCPROP 3x slower"
        )
    print(f"baseline: {args.out} ({len(data['figures'])} figures from {len(runs)} measurements)")
    return 0


def print_spread(figures: Iterable[Mapping[str, Any]]) -> None:
    """A table of each figure's value, the spread over the runs and the band."""
    from tabulate import tabulate

    rows = []
    for f in figures:
        s = f["spread"]
        if f["kind"] == "timing":
            spread = f"x{s['max_deviation_factor']:.3f}" if s["max_deviation_factor"] else "nan"
        else:
            spread = f"{s['max_abs_deviation']:.3g}"
        rows.append(
            [
                f["scenario"],
                f["settings"],
                f["solver"],
                f["figure"],
                f["value"],
                s["min"],
                s["max"],
                spread,
                Band.from_dict(f["band"]).describe(),
            ]
        )
    print(
        tabulate(
            rows,
            headers=[
                "scenario",
                "settings",
                "solver",
                "figure",
                "value",
                "min",
                "max",
                "spread",
                "band",
            ],
            floatfmt=".6g",
        )
    )
