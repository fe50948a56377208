"""The report's Markdown: every section and table, the verdict's words, intervals and the
measurement's noise, what a folder holds beyond the tables (an unfinished sweep, a sweep's
parameter, a replay's failed source, text values), and the per-run files taken as the truth.

Most tests read the committed results folders (``tests/data``, see ``conftest.py``) and build the
Markdown alone (:func:`benchmarks.report.document.build`), which draws nothing; a test that needs
what only a run holds runs it. The PDF and the figures: ``test_report_files.py``; a report that
cannot be made: ``test_report_failures.py``.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from guarantees_helpers import TINY_RUN, assert_one_line_error, assert_unchanged, cli, snapshot

from benchmarks import report
from benchmarks.cli import main
from benchmarks.report import draw
from benchmarks.report.document import build
from benchmarks.report.figures import figure_name
from benchmarks.report.fmt import fmt_sig
from benchmarks.report.model import Run, load_paper
from benchmarks.store import ResultsFolder, schema

#: The settings of ``small_results``'s one group of runs.
SETTINGS = "duration=1.0"


def _markdown(folder: Path, generated: str = "2026-01-01 00:00 UTC") -> str:
    """The report's Markdown of ``folder``, without drawing a figure or writing a file."""
    return build(ResultsFolder(folder).read(), generated).markdown


@pytest.fixture(scope="module")
def markdown(small_results: Path) -> str:
    return _markdown(small_results)


SECTIONS = [
    "## 1. Summary",
    "## 2. Verdict",
    "## 3. The paper's tables",
    "## 4. Settings",
    "## 5. Figures",
    "## 6. Known limitations",
    "## 7. Run",
]


def test_markdown_has_every_section_and_table_in_order(markdown: str) -> None:
    text = markdown
    positions = [text.index(s) for s in SECTIONS]
    assert positions == sorted(positions)
    for title in (
        "**Table 1: unconstrained eight-shaped trajectory (simulation), beside scenario eight",
        "**Scenario parameters",
        "**Solver options that differ from their defaults",
        "Where the paper is ambiguous or silent, this run made",
    ):
        assert title in text
    assert f"Failed steps: rcprop on eight/{SETTINGS}: 1 of 20 (error 1)" in text
    assert "active_set" in text.split("## 2.")[0]  # the paper's missing solver is named


def test_verdict_has_one_line_per_claim(markdown: str) -> None:
    verdict = markdown.split("## 2. Verdict")[1].split("## 3.")[0]
    lines = [ln for ln in verdict.splitlines() if ln.startswith("- ")]
    assert len(lines) == len(load_paper()["claims"])
    assert '"completing iterations 12 to 17 times faster than NMPCIP", printed 17' in verdict
    assert "Not measured: eight_constrained did not run." in verdict
    assert "truncated" in verdict
    # the folder's RCPROP failed a step: its speed ratios decide nothing
    assert "not decided, failed steps (RCPROP 1)" in verdict


def test_the_markdown_loads_no_plotting_and_no_solver(small_results: Path) -> None:
    """Building the text imports neither matplotlib nor a solver backend, CasADi or numba."""
    code = (
        "import sys; from benchmarks.report.document import build; "
        "from benchmarks.store import ResultsFolder; "
        f"build(ResultsFolder({str(small_results)!r}).read(), 'now'); "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'casadi', 'numba') "
        "or (m.startswith('solvers.') and m != 'solvers.errors')]; "
        "assert not bad, bad"
    )
    before = snapshot(small_results)
    subprocess.run([sys.executable, "-c", code], check=True)
    assert_unchanged(before, small_results)  # nothing written either


def test_unfinished_folder_says_what_is_missing(small_results: Path, tmp_path: Path) -> None:
    folder = tmp_path / "unfinished"
    shutil.copytree(small_results, folder)
    run = json.loads((folder / schema.RUN_JSON).read_text())
    run["planned"].append(
        {"scenario": "eight_constrained", "settings": "default", "solver": "rcprop"}
    )
    # the runner records the parameters of every planned run before the first one starts
    (params,) = run["scenarios"]["eight"].values()
    run["scenarios"]["eight_constrained"] = {"default": {**params, "name": "eight_constrained"}}
    run["complete"] = False
    run["finished"] = None
    (folder / schema.RUN_JSON).write_text(json.dumps(run))
    text = _markdown(folder)
    assert "Unfinished sweep: 2 of 3 planned runs are on disk; missing: " in text
    assert "eight_constrained/default/rcprop" in text


