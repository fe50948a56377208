"""The results folder: the only code that reads or writes one.

Each finished (scenario, settings, solver) run is written to ``runs/`` as ``<id>.steps.csv``,
``<id>.iterations.csv`` and, last, ``<id>.json`` (its mark, :class:`~benchmarks.store.meta.RunRecord`);
each file goes to a temporary name first and is renamed into place. The per-run files are the truth:
``steps.csv``, ``iterations.csv`` and ``summary.csv`` are conveniences derived from them (appended
after each run, rebuilt whole on ``--resume``), and :meth:`ResultsFolder.read`, which the report, the
check and resume use, builds every table from ``runs/`` alone. A sweep killed at any moment keeps
every finished run.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store.keys import RunKey
from benchmarks.store.meta import RunMeta, RunRecord, read_json
from benchmarks.store.schema import (
    ITERATION_COLUMNS,
    ITERATIONS_CSV,
    KEY_COLUMNS,
    RUN_JSON,
    RUNS_DIR,
    STEP_COLUMNS,
    STEPS_CSV,
    SUMMARY_CSV,
)
from benchmarks.store.summary import add_ratios, summarize_run
from solvers.errors import ResultsError

FLOAT_FORMAT = "%.9g"  # enough digits to round-trip timings (ns) and states
_KEY_CONVERTERS = {c: str for c in KEY_COLUMNS}  # read as text, never as NaN or numbers


def run_id(key: RunKey) -> str:
    """A file-name-safe, stable id of a run key."""
    digest = hashlib.sha1("\x1f".join(key).encode()).hexdigest()[:10]
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{key[0]}-{key[2]}")
    return f"{safe}-{digest}"


def _atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON at ``path``, atomically."""
    text = json.dumps(data, indent=2, default=_json_default) + "\n"
    _atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, (tuple, set)):
        return list(o)
    return str(o)


def write_csv(path: Path, df: pd.DataFrame) -> None:
    _atomic_write(path, lambda p: df.to_csv(p, index=False, float_format=FLOAT_FORMAT))


def read_table(path: Path, columns: Sequence[str]) -> pd.DataFrame:
    """A CSV table of the folder with at least ``columns``; key columns as text."""
    try:
        df = pd.read_csv(path, converters=_KEY_CONVERTERS)
    except FileNotFoundError:
        raise ResultsError(f"{path}: missing") from None
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError) as e:
        raise ResultsError(f"{path}: unreadable ({str(e).splitlines()[0]})") from None
    if df.empty and not len(df.columns):
        return pd.DataFrame(columns=list(columns))
    lacking = [c for c in columns if c not in df.columns]
    if lacking:
        raise ResultsError(f"{path}: not a results table (no column {', '.join(lacking)})")
    return df


@dataclass
class Results:
    """Everything in one results folder, each table built from the per-run files."""

    path: Path
    meta: RunMeta
    records: list[RunRecord]
    steps: pd.DataFrame
    iterations: pd.DataFrame
    summary: pd.DataFrame
    problems: list[str] = field(default_factory=list)  # what the folder lacks or disagrees on


