"""Column names and file names of a results folder: the contract between runner, report and check.

A results folder (``--out DIR``) holds:

- ``run.json``        what was run, with what, on which machine (see :data:`RUN_JSON_KEYS`);
- ``steps.csv``       one row per scenario x settings x solver x closed-loop step (:data:`STEP_COLUMNS`);
- ``iterations.csv``  one row per solver iteration where the backend exposes it (:data:`ITERATION_COLUMNS`);
- ``summary.csv``     one row per scenario x settings x solver (:data:`SUMMARY_COLUMNS`);
- ``runs/``           one file set per finished (scenario, settings, solver) run: the truth, from
                      which every reader builds the three tables above (:mod:`benchmarks.store.folder`),
                      its mark ``<id>.json`` holding :data:`RUN_MARK_KEYS`;
- ``.lock``           held (flock) by the one process writing the folder; readers ignore it.

Every JSON file is strict JSON: a number that is not finite (NaN, infinity) is written as ``null``.
"""

from __future__ import annotations

from collections.abc import Sequence

#: The version of the format this code writes and reads: a folder of another version is refused
#: (:mod:`benchmarks.store.meta`); raised whenever a file's contents change meaning.
SCHEMA_VERSION = 7

RUN_JSON = "run.json"
STEPS_CSV = "steps.csv"
ITERATIONS_CSV = "iterations.csv"
SUMMARY_CSV = "summary.csv"
RUNS_DIR = "runs"
LOCK_FILE = ".lock"

KEY_COLUMNS = ["scenario", "settings", "solver"]

#: The robot's (the default model's) states and inputs. A step table's signal columns are its
#: model's own (:func:`step_columns`); a folder holding runs of several models has the union, empty
#: in the rows of a model without that signal.
STATE_COLUMNS = ["x", "y", "theta", "vx", "vy", "omega"]
REF_COLUMNS = [c + "_ref" for c in STATE_COLUMNS]
MEAS_COLUMNS = [c + "_meas" for c in STATE_COLUMNS]
INPUT_COLUMNS = ["ax", "ay", "atheta"]
#: The robot's tracked states, whose RMS errors its summary rows hold.
TRACKED = ["x", "y", "theta"]
#: The robot's groups of limits (eq. 13, each named after its scenario key), whose largest breaches
#: its step and summary rows hold (``solvers/problem/model.py``: ``Model.limit_groups``).
LIMIT_GROUPS = ["vmax", "wmax", "atmax", "anmax"]

#: Per closed-loop step (the robot's columns; :func:`step_columns` for any model). The state's
#: columns (``x .. omega``) are the plant's true state at the step (the RMS errors use it),
#: ``*_ref`` the reference, ``*_meas`` the state the controller measured and solved from (the same
#: unless the scenario adds measurement noise); the inputs (``ax ..``) are those it commanded.
#: ``solve_time_s``: wall time of the solve call (perf_counter_ns around it, the same for every solver),
#: the median of the step's timed solves (:mod:`benchmarks.harness.timing`).
#: ``solver_time_s``: the solver's own reported time where it reports one (else NaN).
#: ``cost``: the shared problem's cost at the returned input, evaluated by the harness.
#: ``reference_cost``/``suboptimality``: tight IPOPT reference (NaN when the check is off).
#: ``grad_inf``: max |dJ/du| of the shared problem at the returned input (NaN for hard constraints).
#: ``kkt``: the solver's own final optimality measure (RCPROP: max|g|; IPOPT/SQP: max(inf_pr, inf_du)).
#: ``violation``: whether and how far this step's state and applied input break any limit of the
#: model (box limits and path constraints; eq. 13 for the robot): the largest of the
#: ``violation_<group>`` columns, one per group of limits of the model (the robot's ``vmax`` (m/s),
#: ``wmax`` (rad/s), ``atmax`` (m/s^2), ``anmax`` (rad/s^2)), each the largest breach of a limit of
#: that group in its unit (>= 0; a run's mark records each group's unit, ``signals.limits``). The
#: groups' units differ, so ``violation`` says that a limit was broken, its group by how much.
#: ``active``: how many limits are active at the returned plan (at or beyond their bounds, over its
#: free inputs and predicted states; :func:`benchmarks.harness.step_table.active_limits`);
#: ``active_changed``: whether that set differs from the previous step's, shifted one stage.
#: ``mode``: ``closed_loop`` or ``replay`` (:data:`MODES`).
_STEP_TAIL = [
        "solve_time_s",
        "solver_time_s",
        "iterations",
        "cost",
        "reference_cost",
        "suboptimality",
        "grad_inf",
        "kkt",
        "violation",
        "active",
        "active_changed",
        "success",
        "converged",
        "status",
        "mode",
]


