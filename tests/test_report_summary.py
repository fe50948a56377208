"""The report's summary (section 1): which settings it shows, and one row per solver of each."""

from __future__ import annotations

from benchmarks.report.summary_section import summary_settings
from benchmarks.store import SweepPoint


class _Sweep:
    """What summary_settings reads of a run: its settings in order and their sweep points."""

    def __init__(self, points: dict[str, dict]) -> None:
        self.points = {k: SweepPoint(v) for k, v in points.items()}

    def ran_settings(self, scenario: str) -> list[str]:
        return list(self.points)

    def main_settings(self, scenario: str) -> str:
        return next(iter(self.points))

    def point(self, settings: str) -> SweepPoint:
        return self.points[settings]


def test_a_sweep_of_a_scenario_key_gets_a_row_per_value_and_a_study_only_its_own() -> None:
    run = _Sweep(
        {
            "Np=6": {"Np": 6},
            "Np=20": {"Np": 20},
            "Np=100;Nc=50": {"Np": 100, "Nc": 50},
            "Np=6;replay=ipopt": {"Np": 6, "replay": "ipopt"},
            "Np=6;suboptimality=false": {"Np": 6, "suboptimality": False},
            "Np=6;rcprop.I_max=5": {"Np": 6, "rcprop.I_max": 5},
        }
    )
    assert summary_settings(run, "eight") == ["Np=6", "Np=20", "Np=100;Nc=50"]
    assert summary_settings(_Sweep({"default": {}}), "eight") == ["default"]


def test_the_summary_rows_of_a_committed_run(small_results) -> None:
    from benchmarks.report.model import Run, load_paper
    from benchmarks.report.fmt import NOT_IMPOSED, fmt_ms_ci
    from benchmarks.report.summary_section import section_summary, summary_rows
    from benchmarks.store.folder import ResultsFolder

    run = Run(ResultsFolder(small_results).read(), load_paper())
    rcprop, ipopt = summary_rows(run)
    row = run.row("eight", "duration=1.0", "rcprop")
    lo, hi = run.interval("eight", "duration=1.0", "rcprop", "time_median_s")
    assert rcprop[:4] == [
        "eight (duration=1.0)",
        "RCPROP",
        fmt_ms_ci(row["time_median_s"], (lo, hi)),
        "1.0× [1.0, 1.0]",
    ]
    assert rcprop[4:] == [
        "3.6e-05 / 1.9e-04 / 1.1e-03",  # median / p95 / max over the successful steps
        "0%",  # RCPROP stops at its budget: no step converged
        "1 of 20",  # the fixture's one failed step
        NOT_IMPOSED,  # eight imposes no limit
        "x 0.1716 m, y 0.1235 m, θ 0.0053 rad",
    ]
    assert ipopt[1] == "IPOPT (IP)" and ipopt[3].endswith("]")  # a ratio with its interval
    assert ipopt[5:7] == ["100%", "0"]
    text = "\n".join(section_summary(run))
    assert "**Before trusting a figure.**" in text
    assert "- Failed steps: rcprop on eight/duration=1.0: 1 of 20 (error 1)" in text
