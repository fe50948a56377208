"""The results folder: the only code that reads or writes one.

Each finished (scenario, settings, solver) run is written to ``runs/`` as ``<id>.steps.csv``,
``<id>.iterations.csv`` and, last, ``<id>.json`` (its mark, :class:`~benchmarks.store.meta.RunRecord`);
each file goes to a temporary name first and is renamed into place (:mod:`benchmarks.store.files`
writes and reads them). The per-run files are the truth: ``steps.csv``, ``iterations.csv`` and
``summary.csv`` are conveniences derived from them (appended after each run, rebuilt whole on
``--resume``), and :meth:`ResultsFolder.read`, which the report, the check and resume use, builds
every table from ``runs/`` alone. A sweep killed at any moment keeps every finished run.

One process writes a folder at a time: it holds ``.lock`` (an flock, which the kernel releases when
the process dies, however it dies) for its whole run; a second writer fails at once. Writing one
run costs the same however many runs the folder holds: its own files, one appended row per table;
``run.json`` and ``summary.csv`` are rewritten whole only at the start and end of an invocation.
Every JSON file is strict (NaN and infinities are ``null``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from benchmarks.store.files import (
    csv_text,
    ends_a_row,
    read_table,
    write_csv,
    write_json,
    write_text,
)
from benchmarks.store.keys import DEFAULT_SETTINGS, RunKey, SweepPoint
from benchmarks.store.meta import RunMeta, RunRecord, Signals, Tracking, read_json
from benchmarks.store.schema import (
    ITERATION_COLUMNS,
    ITERATIONS_CSV,
    KEY_COLUMNS,
    LOCK_FILE,
    RUN_JSON,
    RUNS_DIR,
    STEP_COLUMNS,
    STEPS_CSV,
    SUMMARY_CSV,
    step_columns,
    union_step_columns,
)
from benchmarks.store.summary import RATIO_BASE, add_ratios, summarize_run
from solvers.errors import ConfigError, ResultsError


def run_id(key: RunKey) -> str:
    """A file-name-safe, stable id of a run key."""
    digest = hashlib.sha1("\x1f".join(key).encode()).hexdigest()[:10]
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{key[0]}-{key[2]}")
    return f"{safe}-{digest}"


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

    @property
    def points(self) -> dict[str, SweepPoint]:
        """The sweep point of every settings label of the folder: run.json's, and each finished
        run's own (its mark); ``default`` is the point without overrides."""
        marks = {r.key.settings: r.point for r in self.records}
        return {DEFAULT_SETTINGS: SweepPoint(), **self.meta.points, **marks}