#: The prefix of a step table's column of one group of limits (``violation_<group>``).
VIOLATION_PREFIX = "violation_"


def step_columns(
    states: Sequence[str], inputs: Sequence[str], limits: Sequence[str] = ()
) -> list[str]:
    """The step table's columns for a model of these states, inputs and groups of limits."""
    at = _STEP_TAIL.index("violation") + 1
    tail = _STEP_TAIL[:at] + [VIOLATION_PREFIX + g for g in limits] + _STEP_TAIL[at:]
    return (
        KEY_COLUMNS
        + ["step", "t"]
        + list(states)
        + [c + "_ref" for c in states]
        + list(inputs)
        + [c + "_meas" for c in states]
        + tail
    )


STEP_COLUMNS = step_columns(STATE_COLUMNS, INPUT_COLUMNS, LIMIT_GROUPS)
#: The columns every step table holds, whatever its model.
STEP_FIXED_COLUMNS = step_columns((), ())


def union_step_columns(
    columns: Sequence[str],
    states: Sequence[str],
    inputs: Sequence[str],
    limits: Sequence[str] = (),
):
    """``columns`` (a step table's) with a model's signals and groups of limits added in their
    blocks, in first-seen order: the table of a folder holding runs of several models."""
    have = [c for c in columns if c not in STEP_FIXED_COLUMNS]
    lim = [c[len(VIOLATION_PREFIX) :] for c in have if c.startswith(VIOLATION_PREFIX)]
    lim += [g for g in limits if g not in lim]
    have = [c for c in have if not c.startswith(VIOLATION_PREFIX)]
    st = [c for c in have if not c.endswith(("_ref", "_meas")) and c + "_ref" in have]
    st += [c for c in states if c not in st]
    inp = [c for c in have if not c.endswith(("_ref", "_meas")) and c not in st]
    inp += [c for c in inputs if c not in inp]
    return step_columns(st, inp, lim)

#: ``mode`` of a step row: the solver's own closed loop, or a replay of another solver's recorded
#: states (the scenario's ``replay``), where every solver solves the same problems.
MODES = ("closed_loop", "replay")

#: Per solver iteration (where the backend exposes it). ``measure`` is max|g| for RCPROP/RPROP and
#: max(inf_pr, inf_du) for IPOPT; ``delta_min``/``delta_max`` and ``backtrack`` are RCPROP's step-size
#: range and global backtracks (NaN elsewhere); ``time_s`` is only filled by a ``--trace`` pass.
ITERATION_COLUMNS = KEY_COLUMNS + [
    "step",
    "iteration",
    "cost",
    "measure",
    "delta_min",
    "delta_max",
    "backtrack",
    "time_s",
]

#: The category of a closed-loop step, by its ``status`` (the values of ``Status`` in
#: ``solvers/base.py``): every status is in exactly one, so the categories' counts (the summary's
#: :data:`CATEGORY_COLUMNS`) sum to the run's steps, which the store checks on every run it writes
#: or reads (:func:`benchmarks.store.summary.summarize_run`). ``converged``: the solver's own
#: tolerance met. ``acceptable``: a looser tolerance of the solver's own met instead, a category of
#: its own (IPOPT's ``Solved_To_Acceptable_Level``: its ``acceptable_tol``, 1e-6 by default, met at
#: ``acceptable_iter`` = 15 iterates in a row without reaching ``tol``; fatrop's
#: ``StopAtAcceptablePoint``): not the tolerance asked for, nor a failure. ``budget_exhausted``: the
#: iteration limit reached. ``stalled``: stopped short of the tolerance, no further progress
#: possible (Gauss-Newton's line search without an acceptable point at rounding level, IPOPT's
#: search direction too small). Each of these applies its input. ``failed``: no usable input (the
#: plant gets the previous plan shifted): the solver declared the problem infeasible or failed,
#: returned a non-finite input, or raised.
STEP_CATEGORIES: dict[str, tuple[str, ...]] = {
    "converged": ("converged",),
    "acceptable": ("acceptable",),
    "budget_exhausted": ("budget_exhausted",),
    "stalled": ("stalled",),
    "failed": ("infeasible", "failed", "nonfinite", "error"),
}
#: The summary's count of each category of :data:`STEP_CATEGORIES`.
CATEGORY_COLUMNS: dict[str, str] = {
    "converged": "converged_steps",
    "acceptable": "acceptable_steps",
    "budget_exhausted": "budget_exhausted_steps",
    "stalled": "stalled_steps",
    "failed": "failures",
}

