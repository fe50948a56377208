"""Work-precision, the verdict at equal accuracy and performance profiles, computed from the steps.

A precision sweep runs every solver on the states recorded from one closed loop (*replay*: step k
is the same problem for every solver) at each rung of its own accuracy knob, and in closed loop for
tracking. This package reads those rows as :func:`precision_steps` lays them out and computes, with
pandas and scipy's isotonic regression (no matplotlib, no solver):

- :mod:`~benchmarks.report.precision.steps`: :func:`precision_steps`, the rows with their study,
  rung and replay source, and the rules (:func:`step_subopt`, :func:`quantile`);
- :mod:`~benchmarks.report.precision.setups`: :func:`work_precision`, per setup, median and p95
  time per step against median and p95 suboptimality, and the failure rate;
  :func:`closed_loop_points`, per setup, RMS position tracking against median time;
- :mod:`~benchmarks.report.precision.fit`: :func:`monotone_fit`, :func:`equal_accuracy` and
  :func:`fastest_at`, a solver's time fitted monotone in accuracy over its setups, a peer's fitted
  time over RCPROP's at RCPROP's own median suboptimality, and the fastest setup at an accuracy
  level by the same fit;
- :mod:`~benchmarks.report.precision.profiles`: :func:`profile_ratios` and :func:`profile_curve`,
  performance profiles (Dolan and Moré, 2002).

The rules, stated once here and in the report: a failed step counts as infinitely suboptimal
(:data:`FAILED_SUBOPT`), so a p95 shows failures; a suboptimality below :data:`PRECISION_FLOOR`,
or negative (the reference itself is only that accurate), counts and is drawn as that floor. Time
statistics take every step, failed ones included, with the time they took; where summary.csv has
a run's median time and its interval (the repeated timing), they are taken from there.
"""

from benchmarks.report.precision.fit import (
    ACCURACY_LEVELS,
    BASE_SOLVER,
    AtAccuracy,
    EqualAccuracy,
    at_accuracy,
    equal_accuracy,
    fastest_at,
    monotone_fit,
    with_fit,
)
from benchmarks.report.precision.profiles import PROFILE_THRESHOLD, profile_curve, profile_ratios
from benchmarks.report.precision.setups import (
    SUMMARY_TIMES,
    closed_loop_points,
    one_study,
    studies,
    work_precision,
)
from benchmarks.report.precision.steps import (
    CLOSED_LOOP,
    DEFAULT_SETUP,
    FAILED_SUBOPT,
    PRECISION_COLUMNS,
    PRECISION_FLOOR,
    REPLAY,
    REPLAY_KEY,
    SETUP_KEY,
    STUDY_KEY,
    SUBOPT_KEY,
    Label,
    has_replay,
    label_of,
    precision_steps,
    quantile,
    step_subopt,
)

__all__ = [
    "ACCURACY_LEVELS",
    "BASE_SOLVER",
    "CLOSED_LOOP",
    "DEFAULT_SETUP",
    "FAILED_SUBOPT",
    "PRECISION_COLUMNS",
    "PRECISION_FLOOR",
    "PROFILE_THRESHOLD",
    "REPLAY",
    "REPLAY_KEY",
    "SETUP_KEY",
    "STUDY_KEY",
    "SUBOPT_KEY",
    "SUMMARY_TIMES",
    "AtAccuracy",
    "EqualAccuracy",
    "Label",
    "at_accuracy",
    "closed_loop_points",
    "equal_accuracy",
    "fastest_at",
    "has_replay",
    "monotone_fit",
    "one_study",
    "label_of",
    "precision_steps",
    "profile_curve",
    "profile_ratios",
    "quantile",
    "step_subopt",
    "studies",
    "with_fit",
    "work_precision",
]