def test_a_sweep_gets_its_parameter_figure(tmp_path: Path) -> None:
    folder = tmp_path / "sweep"
    argv = ["run", "eight", "--solver", "rcprop", "--set", "duration=1.0", "--quiet", "--jobs", "1"]
    argv += ["--set", "rcprop.I_max=5,20", "--no-suboptimality"]
    assert main([*argv, "--out", str(folder)]) == 0
    doc = build(ResultsFolder(folder).read(), "now")
    name = figure_name("sweep", "eight", "rcprop.I_max")
    (figure,) = [f for f in doc.figures if f.name == name]
    assert figure.rel in doc.markdown
    draw.draw_figures([figure], folder)  # this one alone
    assert (folder / report.FIGURES_DIR / f"{name}.png").stat().st_size > 5000
    assert "against rcprop.I_max" in doc.markdown


def test_text_values_are_quoted_and_cannot_fake_a_key(tmp_path: Path) -> None:
    """A text value's ; = and , stay inside its quotes (a control character in it is refused at
    the start: tests/test_input.py)."""
    folder = tmp_path / "labels"
    argv = [*TINY_RUN[:-2], "--jobs", "1", "--set", 'description="x;Np=99 y,z"']
    assert main([*argv, "--set", "duration=0.2", "--out", str(folder)]) == 0
    md = _markdown(folder)
    assert "(x;Np=99 y,z)" in md  # the description, as given
    assert 'settings description="x;Np=99 y,z";duration=0.2' in md  # the label, quoted


def test_the_convergence_caption_names_the_solvers_without_a_trace(
    small_results: Path, markdown: str, tmp_path: Path
) -> None:
    (caption,) = [line for line in markdown.splitlines() if "Convergence within" in line]
    assert "Without a per-iteration trace" not in caption  # RCPROP and IPOPT both have one
    folder = tmp_path / "run"
    shutil.copytree(small_results, folder)
    (path,) = (folder / schema.RUNS_DIR).glob("*-ipopt-*.iterations.csv")
    path.write_text(path.read_text().splitlines()[0] + "\n")  # IPOPT's trace gone, header kept
    ResultsFolder(folder).rebuild()
    (caption,) = [line for line in _markdown(folder).splitlines() if "Convergence within" in line]
    assert caption.endswith("Without a per-iteration trace (the solver reports none): IPOPT (IP).*")


def test_a_replay_of_a_source_whose_own_runs_failed_says_so(tmp_path):
    # IPOPT's own runs cannot build; the replayed loop (defaults) runs
    f = tmp_path / "bad_ipopt.toml"
    f.write_text("duration = 0.2\n[solvers.ipopt]\nnative = {no_such_option = 1}\n")
    out = tmp_path / "out"
    argv = ["run", f, "--solver", "rcprop", "--solver", "ipopt", "--set", "replay=ipopt"]
    res = cli([*argv, "--no-suboptimality", "--quiet", "--out", out])
    assert res.code == 0, res.err[-3000:]
    res = cli(["report", out, "--print-markdown"], timeout=300)
    assert res.code == 0 and res.err == "", res.err[-3000:]
    assert "replaying IPOPT (IP)'s closed loop at its default options" in res.out
    (line,) = [ln for ln in res.out.splitlines() if "every run of IPOPT (IP)" in ln]
    assert line.startswith("- bad_ipopt: every run of IPOPT (IP) at the scenario's options failed")
    assert "build failed" in line and line.endswith("IPOPT (IP)'s at its default options.")


