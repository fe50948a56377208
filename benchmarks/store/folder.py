"""The results folder: per-run files written atomically, the three tables rebuilt from them.

Each finished (scenario, settings, solver) run is written to ``runs/`` as ``<id>.steps.csv``,
``<id>.iterations.csv`` and, last, ``<id>.json`` (its completion mark); each file goes to a temporary
name first and is renamed into place. ``steps.csv``, ``iterations.csv`` and ``summary.csv`` are
derived from ``runs/`` alone, so a sweep killed at any moment keeps every finished run, and
``--resume`` finishes the rest without redoing or duplicating any.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store.schema import (
    ITERATION_COLUMNS,
    ITERATIONS_CSV,
    KEY_COLUMNS,
    RUN_JSON,
    RUNS_DIR,
    STEP_COLUMNS,
    STEPS_CSV,
    SUMMARY_COLUMNS,
    SUMMARY_CSV,
)
from solvers.errors import ResultsError

SHGEOM_SHIFT_S = 1e-6  # shift of the shifted geometric mean of step times (1 microsecond)
RATIO_BASE = "rcprop"  # ratios are each solver's time over this solver's, within one run


def run_id(key: tuple[str, str, str]) -> str:
    """A file-name-safe, stable id of a (scenario, settings, solver) key."""
    digest = hashlib.sha1("\x1f".join(key).encode()).hexdigest()[:10]
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{key[0]}-{key[2]}")
    return f"{safe}-{digest}"


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_json(path: Path, data: dict[str, Any]) -> None:
    _atomic_write(
        path,
        lambda p: p.write_text(
            json.dumps(data, indent=2, default=_json_default) + "\n", encoding="utf-8"
        ),
    )


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (tuple, set)):
        return list(o)
    return str(o)


FLOAT_FORMAT = "%.9g"  # enough digits to round-trip timings (ns) and states


def write_csv(path: Path, df: pd.DataFrame) -> None:
    _atomic_write(path, lambda p: df.to_csv(p, index=False, float_format=FLOAT_FORMAT))


class ResultsDir:
    """A results folder on disk."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.runs = self.path / RUNS_DIR

    # -- run.json ------------------------------------------------------------------------------
    def read_meta(self) -> dict[str, Any]:
        f = self.path / RUN_JSON
        if not f.is_file():
            raise ResultsError(f"{self.path} is not a results folder (no {RUN_JSON})")
        try:
            return json.loads(f.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            raise ResultsError(f"{f}: unreadable: {e}") from None

    def write_meta(self, meta: dict[str, Any]) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_json(self.path / RUN_JSON, meta)

    # -- runs ----------------------------------------------------------------------------------
    def done_keys(self) -> set[tuple[str, str, str]]:
        """Keys of every finished run on disk."""
        out = set()
        for meta in self.run_metas():
            out.add((meta["scenario"], meta["settings"], meta["solver"]))
        return out

    def run_metas(self) -> list[dict[str, Any]]:
        if not self.runs.is_dir():
            return []
        metas = []
        for f in sorted(self.runs.glob("*.json")):
            try:
                metas.append(json.loads(f.read_text(encoding="utf-8")))
            except (OSError, json.JSONDecodeError):
                continue  # a run whose mark is unreadable did not finish
        return sorted(metas, key=lambda m: m.get("index", 0))

    def write_run(self, meta: dict[str, Any], steps: pd.DataFrame, iters: pd.DataFrame) -> None:
        """Write one finished run and bring the folder's three tables up to date.

        The run's own files come first, its json mark (holding its summary row) last, so a
        half-written run does not count; then its rows are appended to steps.csv and
        iterations.csv, and summary.csv is rewritten from the marks.
        """
        self.runs.mkdir(parents=True, exist_ok=True)
        rid = run_id((meta["scenario"], meta["settings"], meta["solver"]))
        write_csv(self.runs / f"{rid}.steps.csv", steps)
        write_csv(self.runs / f"{rid}.iterations.csv", iters)
        write_json(
            self.runs / f"{rid}.json", {**meta, "id": rid, "summary": summarize_run(steps, meta)}
        )
        for name, df in ((STEPS_CSV, steps), (ITERATIONS_CSV, iters)):
            f = self.path / name
            df.to_csv(f, mode="a", header=not f.exists(), index=False, float_format=FLOAT_FORMAT)
        self.write_summary()

    def write_summary(self) -> pd.DataFrame:
        summary = add_ratios([m["summary"] for m in self.run_metas() if "summary" in m])
        write_csv(self.path / SUMMARY_CSV, summary)
        return summary

    def load_tables(self) -> tuple[pd.DataFrame, pd.DataFrame, list[dict[str, Any]]]:
        """Steps and iterations of every finished run, in run order, and the runs' marks."""
        metas = self.run_metas()
        steps = [pd.read_csv(self.runs / f"{m['id']}.steps.csv") for m in metas]
        iters = [pd.read_csv(self.runs / f"{m['id']}.iterations.csv") for m in metas]
        s = pd.concat(steps, ignore_index=True) if steps else pd.DataFrame(columns=STEP_COLUMNS)
        nonempty = [i for i in iters if len(i)]
        it = (
            pd.concat(nonempty, ignore_index=True)
            if nonempty
            else pd.DataFrame(columns=ITERATION_COLUMNS)
        )
        for c in KEY_COLUMNS:
            s[c] = s[c].astype(str)
        return s, it, metas

    def rebuild(self) -> pd.DataFrame:
        """Rewrite steps.csv, iterations.csv and summary.csv from ``runs/`` alone (after a kill, an
        append may be torn: ``--resume`` starts here); returns the summary."""
        steps, iters, metas = self.load_tables()
        write_csv(self.path / STEPS_CSV, steps)
        write_csv(self.path / ITERATIONS_CSV, iters)
        summary = summarize(steps, metas)
        write_csv(self.path / SUMMARY_CSV, summary)
        return summary


def _rms(a: pd.Series, b: pd.Series) -> float:
    return float(np.sqrt(np.mean((a.to_numpy(float) - b.to_numpy(float)) ** 2)))


def summarize_run(d: pd.DataFrame, meta: dict[str, Any]) -> dict[str, Any]:
    """The summary row of one run's steps (ratios are added across runs by :func:`add_ratios`).

    Failed steps count in every time statistic and in ``failures``; ``subopt_*`` are over the
    successful steps.
    """
    if d.empty:  # a run that never stepped (its solver could not be built)
        row: dict[str, Any] = dict.fromkeys(SUMMARY_COLUMNS, math.nan)
        row.update({k: meta.get(k, "") for k in KEY_COLUMNS})
        row.update(steps=0, failures=0, converged_steps=0, budget_exhausted_steps=0)
        row.update(build_time_s=float(meta.get("build_time_s", math.nan)))
        row["run_status"] = meta.get("run_status", "unknown")
        return row
    t = d["solve_time_s"].to_numpy(float)
    ok = d["success"].astype(bool).to_numpy()
    sub = d.loc[ok, "suboptimality"].to_numpy(float)
    sub = sub[np.isfinite(sub)]
    return {
        "scenario": str(d["scenario"].iloc[0]),
        "settings": str(d["settings"].iloc[0]),
        "solver": str(d["solver"].iloc[0]),
        "steps": len(d),
        "failures": int((~ok).sum()),
        "converged_steps": int(d["converged"].astype(bool).sum()),
        "budget_exhausted_steps": int((d["status"] == "budget_exhausted").sum()),
        "time_mean_s": float(t.mean()),
        "time_median_s": float(np.median(t)),
        "time_p95_s": float(np.percentile(t, 95)),
        "time_max_s": float(t.max()),
        "time_cold_s": float(t[0]),
        "time_shgeom_s": float(np.exp(np.mean(np.log(t + SHGEOM_SHIFT_S))) - SHGEOM_SHIFT_S),
        "iterations_mean": float(d["iterations"].mean()),
        "rms_x": _rms(d["x"], d["x_ref"]),
        "rms_y": _rms(d["y"], d["y_ref"]),
        "rms_theta": _rms(d["theta"], d["theta_ref"]),
        "subopt_median": float(np.median(sub)) if len(sub) else math.nan,
        "subopt_max": float(np.max(sub)) if len(sub) else math.nan,
        "max_violation": float(d["violation"].max()),
        "build_time_s": float(meta.get("build_time_s", math.nan)),
        "run_status": meta.get("run_status", "unknown"),
    }


def add_ratios(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The summary table: ``ratio_*`` = time over RCPROP's of the same scenario and settings."""
    out = pd.DataFrame(rows)
    if out.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    for stat, col in (("mean", "ratio_mean"), ("median", "ratio_median"), ("max", "ratio_max")):
        base = out[out["solver"] == RATIO_BASE].set_index(["scenario", "settings"])[
            f"time_{stat}_s"
        ]
        idx = pd.MultiIndex.from_frame(out[["scenario", "settings"]])
        out[col] = out[f"time_{stat}_s"].to_numpy() / base.reindex(idx).to_numpy()
    return out[SUMMARY_COLUMNS]


def summarize(steps: pd.DataFrame, metas: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per (scenario, settings, solver) of a steps table, with ratios."""
    groups = {tuple(k): d for k, d in steps.groupby(KEY_COLUMNS, sort=False)}
    empty = pd.DataFrame(columns=STEP_COLUMNS)
    keys = [(m["scenario"], m["settings"], m["solver"]) for m in metas]
    keys += [k for k in groups if k not in set(keys)]
    info = dict(zip(keys, metas))
    return add_ratios([summarize_run(groups.get(k, empty), info.get(k, {})) for k in keys])