#: ``run_status`` of a run that ran to its end.
RUN_DONE = "done"
#: ``run_status`` of a closed loop whose tracking error passed the scenario's bound
#: (``lost_track``, per state in its unit): it stopped after the first step whose state is beyond
#: it (that step is its last row). A run of any status but :data:`RUN_DONE` is a failed run: the
#: report says so beside its figures and never counts it the best of a comparison. The other
#: statuses say why the run failed: ``aborted: ...`` (the plant state became non-finite),
#: ``build failed: ...``, ``replay failed: ...``, ``failed: ...`` (its group failed on every try).
LOST_TRACK = "lost_track"

#: Per scenario x settings x solver. Times in seconds over every step (failed steps included);
#: ``time_cold_s`` is the first step alone; ratios are this solver's time over RCPROP's in the same
#: scenario and settings of the same run (NaN when RCPROP did not run). Two clocks: ``time_*`` and
#: ``ratio_*`` are the harness's wall time of ``solve()``; ``solver_time_median_s`` the median of the
#: solver's own clock over the steps it timed (CasADi's ``t_wall_total``; NaN for a backend
#: without one), and
#: ``ratio_solver_median`` the ratio on the solvers' own clocks, where a backend without one (the
#: compiled loops, whose timed region is one call of the compiled loop) counts its wall time.
#: ``call_cost_s``: the fixed per-call cost, the median time of a trivial step solved after the loop.
#: The measurement's figures (:data:`TIMING_COLUMNS`, :mod:`benchmarks.harness.timing`):
#: ``time_median_lo_s``/``_hi_s`` the 95% interval of ``time_median_s``, ``ratio_median_lo``/``_hi``
#: that of ``ratio_median`` (paired block bootstrap, :mod:`benchmarks.store.intervals`); ``rounds``
#: the mean timed solves of a step; ``noise_rel`` the run's own noise (the median relative spread of
#: a step's timed solves); ``disturbed_share`` its steps none of whose solves ran between two calm
#: readings of the machine's probe (:mod:`benchmarks.harness.probe`); ``resolve_max_du`` the largest difference of a re-solved step's input
#: from the closed loop's (0: identical).
#: ``steps`` and the category counts :data:`CATEGORY_COLUMNS` (``failures`` the failed steps).
#: ``rms_<state>``: eq. 22's RMS tracking error over every step; ``rms_settled_<state>`` the same
#: over the steps from the scenario's ``settle_s`` on (the start-up transient left out; NaN when no
#: step is that late). ``max_violation``: the largest breach of any limit (the largest of
#: ``violation``), ``max_violation_<group>`` that of each group of limits, in the group's unit.
#: ``run_status``: :data:`RUN_DONE`, :data:`LOST_TRACK`, or why the run failed.
TIMING_COLUMNS = [
    "time_median_lo_s",
    "time_median_hi_s",
    "ratio_median_lo",
    "ratio_median_hi",
    "rounds",
    "noise_rel",
    "disturbed_share",
    "resolve_max_du",
]
_SUMMARY_HEAD = KEY_COLUMNS + [
    "steps",
    "failures",
    "converged_steps",
    "acceptable_steps",
    "budget_exhausted_steps",
    "stalled_steps",
    "time_mean_s",
    "time_median_s",
    "time_p95_s",
    "time_max_s",
    "time_cold_s",
    "time_shgeom_s",
    "ratio_mean",
    "ratio_median",
    "ratio_max",
    "solver_time_median_s",
    "ratio_solver_median",
    "iterations_mean",
]
_SUMMARY_TAIL = [
    "subopt_median",
    "subopt_max",
    "max_violation",
]
_SUMMARY_END = [
    "active_changes",
    "build_time_s",
    "call_cost_s",
    *TIMING_COLUMNS,
    "run_status",
]