# -- the per-run files are the truth, not the top-level tables -----------------------------------
@pytest.fixture(scope="module")
def torn(tiny_results, tmp_path_factory):
    """A folder of one finished run with the last row of steps.csv cut mid-line and summary.csv
    deleted (both left as a killed writer or a careless hand leaves them), and its report's
    Markdown (printed: the figures and the PDF have nothing to say about the tables)."""
    folder = tmp_path_factory.mktemp("torn") / "out"
    shutil.copytree(tiny_results, folder)
    lines = (folder / "steps.csv").read_text().rstrip("\n").split("\n")
    lines[-1] = lines[-1][: len(lines[-1]) // 2]
    (folder / "steps.csv").write_text("\n".join(lines))
    (folder / "summary.csv").unlink()
    before = snapshot(folder)
    res = cli(["report", folder, "--print-markdown"], timeout=300)
    return res, folder, before


def _report_or_refusal(torn) -> str | None:
    res, folder, before = torn
    if res.code == 2:  # refusing the disagreeing tables is allowed: one line, nothing written
        assert_one_line_error(res)
        assert_unchanged(before, folder, "the refused folder")
        return None
    assert res.code == 0 and "Traceback" not in res.err, res.err[-3000:]
    assert_unchanged(before, folder, "a folder whose Markdown was printed")
    return res.out


def test_a_torn_steps_row_is_no_failed_step(torn):
    md = _report_or_refusal(torn)
    if md is not None:
        invented = re.findall(r"(?im)^.*fail\w*.*\b[1-9]\d* of \d+.*$", md)
        assert not invented, f"the report counts a failed step that never happened: {invented}"


def test_a_deleted_summary_loses_no_finished_run(torn):
    md = _report_or_refusal(torn)
    if md is not None:
        lost = re.findall(r"(?im)^.*\bno runs?\b.*\bfinished.*$", md)
        assert not lost, f"the report says no run finished, with one on disk: {lost}"


# -- intervals, the verdict's words, the measurement's noise -------------------------------------

#: The repeated timing's columns of summary.csv (schema.TIMING_COLUMNS), as the harness writes them.
TIMED = {
    "rcprop": {
        "time_median_lo_s": 11.9e-6,
        "time_median_hi_s": 12.4e-6,
        "ratio_median_lo": 1.0,
        "ratio_median_hi": 1.0,
        "rounds": 5,
        "noise_rel": 0.02,
        "disturbed_share": 0.0,
        "resolve_max_du": 0.0,
    },
    "ipopt": {
        "time_median_lo_s": 0.571e-3,
        "time_median_hi_s": 0.612e-3,
        "ratio_median_lo": 45.1,
        "ratio_median_hi": 52.0,
        "rounds": 5,
        "noise_rel": 0.04,
        "disturbed_share": 0.0,
        "resolve_max_du": 0.0,
    },
}


def _timed(
    folder: Path,
    timed: dict[str, dict[str, float]],
    failed: str = "",
    lost: str = "",
    **meta_timing: str,
):
    """The folder as read, its summary rows given the repeated timing's columns by hand (``timed``
    per solver) and no failed step but one of solver ``failed``, the run of solver ``lost`` lost
    the track with the lowest RMS errors of all, run.json's ``timing`` given ``meta_timing``."""
    res = ResultsFolder(folder).read()
    summary = res.summary.copy()
    summary["failures"] = (summary["solver"] == failed).astype(int)
    rms = [c for c in summary.columns if c.startswith("rms_")]
    summary.loc[summary["solver"] == lost, ["run_status", *rms]] = ["lost_track"] + [0.0] * len(rms)
    for solver, values in timed.items():
        for col, v in values.items():
            summary.loc[summary["solver"] == solver, col] = v
    meta = dataclasses.replace(res.meta, timing={**res.meta.timing, **meta_timing})
    return Run(dataclasses.replace(res, summary=summary, meta=meta), load_paper())


def _claim(solver: str, metric: str) -> dict:
    (claim,) = [
        c
        for c in load_paper()["claims"]
        if c["table"] == 1 and c.get("solver") == solver and c.get("metric") == metric
    ]
    return claim


def test_speed_words_judge_the_interval_against_the_papers_range() -> None:
    from benchmarks.report.verdict import speed_words

    # a claim printed 17 stands for [17, 18)
    assert speed_words((16.2, 17.9), 17) == "reproduced"
    assert speed_words((12.0, 17.0), 17) == "reproduced"  # touches its low end
    assert speed_words((17.9, 30.0), 17) == "reproduced"
    assert speed_words((18.0, 22.0), 17) == (
        "larger than the paper's, 1.1× the top of its range [17, 18)"
    )
    assert speed_words((6.0, 7.6), 17) == (
        "smaller than the paper's, 0.40× the bottom of its range [17, 18)"
    )
    assert speed_words((0.5, 1.0), 17) == "contradicted: RCPROP is not faster"
    assert speed_words((0.9, 1.2), 2).startswith("smaller than the paper's")  # not all below 1
    assert speed_words(None, 17) == "no interval: not decided"


@pytest.mark.parametrize(
    ("lo", "hi", "words"),
    [
        (16.5, 17.6, "reproduced"),
        (45.1, 52.0, "larger than the paper's, 2.7× the top of its range [17, 18)"),
        (5.0, 7.0, "smaller than the paper's, 0.35× the bottom of its range [17, 18)"),
        (0.6, 0.95, "contradicted: RCPROP is not faster"),
    ],
)
def test_the_verdict_line_judges_by_the_interval(small_results: Path, lo, hi, words) -> None:
    from benchmarks.report.verdict import verdict_line

    ip = {**TIMED["ipopt"], "ratio_median_lo": lo, "ratio_median_hi": hi}
    run = _timed(small_results, {**TIMED, "ipopt": ip})
    line = verdict_line(run, _claim("ipopt", "ratio_mean"))
    point = run.ratio("eight", SETTINGS, "ipopt", "ratio_median")
    assert f"judged by the median ratio {point:.1f}× [{lo:.1f}, {hi:.1f}]: {words}." in line
    # one number never decides: the max claim has no interval
    line = verdict_line(run, _claim("ipopt", "ratio_max"))
    assert "no interval: not decided (a max ratio has no interval); both maxima are the" in line


def test_a_ratio_over_failed_steps_decides_nothing_even_with_an_interval(small_results) -> None:
    from benchmarks.report.verdict import verdict_line

    run = _timed(small_results, TIMED, failed="rcprop")
    line = verdict_line(run, _claim("ipopt", "ratio_mean"))
    assert "[45.1, 52.0]: not decided, failed steps (RCPROP 1)." in line


def _row(text: str, label: str) -> list[str]:
    """The cells after the first of the table row labelled ``label``."""
    (line,) = [ln for ln in text.splitlines() if ln.startswith(f"| {label} |")]
    return [c.strip() for c in line.strip("|").split(" | ")][1:]


def _cells(text: str, first: str, solver: str) -> dict[str, str]:
    """The row of a table whose first two cells are ``first`` and ``solver``, by its header."""
    lines = text.splitlines()
    (k,) = [i for i, ln in enumerate(lines) if ln.startswith(f"| {first} | {solver} |")]
    head = next(lines[j] for j in range(k - 1, -1, -1) if lines[j + 1].startswith("| ---"))
    split = lambda ln: [c.strip() for c in ln.strip().strip("|").split(" | ")]
    return dict(zip(split(head), split(lines[k]), strict=True))


def test_a_run_that_lost_the_track_is_a_failed_run_and_never_the_best(small_results) -> None:
    from benchmarks.report.tables import section_tables
    from benchmarks.report.verdict import verdict_line

    run = _timed(small_results, TIMED, lost="ipopt")  # IPOPT's RMS made the lowest of the run
    claims = load_paper()["claims"]
    (rms_claim,) = [c for c in claims if c["table"] == 1 and c["kind"] == "rms_close"]
    line = verdict_line(run, rms_claim)
    assert line.endswith(
        "Measured on eight (duration=1.0): not measured (every benchmark lost the track: ipopt)."
    )
    line = verdict_line(run, _claim("ipopt", "ratio_mean"))
    assert line.endswith("[45.1, 52.0]: not decided, lost the track (IPOPT (IP)).")
    text = "\n".join(section_tables(run))
    # the paper's columns: RCPROP paper, here, IPOPT paper, here, active set paper, here
    assert _row(text, "Mx (m)")[3] == "0.0000 (lost track)"
    lost = "failed: lost the track at step 19 (t = 0.95 s)"
    where = f"eight ({SETTINGS})"
    assert _cells(text, where, "IPOPT (IP)")["run"] == lost
    assert _cells(text, where, "RCPROP")["run"] == "done"
    # RCPROP lost it: its claim does not hold, whatever its figures
    line = verdict_line(_timed(small_results, TIMED, lost="rcprop"), rms_claim)
    assert line.endswith("Measured on eight (duration=1.0): does not hold: RCPROP lost the track.")


def test_breaches_per_limit_in_their_units_not_imposed_where_none_is(small_results) -> None:
    from benchmarks.report.fmt import fmt_fraction
    from benchmarks.report.summary_section import section_summary

    res = ResultsFolder(small_results).read()
    summary = res.summary.set_index("solver")
    where = f"eight ({SETTINGS})"
    text = "\n".join(section_summary(Run(res, load_paper())))
    for solver in ("RCPROP", "IPOPT (IP)"):  # eight: constraints = "none", no limit asked for
        assert _cells(text, where, solver)["largest breach"] == "not imposed"
    assert "Largest limit breach" not in text
    # the same steps, solved with the limits as penalties: each group's breach in its unit
    records = [
        dataclasses.replace(r, signals=dataclasses.replace(r.signals, formulation="penalty"))
        for r in res.records
    ]
    text = "\n".join(section_summary(Run(dataclasses.replace(res, records=records), load_paper())))
    units = ["m/s", "rad/s", "m/s²", "rad/s²"]
    for solver, name in (("rcprop", "RCPROP"), ("ipopt", "IPOPT (IP)")):
        want = ", ".join(
            f"{g} {fmt_sig(v, 2)} {u}"
            for g, u in zip(schema.LIMIT_GROUPS, units, strict=True)
            if (v := summary.loc[solver, f"max_violation_{g}"]) > 0
        )
        assert _cells(text, where, name)["largest breach"] == (want or "0")
    ipopt = summary.loc["ipopt"]
    assert ipopt["max_violation_atmax"] > 10 > ipopt["max_violation_anmax"]  # not one number
    # suboptimality a fraction, as in the precision tables, never a percentage
    for solver, name in (("rcprop", "RCPROP"), ("ipopt", "IPOPT (IP)")):
        cell = _cells(text, where, name)["suboptimality median / p95 / max"]
        median, _, largest = cell.split(" / ")
        assert [median, largest] == [
            fmt_fraction(summary.loc[solver, f"subopt_{k}"]) for k in ("median", "max")
        ]
        assert "%" not in cell


def test_the_summary_prints_each_median_with_its_interval(small_results: Path) -> None:
    from benchmarks.report.summary_section import section_summary

    run = _timed(small_results, TIMED, interval="95% bootstrap over 12 blocks of 40 steps")
    text = "\n".join(section_summary(run))
    where = f"eight ({SETTINGS})"
    rcprop, ipopt = _cells(text, where, "RCPROP"), _cells(text, where, "IPOPT (IP)")
    assert rcprop["ratio to RCPROP"] == "1.0× [1.0, 1.0]"
    assert ipopt["ratio to RCPROP"].endswith("× [45.1, 52.0]")
    assert rcprop["median (ms)"].endswith("[0.0119, 0.0124]")
    assert ipopt["median (ms)"].endswith("[0.571, 0.612]")
    assert "In brackets: 95% bootstrap over 12 blocks of 40 steps;" in text  # run.json's words


def test_the_run_section_prints_the_noise_and_the_summary_warns(small_results: Path) -> None:
    from benchmarks.report.header import section_run
    from benchmarks.report.summary_section import section_summary

    def section_header(run, generated):  # the summary (its warnings) and the run section
        return section_summary(run) + section_run(run, generated)

    quiet = "\n".join(section_header(_timed(small_results, TIMED, rounds="5, interleaved"), "now"))
    assert "- Timing, rounds: 5, interleaved" in quiet
    assert "- Timed solves of a step (mean per run): 5" in quiet
    assert "- Measurement noise: 2.0% to 4.0% over 2 runs" in quiet
    assert "- Steps without an undisturbed solve: at most 0% of a run's steps" in quiet
    assert "Warning" not in quiet
    noisy = {
        "rcprop": {**TIMED["rcprop"], "resolve_max_du": 3e-4},
        "ipopt": {**TIMED["ipopt"], "noise_rel": 0.15, "rounds": 3.5, "disturbed_share": 0.25},
    }
    text = "\n".join(section_header(_timed(small_results, noisy), "now"))
    assert "- Timed solves of a step (mean per run): 3.5 to 5" in text
    assert (
        "**Warning: more than 10% of the steps without an undisturbed solve** in 1 run: "
        f"eight/{SETTINGS}/ipopt (25%). The machine stayed disturbed"
    ) in text
    assert (
        "**Warning: re-solved steps differ from the closed loop's** by more than 1e-06 in an "
        f"input, in eight/{SETTINGS}/rcprop (0.00030): what was re-timed was not what the closed "
        "loop solved."
    ) in text


def test_a_folder_without_intervals_says_no_interval(small_results: Path, markdown: str) -> None:
    """A summary without the timing columns (a folder written before them) reports "no
    interval" where the real run, timed in rounds, prints intervals."""
    from benchmarks.report.verdict import verdict_line

    summary = markdown.split("## 2.")[0]
    assert _cells(summary, f"eight ({SETTINGS})", "RCPROP")["ratio to RCPROP"] == "1.0× [1.0, 1.0]"
    assert "- Measurement noise: not recorded (no interval)" not in markdown
    res = ResultsFolder(small_results).read()
    bare = res.summary.drop(columns=schema.TIMING_COLUMNS).assign(failures=0)
    old = dataclasses.replace(res, summary=bare)
    text = build(old, "now").markdown
    assert "(no interval)" in text and "Measurement noise: not recorded (no interval)" in text
    assert _cells(text.split("## 2.")[0], f"eight ({SETTINGS})", "IPOPT (IP)")["ratio to RCPROP"].endswith(
        "× (no interval)"
    )
    line = verdict_line(Run(old, load_paper()), _claim("ipopt", "ratio_mean"))
    point = Run(old, load_paper()).ratio("eight", SETTINGS, "ipopt", "ratio_median")
    assert f"judged by the median ratio {point:.1f}×: no interval: not decided." in line


@pytest.mark.parametrize(
    ("cold", "words"),
    [
        ({"rcprop", "ipopt"}, "both maxima are the runs' cold first steps"),
        ({"ipopt"}, "the max of IPOPT (IP) is its cold first step"),
        (set(), "neither max is a cold first step"),
    ],
)
def test_a_max_claim_says_which_maximum_is_the_cold_step(small_results, cold, words) -> None:
    from benchmarks.report.verdict import _cold_max, _warm_max

    res = ResultsFolder(small_results).read()
    summary = res.summary.copy()
    for solver in ("rcprop", "ipopt"):  # the cold step as long as the max, or shorter
        i = summary.index[summary["solver"] == solver]
        summary.loc[i, "time_cold_s"] = summary.loc[i, "time_max_s"] * (1 if solver in cold else 0.5)
    run = Run(dataclasses.replace(res, summary=summary), load_paper())
    text = _cold_max(run, "eight", SETTINGS, "ipopt")
    warm = _warm_max(run, "eight", SETTINGS, "ipopt") / _warm_max(run, "eight", SETTINGS, "rcprop")
    assert text == f"; {words}, and over the warm steps (the second on) the max ratio is {warm:.1f}"


def test_a_table_of_per_method_weights_names_the_solvers_the_paper_gave_none(small_results) -> None:
    from benchmarks.report.tables import side_by_side

    run = Run(ResultsFolder(small_results).read(), load_paper())
    run.solvers = [*run.solvers, "gauss_newton"]
    own = {"ipopt": {"Q": [750.0] * 6}, "active_set": {"Q": [750.0] * 6}}
    params = run.params
    run.params = lambda sc, st: {**params(sc, st), "weights": own}  # type: ignore[method-assign]
    text = "\n".join(side_by_side(run, "3", run.paper["tables"]["3"], "eight"))
    assert "This scenario gives each method the paper's own weights (Table 3)." in text
    assert "The paper gave none to gauss_newton: they run with the scenario's own weights" in text
    run.params = lambda sc, st: {**params(sc, st), "weights": {}}  # type: ignore[method-assign]
    text = "\n".join(side_by_side(run, "3", run.paper["tables"]["3"], "eight"))
    assert "The paper gave none" not in text  # one problem for every solver: nothing to name