class ResultsFolder:
    """A results folder on disk (``nmpcbench run --out DIR``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.runs = self.path / RUNS_DIR
        self.lock_path = self.path / LOCK_FILE
        self._lock: Any = None
        self._base_rows: dict[tuple[str, str], dict[str, Any]] = {}  # RATIO_BASE's summary rows

    # -- the writer's lock ---------------------------------------------------------------------
    def acquire(self) -> None:
        """Create the folder if need be and take its lock, without waiting (re-entrant).

        Raises:
            ConfigError: the folder cannot be created or locked (a file, a path under a file, a
                read-only place).
            ResultsError: another process holds the lock.
        """
        from filelock import FileLock, Timeout

        if self._lock is None:
            if self.path.exists() and not self.path.is_dir():
                raise ConfigError(f"{self.path} is not a folder")
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise ConfigError(f"{self.path}: cannot create the folder ({_reason(e)})") from None
            self._lock = FileLock(
                self.lock_path, timeout=0, thread_local=False, fallback_to_soft=False
            )
        try:
            self._lock.acquire()
        except Timeout:
            raise ResultsError(
                f"{self.path} is being written by another nmpcbench process (lock {self.lock_path})"
            ) from None
        except (OSError, NotImplementedError, RuntimeError) as e:
            raise ConfigError(f"{self.path}: cannot lock the folder ({_reason(e)})") from None

    def release(self) -> None:
        """Give the lock back (as often as :meth:`acquire` took it)."""
        if self._lock is not None and self._lock.is_locked:
            self._lock.release()

    @property
    def locked(self) -> bool:
        return self._lock is not None and self._lock.is_locked

    def is_empty(self) -> bool:
        """No entry but perhaps the lock file (a missing folder is empty)."""
        if not self.path.is_dir():
            return True
        return all(p.name == LOCK_FILE for p in self.path.iterdir())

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
        """Rewrite run.json (at the start and the end of an invocation, never per run)."""
        self.path.mkdir(parents=True, exist_ok=True)
        write_json(self.path / RUN_JSON, meta.to_json())

    # -- runs ----------------------------------------------------------------------------------
    def records(self) -> list[RunRecord]:
        """The marks of every finished run, in run order."""
        if not self.runs.is_dir():
            return []
        out, seen = [], set()
        for f in sorted(self.runs.glob("*.json")):
            r = RunRecord.from_json(read_json(f), f)
            if f.name != f"{r.id}.json" or r.id != run_id(r.key):
                raise ResultsError(f"{f}: malformed run mark (its id {r.id!r} is not {r.key}'s)")
            if r.key in seen:
                raise ResultsError(f"{f}: a second mark of {r.key}")
            seen.add(r.key)
            out.append(r)
        return sorted(out, key=lambda r: r.index)

    def done_keys(self) -> set[RunKey]:
        """Keys of every finished run on disk."""
        return {r.key for r in self.records()}

    def run_tables(self, record: RunRecord) -> tuple[pd.DataFrame, pd.DataFrame]:
        """The steps and iterations of one finished run, checked against its mark.

        Raises:
            ResultsError: a table that does not end where it was written (the last row cut), or a
                steps table of another length than the step count its mark records (rows cut off
                or added after the run finished).
        """
        paths = [self.runs / f"{record.id}.{suffix}" for suffix in ("steps.csv", "iterations.csv")]
        sig = record.signals
        steps = read_table(paths[0], step_columns(sig.states, sig.inputs, sig.limits))
        iters = read_table(paths[1], ITERATION_COLUMNS)
        mark = self.runs / f"{record.id}.json"
        redo = f"delete {mark} to run it again with --resume"
        for path in paths:
            if not ends_a_row(path):
                raise ResultsError(f"{path}: its last row is cut (a torn file); {redo}")
        want = record.summary.get("steps")
        if isinstance(want, int) and not isinstance(want, bool) and want != len(steps):
            raise ResultsError(
                f"{paths[0]}: {len(steps)} rows, but its mark {mark.name} records {want} steps "
                f"(rows cut off or added); {redo}"
            )
        return steps, iters

    def write_run(
        self,
        key: RunKey,
        index: int,
        steps: pd.DataFrame,
        iters: pd.DataFrame,
        *,
        point: SweepPoint,
        run_status: str,
        build_time_s: float,
        problem_build_s: float = math.nan,
        call_cost_s: float = math.nan,
        options: dict[str, Any] | None = None,
        native_options: dict[str, Any] | None = None,
        fingerprint: dict[str, Any] | None = None,
        where: dict[str, str] | None = None,
        timing: dict[str, float] | None = None,
        signals: Signals | None = None,
        tracking: Tracking | None = None,
    ) -> RunRecord:
        """Write one finished run (at sweep point ``point``, whose label ``key.settings`` is) and
        bring the folder's three tables up to date.

        The run's own files come first, its mark (holding its summary row) last, so a
        half-written run does not count; then its rows are appended to steps.csv,
        iterations.csv and summary.csv (ratios over a RCPROP run written earlier by this object;
        :meth:`write_summary` at the end of an invocation rewrites summary.csv whole).

        Raises:
            ResultsError: a step in no category, before anything of the run is written
                (:func:`~benchmarks.store.summary.categories`: a bug, never a result).
        """
        record = RunRecord(
            key=key,
            point=point,
            id=run_id(key),
            index=index,
            run_status=run_status,
            build_time_s=build_time_s,
            problem_build_s=problem_build_s,
            call_cost_s=call_cost_s,
            options=dict(options or {}),
            native_options=dict(native_options or {}),
            fingerprint=dict(fingerprint or {}),
            where=dict(where or {}),
            timing=dict(timing or {}),
            signals=signals or Signals(),
            tracking=tracking or Tracking(),
        )
        record.summary = _summarize(steps, record)
        self.runs.mkdir(parents=True, exist_ok=True)
        # each table is formatted once: the same text is the run's file and its rows in the folder's
        # table (formatting floats is most of the cost of writing a run)
        texts = {STEPS_CSV: csv_text(steps), ITERATIONS_CSV: csv_text(iters)}
        for name, suffix in ((STEPS_CSV, "steps.csv"), (ITERATIONS_CSV, "iterations.csv")):
            write_text(self.runs / f"{record.id}.{suffix}", texts[name])
        write_json(self.runs / f"{record.id}.json", record.to_json())
        base = (key.scenario, point.base().label)
        if key.solver == RATIO_BASE and key.settings == base[1]:
            self._base_rows[base] = record.summary
        rows = [record.summary]
        if key.solver != RATIO_BASE or key.settings != base[1]:
            rows += [self._base_rows[base]] if base in self._base_rows else []
        texts[SUMMARY_CSV] = csv_text(add_ratios(rows, {key.settings: point, base[1]: point.base()}).iloc[:1])
        for name, text in texts.items():
            f = self.path / name
            if f.exists():
                head, text = text.split("\n", 1)
                file_head = _header(f)
                if file_head != head:  # a run of another model: its signal columns differ
                    columns = file_head.split(",")
                    if name != STEPS_CSV or not set(steps.columns) <= set(columns):
                        self._rewrite_table(name)  # new columns: the table whole, their union
                        continue
                    # the table holds every column of this run already: its rows in that layout
                    text = csv_text(steps.reindex(columns=columns)).split("\n", 1)[1]
            with open(f, "a", encoding="utf-8") as out:
                out.write(text)
        return record

    def _rewrite_table(self, name: str) -> None:
        """One of the three tables whole, from the runs on disk (their columns' union)."""
        records = sorted(self.records(), key=lambda r: r.index)
        if name == SUMMARY_CSV:
            self.write_summary(records)
            return
        frames = [self.run_tables(r)[0 if name == STEPS_CSV else 1] for r in records]
        columns = _step_union(records) if name == STEPS_CSV else ITERATION_COLUMNS
        write_csv(self.path / name, _concat([f for f in frames if len(f)], columns))

    def write_summary(self, records: Sequence[RunRecord] | None = None) -> pd.DataFrame:
        """Rewrite summary.csv from the marks (ratios across every run on disk); ``records``: the
        marks, when the caller holds them already."""
        records = self.records() if records is None else records
        summary = add_ratios([r.summary for r in records], {r.key.settings: r.point for r in records})
        write_csv(self.path / SUMMARY_CSV, summary)
        return summary

    # -- the folder as a whole -----------------------------------------------------------------
    def read(self) -> Results:
        """run.json, the marks and every table, built from the per-run files alone (``meta.done``
        too: the planned runs whose marks are on disk)."""
        meta = self.read_meta()
        records = self.records()
        on_disk = {r.key for r in records}
        meta.done = [k for k in meta.planned if k in on_disk]
        self._base_rows = {
            (r.key.scenario, r.key.settings): r.summary
            for r in records
            if r.key.solver == RATIO_BASE
        }
        steps, iters, rows = [], [], []
        for r in records:
            s, i = self.run_tables(r)
            steps.append(s)
            if len(i):
                iters.append(i)
            rows.append(_summarize(s, r))
        return Results(
            path=self.path,
            meta=meta,
            records=records,
            steps=_concat(steps, _step_union(records)),
            iterations=_concat(iters, ITERATION_COLUMNS),
            summary=add_ratios(rows, {r.key.settings: r.point for r in records}),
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
                keys = set(
                    map(
                        RunKey._make,
                        read_table(f, KEY_COLUMNS)[KEY_COLUMNS].itertuples(index=False, name=None),
                    )
                )
            except ResultsError:
                out.append(f"{name} is unreadable")
                continue
            if keys != expected:
                out.append(f"{name} does not list the same runs as {RUNS_DIR}/")
        return out

    def rebuild(self, res: Results | None = None) -> pd.DataFrame:
        """Rewrite steps.csv, iterations.csv and summary.csv from ``runs/`` alone (after a kill an
        append may be torn: ``--resume`` starts here); returns the summary. ``res``: the folder as
        :meth:`read` returned it, when the caller read it already."""
        res = self.read() if res is None else res
        write_csv(self.path / STEPS_CSV, res.steps)
        write_csv(self.path / ITERATIONS_CSV, res.iterations)
        write_csv(self.path / SUMMARY_CSV, res.summary)
        return res.summary


def _reason(e: BaseException) -> str:
    if isinstance(e, OSError) and e.strerror:
        return e.strerror
    return str(e).splitlines()[0] if str(e) else type(e).__name__


def _summarize(steps: pd.DataFrame, r: RunRecord) -> dict[str, Any]:
    """The summary row of run ``r`` (its mark) from its steps."""
    args = (r.key, r.build_time_s, r.run_status, r.call_cost_s, r.timing, r.signals.tracked)
    return summarize_run(steps, *args, r.tracking.settle_s)


def _header(path: Path) -> str:
    with open(path, encoding="utf-8") as f:
        return f.readline().rstrip("\n")


def _step_union(records: Sequence[RunRecord]) -> list[str]:
    """The step table's columns for runs of these models (the robot's when there are none)."""
    if not records:
        return STEP_COLUMNS
    cols: list[str] = step_columns((), ())
    for r in records:
        cols = union_step_columns(cols, r.signals.states, r.signals.inputs, r.signals.limits)
    return cols


def _concat(frames: list[pd.DataFrame], columns: Sequence[str]) -> pd.DataFrame:
    if not frames:
        return pd.DataFrame(columns=list(columns))
    out = pd.concat(frames, ignore_index=True)
    for c in KEY_COLUMNS:
        out[c] = out[c].astype(str)
    return out[list(columns)]