#: The prefixes of the summary's columns of a tracked state and of a group of limits.
RMS_PREFIX, SETTLED_PREFIX, MAX_VIOLATION_PREFIX = "rms_", "rms_settled_", "max_violation_"


def summary_columns(tracked: Sequence[str], limits: Sequence[str] = ()) -> list[str]:
    """The summary table's columns: ``rms_<state>`` and ``rms_settled_<state>`` for each tracked
    state and ``max_violation_<group>`` for each group of limits (of every model in it)."""
    return (
        _SUMMARY_HEAD
        + [RMS_PREFIX + s for s in tracked]
        + [SETTLED_PREFIX + s for s in tracked]
        + _SUMMARY_TAIL
        + [MAX_VIOLATION_PREFIX + g for g in limits]
        + _SUMMARY_END
    )


#: Per scenario x settings x solver, for the robot (its tracked states ``x``, ``y``, ``theta``, its
#: groups of limits ``vmax`` .. ``anmax``).
SUMMARY_COLUMNS = summary_columns(TRACKED, LIMIT_GROUPS)

#: Top-level keys of run.json.
RUN_JSON_KEYS = [
    "schema_version",
    "command",  # the command line as typed (list of str)
    "invocations",  # one entry per run/resume: {"command", "started", "finished"}
    "started",
    "finished",  # null while the sweep is unfinished
    "complete",  # true once every planned run is on disk
    "planned",  # [{"scenario", "settings", "solver"}] in sweep order
    "done",  # the subset that finished, as of the end of the last invocation (readers: the marks)
    "scenarios",  # {scenario: {settings: full resolved parameter dict}}
    "points",  # {settings: {key: TOML value}}: the sweep point each settings label was made from
    "solvers",  # {solver: {"options": {...all...}, "non_default": {...}, "notes", "timed_region"}}
    "choices",  # the paper's open points and their values (sampling time, mu, Delta_0, ...)
    "timing",  # timer boundary and hygiene (BLAS threads, gc, cold step)
    "machine",  # cpu, cores, memory_gib, os, python
    "packages",  # {name: version}
    "git_commit",
    "timing_blas",  # the BLAS/OpenMP pools during the timed loops (threadpoolctl)
    "fingerprints",  # {"scenario settings solver": sha256 of that run's RUN_FINGERPRINT_KEYS}
]

#: Keys of a run's mark ``runs/<id>.json`` (:class:`benchmarks.store.meta.RunRecord`).
RUN_MARK_KEYS = [
    "scenario",
    "settings",  # the label of ``point`` (benchmarks.store.keys.SweepPoint.label)
    "solver",
    "point",  # {key: TOML value}: the run's overrides, scenario keys and SOLVER.OPTION keys
    "id",  # its file names' stem (benchmarks.store.folder.run_id)
    "index",  # its place in the plan
    "run_status",  # done, or why it failed
    "build_time_s",
    "problem_build_s",
    "call_cost_s",
    "options",  # the solver's resolved options
    "native_options",  # what was handed to the backend
    "summary",  # its summary.csv row (SUMMARY_COLUMNS; ratios are added across runs)
    "fingerprint",  # RUN_FINGERPRINT_KEYS
    "where",  # host, cpu, worker
    "timing",  # the measurement's figures (TIMING_COLUMNS)
    "signals",  # {"model", "states", "inputs", "tracked", "units", "formulation", "limits"}
    "tracking",  # {"settle_s", "lost_track"}: the scenario's rules its tracking is judged by
]

#: What a run's fingerprint holds (its mark ``runs/<id>.json`` has it whole): ``--resume`` refuses
#: to finish a sweep whose finished runs solved anything else than what the rest would solve now.
RUN_FINGERPRINT_KEYS = [
    "scenario",  # the resolved scenario dict (Scenario.as_dict())
    "options",  # the solver's resolved options
    "reference_sha256",  # of the reference CSV's content when the reference is a file, else null
    "suboptimality",  # whether the tight IPOPT reference ran for this run
    "git_commit",
    "cpu",
    "packages",  # {name: version}
    "timing",  # {"rounds", "block"}: how the run was measured (benchmarks.harness.timing)
]

#: A measurement folder (``nmpcbench measure``) is a results folder with this file beside run.json.
MEASURE_JSON = "measure.json"
