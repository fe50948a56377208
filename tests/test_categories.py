"""Every closed-loop step in exactly one category (``STEP_CATEGORIES`` in
``benchmarks/store/schema.py``), the summary's counts of them summing to its steps in every row,
and the store refusing to write a run whose steps do not.

The runs are the committed ``results-small`` IPOPT run (20 steps of ``eight``) with the statuses of
the outcomes the committed reports hold: IPOPT's ``Solved_To_Acceptable_Level`` (12 of its 714
steps on ``eight_heading``), and Gauss-Newton at ``tol = 1e-10`` on ``eight_constrained``, whose
480 steps were 472 converged, 7 budget-exhausted and 1 stalled (its line search found no acceptable
point at max|g| = 1.9e-10, rounding level, at step 241).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.store import ResultsFolder, RunKey, RunMeta, SweepPoint, schema
from benchmarks.store.schema import CATEGORY_COLUMNS, STEP_CATEGORIES
from solvers.base import Status
from solvers.errors import ResultsError

#: Each run's statuses, step by step (20 steps each).
RUNS = {
    "ipopt": ["converged"] * 17 + ["acceptable"] * 3,
    "gauss_newton": ["converged"] * 17 + ["budget_exhausted"] * 2 + ["stalled"],
    "rcprop": ["budget_exhausted"] * 19 + ["error"],
    "sqp": [s.value for s in Status] * 2 + ["converged"] * 4,  # every status of solvers/base.py
}


def _category(status: str) -> str:
    (found,) = [c for c, statuses in STEP_CATEGORIES.items() if status in statuses]
    return found


def _steps(small_results: Path, solver: str, statuses: list[str]) -> pd.DataFrame:
    (path,) = (small_results / schema.RUNS_DIR).glob("*-ipopt-*.steps.csv")
    d = pd.read_csv(path, dtype={c: str for c in schema.KEY_COLUMNS})
    assert len(d) == len(statuses)
    d["solver"] = solver
    d["status"] = statuses
    d["success"] = [Status(s).usable for s in statuses]
    d["converged"] = [s == Status.CONVERGED.value for s in statuses]
    return d


def _write(folder: ResultsFolder, index: int, steps: pd.DataFrame) -> None:
    key = RunKey(str(steps["scenario"].iloc[0]), "default", str(steps["solver"].iloc[0]))
    empty = pd.DataFrame(columns=schema.ITERATION_COLUMNS)
    folder.write_run(
        key, index, steps, empty, point=SweepPoint(), run_status="done", build_time_s=0.0
    )


def test_every_status_is_in_exactly_one_category() -> None:
    named = Counter(s for statuses in STEP_CATEGORIES.values() for s in statuses)
    assert named == Counter(s.value for s in Status)  # each status once, none left out
    assert list(CATEGORY_COLUMNS) == list(STEP_CATEGORIES)
    # the failed category is exactly the statuses whose input the plant never gets
    assert set(STEP_CATEGORIES["failed"]) == {s.value for s in Status if not s.usable}
    # IPOPT's acceptable level is a category of its own, neither converged nor failed
    assert _category("acceptable") == "acceptable"


def test_the_category_counts_sum_to_the_steps_in_every_row(small_results, tmp_path) -> None:
    folder = ResultsFolder(tmp_path / "out")
    planned = [RunKey("eight", "default", solver) for solver in RUNS]
    folder.write_meta(RunMeta(command=None, started="2026-01-01T00:00:00Z", planned=planned))
    for i, (solver, statuses) in enumerate(RUNS.items()):
        _write(folder, i, _steps(small_results, solver, statuses))
    written = pd.read_csv(folder.path / schema.SUMMARY_CSV).set_index("solver")
    marks = {r.key.solver: r.summary for r in folder.records()}
    read = folder.read().summary.set_index("solver")
    for solver, statuses in RUNS.items():
        want = Counter(_category(s) for s in statuses)
        for row in (written.loc[solver], marks[solver], read.loc[solver]):
            counts = {c: int(row[col]) for c, col in CATEGORY_COLUMNS.items()}
            assert sum(counts.values()) == row["steps"] == len(statuses)
            assert counts == {c: want.get(c, 0) for c in STEP_CATEGORIES}
    assert read.loc["ipopt", "acceptable_steps"] == 3
    assert read.loc["gauss_newton", ["budget_exhausted_steps", "stalled_steps"]].tolist() == [2, 1]
    assert read.loc["rcprop", "failures"] == 1


@pytest.mark.parametrize(
    "change,message",
    [
        ({"status": "ok"}, r"1 of its 20 steps are in no category \(status ok"),
        ({"success": True, "status": "error"}, "0 steps without a usable input, but 1"),
    ],
    ids=["unknown-status", "failed-but-usable"],
)
def test_a_run_whose_counts_do_not_sum_is_refused_before_anything_is_written(
    small_results, tmp_path, change, message
) -> None:
    d = _steps(small_results, "ipopt", RUNS["ipopt"])
    for col, value in change.items():
        d.loc[5, col] = value
    folder = ResultsFolder(tmp_path / "out")
    with pytest.raises(ResultsError, match=message):
        _write(folder, 0, d)
    assert not folder.runs.exists() and not (folder.path / schema.SUMMARY_CSV).exists()