class ResultsFolder:
    """A results folder on disk (``nmpcbench run --out DIR``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.runs = self.path / RUNS_DIR

    # -- run.json ------------------------------------------------------------------------------
    def has_meta(self) -> bool:
        return (self.path / RUN_JSON).is_file()

    def read_meta(self) -> RunMeta:
        f = self.path / RUN_JSON
        if not self.path.is_dir():
            raise ResultsError(f"{self.path}: no such directory")
        if not f.is_file():
            raise ResultsError(f"{self.path} is not a results folder (no {RUN_JSON})")
        return RunMeta.from_json(read_json(f), f)

    def write_meta(self, meta: RunMeta) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_json(self.path / RUN_JSON, meta.to_json())

    # -- runs ----------------------------------------------------------------------------------
    def records(self) -> list[RunRecord]:
        """The marks of every finished run, in run order."""
        if not self.runs.is_dir():
            return []
        out = [RunRecord.from_json(read_json(f), f) for f in sorted(self.runs.glob("*.json"))]
        return sorted(out, key=lambda r: r.index)

    def done_keys(self) -> set[RunKey]:
        """Keys of every finished run on disk."""
        return {r.key for r in self.records()}

    def run_tables(self, record: RunRecord) -> tuple[pd.DataFrame, pd.DataFrame]:
        """The steps and iterations of one finished run."""
        steps = read_table(self.runs / f"{record.id}.steps.csv", STEP_COLUMNS)
        iters = read_table(self.runs / f"{record.id}.iterations.csv", ITERATION_COLUMNS)
        return steps, iters

    def write_run(
        self,
        key: RunKey,
        index: int,
        steps: pd.DataFrame,
        iters: pd.DataFrame,
        *,
        run_status: str,
        build_time_s: float,
        problem_build_s: float = math.nan,
        options: dict[str, Any] | None = None,
        native_options: dict[str, Any] | None = None,
    ) -> RunRecord:
        """Write one finished run and bring the folder's three tables up to date.

        The run's own files come first, its mark (holding its summary row) last, so a
        half-written run does not count; then its rows are appended to steps.csv and
        iterations.csv, and summary.csv is rewritten from the marks.
        """
        self.runs.mkdir(parents=True, exist_ok=True)
        record = RunRecord(
            key=key,
            id=run_id(key),
            index=index,
            run_status=run_status,
            build_time_s=build_time_s,
            problem_build_s=problem_build_s,
            options=dict(options or {}),
            native_options=dict(native_options or {}),
            summary=summarize_run(steps, key, build_time_s, run_status),
        )
        write_csv(self.runs / f"{record.id}.steps.csv", steps)
        write_csv(self.runs / f"{record.id}.iterations.csv", iters)
        write_json(self.runs / f"{record.id}.json", record.to_json())
        for name, df in ((STEPS_CSV, steps), (ITERATIONS_CSV, iters)):
            f = self.path / name
            df.to_csv(f, mode="a", header=not f.exists(), index=False, float_format=FLOAT_FORMAT)
        self.write_summary()
        return record

    def write_summary(self) -> pd.DataFrame:
        summary = add_ratios(r.summary for r in self.records())
        write_csv(self.path / SUMMARY_CSV, summary)
        return summary

    # -- the folder as a whole -----------------------------------------------------------------
    def read(self) -> Results:
        """run.json, the marks and every table, built from the per-run files alone."""
        meta = self.read_meta()
        records = self.records()
        steps, iters, rows = [], [], []
        for r in records:
            s, i = self.run_tables(r)
            steps.append(s)
            if len(i):
                iters.append(i)
            rows.append(summarize_run(s, r.key, r.build_time_s, r.run_status))
        return Results(
            path=self.path,
            meta=meta,
            records=records,
            steps=_concat(steps, STEP_COLUMNS),
            iterations=_concat(iters, ITERATION_COLUMNS),
            summary=add_ratios(rows),
            problems=self._disagreements(records),
        )

    def _disagreements(self, records: list[RunRecord]) -> list[str]:
        """Top-level tables that do not match the per-run files (torn, deleted or edited)."""
        out = []
        expected = {r.key for r in records}
        for name in (STEPS_CSV, SUMMARY_CSV):
            f = self.path / name
            if not f.is_file():
                out.append(f"{name} is missing")
                continue
            try:
                keys = set(map(RunKey._make, read_table(f, KEY_COLUMNS)[KEY_COLUMNS].itertuples(
                    index=False, name=None)))
            except ResultsError:
                out.append(f"{name} is unreadable")
                continue
            if keys != expected:
                out.append(f"{name} does not list the same runs as {RUNS_DIR}/")
        return out

    def rebuild(self) -> pd.DataFrame:
        """Rewrite steps.csv, iterations.csv and summary.csv from ``runs/`` alone (after a kill an
        append may be torn: ``--resume`` starts here); returns the summary."""
        res = self.read()
        write_csv(self.path / STEPS_CSV, res.steps)
        write_csv(self.path / ITERATIONS_CSV, res.iterations)
        write_csv(self.path / SUMMARY_CSV, res.summary)
        return res.summary


def _concat(frames: list[pd.DataFrame], columns: Sequence[str]) -> pd.DataFrame:
    if not frames:
        return pd.DataFrame(columns=list(columns))
    out = pd.concat(frames, ignore_index=True)
    for c in KEY_COLUMNS:
        out[c] = out[c].astype(str)
    return out
