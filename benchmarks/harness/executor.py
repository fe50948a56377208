"""The one executor of a sweep: every run of a plan, group by group, into one results folder.

``nmpcbench run`` and ``nmpcbench measure`` both come here. The plan is cut into groups
(:class:`~benchmarks.harness.groups.RunGroup`): one scenario and base settings with all of its solver
runs, timed side by side in one process, so that a ratio never mixes two processes or machines.
The :class:`~benchmarks.harness.groups.GroupRunner` builds (once per problem) the shared CasADi
problem and the tight reference, times the group's closed loops and re-solves
(:mod:`benchmarks.harness.timing`; in this process, groups take turns round by round) and
optionally runs a ``--trace`` pass; when a group has ended, the executor hands its finished runs to
the results store (a group killed half-way leaves nothing of itself). Groups run
in this process, or on Dask workers (:mod:`benchmarks.harness.cluster`, imported only then); in
both cases only this process writes the folder. The executor is also the one writer of
``run.json`` and the one place that records machine, versions and the paper's open points.
BLAS/OpenMP pools are held at one thread for the whole sweep (on each worker, for each group).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import sys
from typing import TYPE_CHECKING, Any

from benchmarks.harness.choices import CHOICES, TIMING
from benchmarks.harness.groups import IN_PROCESS, GroupOutput, GroupRunner, RunGroup, plan_groups
from benchmarks.harness.optimum import OptimumPool, wants_workers
from benchmarks.harness.plan import RunSpec
from benchmarks.harness.timing import TimingPlan
from benchmarks.store import Results, ResultsFolder, RunKey, RunMeta, RunRecord, SweepPoint
from benchmarks.store.meta import Signals, Tracking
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
from solvers.registry import non_default, solver_class

if TYPE_CHECKING:
    from benchmarks.harness.cluster import Cluster

REFERENCE_OFF = "off in this folder"


def now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def check_resume(
    folder: ResultsFolder,
    meta: RunMeta,
    records: list[RunRecord],
    plan: list[RunKey],
    fps: dict[RunKey, dict[str, Any]],
    points: dict[str, SweepPoint],
) -> None:
    """Raise ResultsError unless ``folder`` planned exactly ``plan`` at the sweep points ``points``
    (by settings label) and each of its finished runs ran at its point and has the fingerprint
    ``fps`` gives it now (a ratio must never mix two commits or machines). Points compare as the
    folder holds them (:meth:`~benchmarks.store.keys.SweepPoint.recorded`)."""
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
    for settings, point in points.items():
        theirs = meta.points.get(settings)
        if theirs is None or theirs != point.recorded():
            had = "no point" if theirs is None else f"the point {json.dumps(theirs.to_json())}"
            raise ResultsError(
                f"--resume with another plan: settings {settings} are the point "
                f"{json.dumps(point.to_json())} here and {had} in {folder.path}'s run.json"
            )
    for rec in records:
        where = folder.runs / f"{rec.id}.json"
        if rec.key not in fps:
            raise ResultsError(f"{where}: {rec.key} is not in {folder.path}'s plan")
        if rec.point != points[rec.key.settings].recorded():
            raise ResultsError(
                f"{where}: {rec.key} ran at the point {json.dumps(rec.point.to_json())}, the "
                f"plan's is {json.dumps(points[rec.key.settings].to_json())}"
            )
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


def solvers_meta(runs: list[RunSpec], natives: dict[RunKey, dict[str, Any]]) -> dict[str, Any]:
    """run.json's ``solvers``: per solver its defaults, notes, options per settings, what differs
    from the defaults, and the native options handed to the library: ``native`` those of its first
    finished run, ``native_by_settings`` those of any settings whose native options differ (fatrop's
    per-constraint flags follow the horizon)."""
    out: dict[str, Any] = {}
    first: set[str] = set()  # solvers whose first finished run gave ``native``
    for r in runs:
        info = solver_class(r.solver).info
        entry = out.setdefault(
            r.solver,
            {
                "defaults": info.defaults,
                "notes": info.notes,
                "timed_region": info.timed_region,
                "options": {},
                "non_default": {},
                "native": {},
                "native_by_settings": {},
            },
        )
        entry["options"][r.settings] = r.options
        nd = non_default(r.solver, r.options)
        if nd:
            entry["non_default"][r.settings] = nd
        if r.key in natives:
            if r.solver not in first:
                first.add(r.solver)
                entry["native"] = natives[r.key]
            elif natives[r.key] != entry["native"]:
                entry["native_by_settings"][r.settings] = natives[r.key]
    return out


class Executor:
    """Runs plans into results folders, sharing built problems and references between them.

    Args:
        reference: solve every step again with the tight reference (scenarios may turn it off
            with ``suboptimality = false``).
        jobs: worker processes for the reference solves in this process (1: in this process;
            None: one per core if the plan holds a problem whose reference solves take
            milliseconds, :func:`~benchmarks.harness.optimum.wants_workers`, else 1; on a
            cluster each worker solves its groups' references itself).
        trace: after each run, a separate pass that times every solver iteration.
        progress: draw a progress bar on stderr.
        rotate: group ``i`` lists its solvers starting at the ``i mod n``-th (:func:`plan_groups`),
            the order its blocks rotate from (:mod:`benchmarks.harness.timing`).
        cluster: run the groups on these Dask workers (None: in this process).
        timing: how each group's runs are timed (rounds, block; default :class:`TimingPlan`).
    """

    def __init__(
        self,
        *,
        reference: bool = True,
        jobs: int | None = 1,
        trace: bool = False,
        progress: bool = False,
        rotate: bool = False,
        cluster: Cluster | None = None,
        timing: TimingPlan | None = None,
    ) -> None:
        self.reference, self.jobs, self.trace, self.progress = reference, jobs, trace, progress
        self.rotate, self.cluster = rotate, cluster
        self.timing = timing if timing is not None else TimingPlan()
        self._use_reference = reference
        self._runner = GroupRunner(timing=self.timing)
        self.summary: Any = None  # summary.csv of the last folder run, as written
        self.group_times: list[float] = []  # each group's own time, where it ran (last folder run)

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self._runner.close()

    # -- run.json ------------------------------------------------------------------------------
    def _fingerprint(self, r: RunSpec, shared: dict[str, Any]) -> dict[str, Any]:
        """What ``r`` solves here and now (:data:`benchmarks.store.schema.RUN_FINGERPRINT_KEYS`)."""
        sc = r.scenario
        ref = sc.reference if is_file_reference(sc.reference) else None
        try:
            fp = run_fingerprint(
                sc.as_dict(), r.options, ref, self._use_reference and sc.suboptimality, shared
            )
            fp["timing"] = {"rounds": self.timing.rounds, "block": self.timing.block}
            return fp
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
            meta.points[r.settings] = r.point
        done = {rec.key for rec in records}
        meta.planned = [r.key for r in runs]
        meta.done = [k for k in meta.planned if k in done]
        meta.choices = CHOICES
        meta.timing = dict(TIMING) | self.timing.describe()
        if not self._use_reference:
            meta.timing["suboptimality"] = REFERENCE_OFF
        meta.machine = machine()
        meta.packages, meta.git_commit = shared["packages"], shared["git_commit"]
        meta.finished, meta.complete = None, False
        meta.solvers = solvers_meta(runs, {rec.key.solver: rec.native_options for rec in records})
        meta.fingerprints = {str(k): fingerprint_digest(fp) for k, fp in fps.items()}
        engine = self.cluster.name if self.cluster is not None else IN_PROCESS
        meta.invocations.append(
            {"command": command, "started": started, "finished": None, "engine": engine}
        )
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
            points = {r.settings: r.point for r in runs}
            check_resume(folder, res.meta, res.records, [r.key for r in runs], fps, points)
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
        # a group is what is left of it: all of it, or (the command killed while it wrote the group's
        # runs) the runs whose marks it had not written yet
        todo = [
            RunGroup(u.index, left)
            for u in plan_groups(runs, rotate=self.rotate)
            if (left := tuple(r for r in u.runs if r.key not in done))
        ]
        position = {r.key: i for i, r in enumerate(runs)}  # a mark's index: its place in the plan
        if resume:
            folder.rebuild(res)  # the tables again from runs/ alone: a kill may have torn an append
            n_todo = sum(len(u.runs) for u in todo)
            print(
                f"resuming {folder.path}: {len(runs) - n_todo} of {len(runs)} runs already done",
                file=sys.stderr,
            )
        natives = {rec.key: rec.native_options for rec in records}
        finished = False
        try:
            with threadpool_limits(limits=1):
                meta.timing_blas = blas_info()
                marks = {r.key: r.mark() for r in runs}
                self._run_all(todo, folder, records, fps, natives, position, marks)
            finished = True
        finally:  # run.json and summary.csv once per invocation, never per run
            meta.done = [k for k in meta.planned if k in {rec.key for rec in records}]
            meta.solvers = solvers_meta(runs, natives)
            if finished:
                meta.finished = now()
                meta.invocations[-1]["finished"] = meta.finished
                meta.complete = len(meta.done) == len(meta.planned)
                folder.write_meta(meta)
                self.summary = folder.write_summary(sorted(records, key=lambda r: r.index))
            else:  # interrupted or failed: best effort, the marks stay the truth
                with contextlib.suppress(OSError):
                    folder.write_meta(meta)
                    folder.write_summary(sorted(records, key=lambda r: r.index))
        return meta

    def _run_all(
        self,
        todo: list[RunGroup],
        folder: ResultsFolder,
        records: list[RunRecord],
        fps: dict[RunKey, dict[str, Any]],
        natives: dict[RunKey, dict[str, Any]],
        position: dict[RunKey, int],
        marks: dict[RunKey, tuple[Signals, Tracking]],
    ) -> None:
        """Run the groups ``todo``, writing each one's runs as it ends (a group killed half-way
        leaves nothing of itself), appending their marks to ``records``."""
        from tqdm import tqdm

        def write(out: GroupOutput) -> None:
            for done in sorted(out.runs, key=lambda d: position[d.key]):  # base RCPROP run first
                o = done.out
                natives[done.key] = o.native_options
                if o.run_status != "done":
                    tqdm.write(f"nmpcbench: warning: {done.key}: {o.run_status}", file=sys.stderr)
                records.append(
                    folder.write_run(
                        done.key,
                        position[done.key],
                        o.steps,
                        o.iterations,
                        point=done.point,
                        run_status=o.run_status,
                        build_time_s=o.build_time_s,
                        problem_build_s=done.problem_build_s,
                        call_cost_s=o.call_cost_s,
                        options=o.options,
                        native_options=o.native_options,
                        fingerprint=fps[done.key],
                        where=out.where,
                        timing=done.timing,
                        signals=marks[done.key][0],
                        tracking=marks[done.key][1],
                    )
                )

        if self.cluster is not None:
            self.group_times = self.cluster.run_groups(
                todo,
                write,
                reference=self._use_reference,
                trace=self.trace,
                progress=self.progress,
                timing=self.timing,
            )
            return
        referenced = [r for u in todo for r in u.runs if r.scenario.suboptimality]
        jobs = self.jobs
        if jobs is None:  # workers cost seconds to start: only where reference solves are slow
            slow = any(wants_workers(r.scenario.problem(r.solver)) for r in referenced)
            jobs = (os.cpu_count() or 1) if slow else 1
        if jobs > 1 and self._use_reference and self._runner.pool is None and referenced:
            self._runner.pool = OptimumPool(jobs)  # before the first timed step
        total = sum(r.scenario.n_steps for u in todo for r in u.runs) * self.timing.rounds
        bar = tqdm(
            total=total,
            unit="step",
            disable=not self.progress or total == 0,
            file=sys.stderr,
            dynamic_ncols=True,
            mininterval=0.5,
        )
        self.group_times = []
        try:
            outs = self._runner.run_groups(
                todo,
                reference=self._use_reference,
                trace=self.trace,
                on_step=bar.update,
                describe=bar.set_description,
            )
            for k, out in enumerate(outs):
                bar.set_postfix_str(f"group {k + 1}/{len(todo)} done", refresh=False)
                self.group_times.append(out.elapsed_s)
                write(out)
        finally:
            bar.close()

