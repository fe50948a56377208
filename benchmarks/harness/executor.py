"""The one executor of a sweep: every run of a plan, in order, into one results folder.

``nmpcbench run`` and ``nmpcbench measure`` both come here. For each (scenario, settings, solver)
run the executor builds (once per problem) the shared CasADi problem and the tight reference, runs
the closed loop, optionally a ``--trace`` pass, and hands the finished run to the results store; it
is also the one writer of ``run.json`` and the one place that records machine, versions and the
paper's open points. BLAS/OpenMP pools are held at one thread for the whole sweep.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import sys
import time
from collections.abc import Callable
from typing import Any

from benchmarks.harness.choices import CHOICES, TIMING
from benchmarks.harness.closed_loop import merge_trace, run_closed_loop
from benchmarks.harness.plan import RunSpec
from benchmarks.harness.reference import Reference, ReferencePool, References
from benchmarks.store import Results, ResultsFolder, RunKey, RunMeta, RunRecord
from benchmarks.store.provenance import (
    blas_info,
    fingerprint_difference,
    fingerprint_digest,
    invocation_fingerprint,
    machine,
    run_fingerprint,
)
from scenarios.references import is_file_reference
from solvers.errors import ConfigError, ResultsError
from solvers.problem import OCP, ProblemSpec
from solvers.registry import non_default, solver_class

REFERENCE_OFF = "off in this folder"


def now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def check_resume(
    folder: ResultsFolder,
    meta: RunMeta,
    records: list[RunRecord],
    plan: list[RunKey],
    fps: dict[RunKey, dict[str, Any]],
) -> None:
    """Raise ResultsError unless ``folder`` planned exactly ``plan`` and each of its finished runs
    has the fingerprint ``fps`` gives it now (a ratio must never mix two commits or machines)."""
    if plan != meta.planned:
        theirs, ours = set(meta.planned), set(plan)
        extra = [k for k in plan if k not in theirs]
        lacking = [k for k in meta.planned if k not in ours]
        if extra:
            what = f"{_runs(len(extra))} not in {folder.path}'s plan (first: {extra[0]})"
        elif lacking:
            what = f"it lacks {_runs(len(lacking))} of {folder.path}'s plan (first: {lacking[0]})"
        else:
            what = f"the runs of {folder.path}'s plan in another order"
        raise ResultsError(f"--resume with another plan: {what}")
    for rec in records:
        where = folder.runs / f"{rec.id}.json"
        if rec.key not in fps:
            raise ResultsError(f"{where}: {rec.key} is not in {folder.path}'s plan")
        if not rec.fingerprint:
            raise ResultsError(f"{where}: malformed run mark (no fingerprint)")
        diff = fingerprint_difference(rec.fingerprint, fps[rec.key])
        if diff:
            raise ResultsError(
                f"--resume of {folder.path}: {rec.key}: {diff} (its finished runs would mix with "
                "runs of another setup; resume with what they ran, or start a new folder)"
            )


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def solvers_meta(runs: list[RunSpec], natives: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """run.json's ``solvers``: per solver its defaults, notes, options per settings, what differs
    from the defaults, and the native options handed to the library."""
    out: dict[str, Any] = {}
    for r in runs:
        cls = solver_class(r.solver)
        entry = out.setdefault(
            r.solver,
            {
                "defaults": dict(cls.DEFAULTS),
                "notes": cls.NOTES,
                "options": {},
                "non_default": {},
                "native": {},
            },
        )
        entry["options"][r.settings] = r.options
        nd = non_default(r.solver, r.options)
        if nd:
            entry["non_default"][r.settings] = nd
        if r.solver in natives:
            entry["native"] = natives[r.solver]
    return out


class Executor:
    """Runs plans into results folders, sharing built problems and references between them.

    Args:
        reference: solve every step again with the tight IPOPT reference (scenarios may turn it
            off with ``suboptimality = false``).
        jobs: worker processes for the reference solves (1: in this process).
        trace: after each run, a separate pass that times every solver iteration.
        progress: draw a progress bar on stderr.
    """

    def __init__(
        self, *, reference: bool = True, jobs: int = 1, trace: bool = False, progress: bool = False
    ) -> None:
        self.reference, self.jobs, self.trace, self.progress = reference, jobs, trace, progress
        self._use_reference = reference
        self._ocps: dict[ProblemSpec, tuple[OCP, float]] = {}
        self._refs: dict[ProblemSpec, References] = {}
        self._pool: ReferencePool | None = None
        self.summary: Any = None  # summary.csv of the last folder run, as written

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    # -- run.json ------------------------------------------------------------------------------
    def _fingerprint(self, r: RunSpec, shared: dict[str, Any]) -> dict[str, Any]:
        """What ``r`` solves here and now (:data:`benchmarks.store.schema.RUN_FINGERPRINT_KEYS`)."""
        sc = r.scenario
        ref = sc.reference if is_file_reference(sc.reference) else None
        try:
            return run_fingerprint(
                sc.as_dict(), r.options, ref, self._use_reference and sc.suboptimality, shared
            )
        except OSError as e:
            raise ConfigError(f"reference file {ref}: cannot read: {e.strerror or e}") from None

    def _meta(
        self,
        meta: RunMeta,
        runs: list[RunSpec],
        command: list[str] | None,
        records: list[RunRecord],
        fps: dict[RunKey, dict[str, Any]],
        shared: dict[str, Any],
    ) -> RunMeta:
        started = now()
        for r in runs:
            meta.scenarios.setdefault(r.scenario.name, {})[r.settings] = r.scenario.as_dict()
        done = {rec.key for rec in records}
        meta.planned = [r.key for r in runs]
        meta.done = [k for k in meta.planned if k in done]
        meta.choices = CHOICES
        meta.timing = dict(TIMING)
        if not self._use_reference:
            meta.timing["suboptimality"] = REFERENCE_OFF
        meta.machine = machine()
        meta.packages, meta.git_commit = shared["packages"], shared["git_commit"]
        meta.finished, meta.complete = None, False
        meta.solvers = solvers_meta(runs, {rec.key.solver: rec.native_options for rec in records})
        meta.fingerprints = {str(k): fingerprint_digest(fp) for k, fp in fps.items()}
        meta.invocations.append({"command": command, "started": started, "finished": None})
        return meta

    # -- the sweep -----------------------------------------------------------------------------
    def run(
        self,
        runs: list[RunSpec],
        folder: ResultsFolder,
        *,
        command: list[str] | None = None,
        resume: bool = False,
        reference: bool | None = None,
    ) -> RunMeta:
        """Run every run of ``runs`` not yet finished in ``folder``; returns the final run.json.

        The folder's lock is held throughout (another writer: ResultsError before anything is
        written). With ``resume`` the folder must have planned exactly ``runs``, and every finished
        run must have the fingerprint the same run would have now; otherwise ResultsError, and
        nothing is written. ``reference`` overrides the executor's own setting for this folder (a
        timing repeat).
        """
        self._use_reference = self.reference if reference is None else reference
        folder.acquire()
        try:
            return self._run_locked(runs, folder, command, resume)
        finally:
            folder.release()

    def _run_locked(
        self, runs: list[RunSpec], folder: ResultsFolder, command: list[str] | None, resume: bool
    ) -> RunMeta:
        from threadpoolctl import threadpool_limits

        shared = invocation_fingerprint()
        fps = {r.key: self._fingerprint(r, shared) for r in runs}
        res: Results | None = None
        if resume:
            res = folder.read()  # run.json, every mark and per-run table: one error naming a file
            check_resume(folder, res.meta, res.records, [r.key for r in runs], fps)
            meta, records = res.meta, list(res.records)
        else:
            if not folder.is_empty():
                raise ResultsError(
                    f"{folder.path} exists and is not empty: use --resume, or another folder"
                )
            meta, records = RunMeta(command=command, started=now()), []
        meta = self._meta(meta, runs, command, records, fps, shared)
        folder.write_meta(meta)
        done = set(meta.done)
        todo = [r for r in runs if r.key not in done]
        if resume:
            folder.rebuild(res)  # the tables again from runs/ alone: a kill may have torn an append
            print(
                f"resuming {folder.path}: {len(runs) - len(todo)} of {len(runs)} runs already done",
                file=sys.stderr,
            )
        natives = {rec.key.solver: rec.native_options for rec in records}
        finished = False
        try:
            with threadpool_limits(limits=1):
                meta.timing_blas = blas_info()
                self._run_all(todo, folder, records, fps, natives)
            finished = True
        finally:  # run.json and summary.csv once per invocation, never per run
            meta.done = [k for k in meta.planned if k in {rec.key for rec in records}]
            meta.solvers = solvers_meta(runs, natives)
            if finished:
                meta.finished = now()
                meta.invocations[-1]["finished"] = meta.finished
                meta.complete = len(meta.done) == len(meta.planned)
                folder.write_meta(meta)
                self.summary = folder.write_summary(records)
            else:  # interrupted or failed: best effort, the marks stay the truth
                with contextlib.suppress(OSError):
                    folder.write_meta(meta)
                    folder.write_summary(records)
        return meta

    def _problem(self, spec: ProblemSpec) -> tuple[OCP, float]:
        if spec not in self._ocps:
            t0 = time.perf_counter()
            self._ocps[spec] = (OCP(spec), time.perf_counter() - t0)
        return self._ocps[spec]

    def _reference(self, r: RunSpec, spec: ProblemSpec, ocp: OCP) -> References | None:
        if not (self._use_reference and r.scenario.suboptimality):
            return None
        if spec not in self._refs:
            self._refs[spec] = self._pool.reference(spec) if self._pool else Reference(ocp)
        return self._refs[spec]

    def _run_all(
        self,
        todo: list[RunSpec],
        folder: ResultsFolder,
        records: list[RunRecord],
        fps: dict[RunKey, dict[str, Any]],
        natives: dict[str, dict[str, Any]],
    ) -> None:
        """Run ``todo`` in order, appending each finished run's mark to ``records``."""
        from tqdm import tqdm

        if self.jobs > 1 and self._use_reference and any(r.scenario.suboptimality for r in todo):
            if self._pool is None:  # started before the first timed step, never during one
                self._pool = ReferencePool(self.jobs)
        total = sum(r.scenario.n_steps for r in todo)
        bar = tqdm(
            total=total,
            unit="step",
            disable=not self.progress or total == 0,
            file=sys.stderr,
            dynamic_ncols=True,
            mininterval=0.5,
        )
        index0 = len(records)
        try:
            for i, r in enumerate(todo):
                records.append(
                    self._one(
                        r,
                        index0 + i,
                        folder,
                        bar.update,
                        bar.set_description,
                        tqdm.write,
                        natives,
                        fps[r.key],
                    )
                )
        finally:
            bar.close()

    def _one(
        self,
        r: RunSpec,
        index: int,
        folder: ResultsFolder,
        on_step: Callable[..., Any],
        describe: Callable[[str], Any],
        warn: Callable[..., Any],
        natives: dict[str, dict[str, Any]],
        fingerprint: dict[str, Any],
    ) -> RunRecord:
        label = f"{r.scenario.name} {r.settings} {r.solver}"
        describe(label)
        spec = r.scenario.problem(r.solver)
        ocp, problem_build_s = self._problem(spec)
        out = run_closed_loop(
            r.scenario, r.solver, r.settings, ocp, self._reference(r, spec, ocp), on_step=on_step
        )
        natives[r.solver] = out.native_options
        if out.run_status != "done":
            warn(f"nmpcbench: warning: {r.key}: {out.run_status}", file=sys.stderr)
        if self.trace and out.run_status == "done":
            describe(f"{label} (trace)")
            traced = run_closed_loop(r.scenario, r.solver, r.settings, ocp, None, traced=True)
            out.iterations = merge_trace(out.iterations, traced.iterations)
        return folder.write_run(
            r.key,
            index,
            out.steps,
            out.iterations,
            run_status=out.run_status,
            build_time_s=out.build_time_s,
            problem_build_s=problem_build_s,
            options=out.options,
            native_options=out.native_options,
            fingerprint=fingerprint,
        )
