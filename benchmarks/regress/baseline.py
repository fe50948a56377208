"""The baseline of the regression check: bands, and how a baseline is made from measurements.

Two kinds of figure per (scenario, settings, solver):

- **timing** (:data:`TIMING_FIGURES`): each solver's median and 95th-percentile step time over
  RCPROP's within one measurement. The band is multiplicative, ``[value / f, value * f]``, both ways:
  ratios that rise mean RCPROP got faster relative to the others, which is as suspicious as slower.
  ``f`` is chosen by :func:`make_baseline` from the spread measured over many runs (at least
  :data:`MIN_FACTOR`); docs/timing-check.md gives the measured spread.
- **deterministic** (:data:`DETERMINISTIC_BANDS`): iteration counts, success and convergence counts,
  RMS tracking errors and suboptimality. They do not depend on the clock, so their bands are tight:
  they catch an algorithmic regression however noisy the timing is.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.store.meta import read_json
from benchmarks.store.provenance import git_commit, machine, packages
from benchmarks.store.summary import RATIO_BASE
from solvers.errors import ResultsError

BASELINE_PATH = Path(__file__).resolve().parent.parent / "baseline.json"
BASELINE_KIND = "nmpcbench-baseline"
BASELINE_VERSION = 1

#: Timing figures: each solver's median and 95th percentile over the steps of each step's time (the
#: fastest of its timed solves), over RCPROP's (:func:`timing_ratios`); the summary column of the
#: same statistic.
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
        meta: machine, packages and commit of the folder.
    """

    values: dict[Figure, float]
    meta: dict[str, Any] = field(default_factory=dict)


def kind_of(figure: str) -> str:
    return "timing" if figure in TIMING_FIGURES else "deterministic"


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
            spread["max_deviation_factor"] = _clean(dev)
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
    """The baseline at ``path``, every figure checked; a file that is not one is one ResultsError
    (exit 2), never taken for a regression (exit 1)."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such baseline (make bench-baseline writes one)")
    data = read_json(path)
    if not isinstance(data, dict) or data.get("kind") != BASELINE_KIND:
        raise ResultsError(f"{path}: not an nmpcbench baseline (no kind {BASELINE_KIND!r})")
    if data.get("version") != BASELINE_VERSION:
        raise ResultsError(
            f"{path}: baseline version {data.get('version')!r}, this nmpcbench reads "
            f"{BASELINE_VERSION}; write a new one (make bench-baseline)"
        )
    figures = data.get("figures")
    if not isinstance(figures, list):
        raise ResultsError(f"{path}: not an nmpcbench baseline (figures is not a list)")
    if not figures:
        raise ResultsError(f"{path}: baseline has no figures")
    seen: set[Figure] = set()
    for i, entry in enumerate(figures):
        problem = _figure_problem(entry)
        if problem is None:
            key = tuple(entry[k] for k in FIGURE_KEYS)
            problem = "a second entry for this figure" if key in seen else None
            seen.add(key)  # type: ignore[arg-type]
        if problem:
            raise ResultsError(f"{path}: figures[{i}]{_label(entry)}: {problem}")
    return data


FIGURE_KEYS = ("scenario", "settings", "solver", "figure")


def _label(entry: Any) -> str:
    if isinstance(entry, dict) and all(isinstance(entry.get(k), str) for k in FIGURE_KEYS):
        return " (" + " ".join(entry[k] for k in FIGURE_KEYS) + ")"
    return ""


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _figure_problem(entry: Any) -> str | None:
    """What is wrong with one entry of a baseline's figures, or None."""
    if not isinstance(entry, dict):
        return "not a table"
    lacking = [k for k in (*FIGURE_KEYS, "value", "band") if k not in entry]
    if lacking:
        return f"no {', '.join(lacking)}"
    for k in FIGURE_KEYS:
        if not isinstance(entry[k], str) or not entry[k]:
            return f"{k} must be a name, got {entry[k]!r}"
    if entry["figure"] not in TIMING_FIGURES and entry["figure"] not in DETERMINISTIC_BANDS:
        return f"unknown figure {entry['figure']!r}"
    v = entry["value"]
    if v is not None and not (_is_number(v) and math.isfinite(v)):
        return f"value must be a number or null, got {v!r}"
    band = entry["band"]
    if not isinstance(band, dict) or not band or set(band) - {"factor", "atol", "rtol"}:
        return f"band must hold factor, or atol and rtol, got {band!r}"
    for k, b in band.items():
        if not (_is_number(b) and math.isfinite(b) and b >= 0):
            return f"band {k} must be a number >= 0, got {b!r}"
    if "factor" in band and not (band["factor"] >= 1 and not set(band) - {"factor"}):
        return f"band factor must be >= 1 and alone, got {band!r}"
    return None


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
