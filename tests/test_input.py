"""Bad input is one line: exit 2, ``nmpcbench: error: ...`` saying what and where, no traceback,
nothing written.

Arguments and scenario files: unknown names, malformed TOML, numbers that are not finite or out of
range, values merely odd, plans too large to be meant, two sweep axes naming one key, huge values
(cut in the message), control characters and new lines, a replay source that cannot run the
scenario; a file or folder in the working directory does not hide a built-in scenario. Each test
runs the command line in-process in an empty working folder and checks that the folder is exactly
as it was afterwards. The results folder (``--out``): ``test_store.py``; random input:
``test_input_fuzz.py``.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from guarantees_helpers import (
    ERROR_PREFIX,
    QUICK_RUN,
    TINY,
    TINY_RUN,
    assert_one_line_error,
    assert_unchanged,
    cli,
    cli_in_child,
    snapshot,
)


@pytest.fixture(autouse=True)
def cwd(tmp_path, monkeypatch):
    """Every test runs in its own empty working folder (the default results/ would land here)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def refused(argv, folder: Path, *needles, timeout: float = 60.0, max_len: int | None = None):
    """``nmpcbench ARGV`` is one line, exit 2, and leaves ``folder`` exactly as it was."""
    before = snapshot(folder)
    res = cli(argv, timeout=timeout)
    line = assert_one_line_error(res, *needles, max_len=max_len)
    assert_unchanged(before, folder, "the working folder")
    return line


def scenario_file(folder: Path, text: str, name: str = "mine.toml") -> Path:
    f = folder / name
    f.write_text(text, encoding="utf-8")
    return f


# -- names, syntax and values the command line and scenario files refuse --------------------------
BAD = [
    (["run", "nosuch"], "unknown scenario 'nosuch'"),
    (["run", "eight", "--solver", "nosuch"], "unknown solver 'nosuch'"),
    (["run", "eight", "--set", "bogus=1"], "unknown key 'bogus'"),
    (["run", "eight", "--set", "Np=abc"], "Np must be an integer"),
    (["run", "eight", "--set", "T=0"], "T must be > 0"),
    (["run", "eight", "--set", "T=-0.1"], "T must be > 0"),
    (["run", "eight", "--set", "Nc=7"], "Nc must be in 1..Np"),
    (["run", "eight", "--set", "R=[-1,0,0]"], "R must be non-negative"),
    (["run", "eight", "--set", "Q=[1,2]"], "Q must be a list of 6 numbers"),
    (["run", "eight", "--set", "rcprop.I_max=0"], "rcprop.I_max must be >= 1"),
    (["run", "eight", "--set", "rcprop.bogus=1"], "unknown option rcprop.bogus"),
    (["run", "eight", "--set", "nosolver.x=1"], "unknown solver 'nosolver'"),
    (["run", "eight", "--set", "constraints=hard"], "rcprop has no hard constraints"),
    (
        ["run", "eight", "--solver", "gauss_newton", "--set", "constraints=hard"],
        "gauss_newton has no hard constraints",
    ),
    (["run", "eight", "--set", "constraints=soft"], "constraints must be none | penalty | hard"),
    (["run", "eight", "--set", "Np:Nc=6:3,20"], "has 1 values for 2 keys"),
    (["run", "eight", "--set", "Np"], "expected KEY=V1,V2"),
    (["run", "/no/such/file.toml"], "does not exist"),
    (["run", "eight", "eight"], "scenario eight is named twice"),
    (["run", "eight", "--set", "reference=x.csv"], "needs quotes"),
    (["run", "eight", "--resume"], "--resume needs --out"),
    (["run"], "the following arguments are required"),
    (["frobnicate"], "invalid choice"),
]




@pytest.mark.parametrize("argv,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(argv, message, cwd):
    out = ["--out", cwd / "out"] if argv[:1] == ["run"] and len(argv) > 1 else []
    line = refused([*argv, *([] if "--resume" in argv else out)], cwd)
    assert message in line, line


@pytest.mark.parametrize(
    "content,message",
    [
        ("T = [", "malformed TOML"),
        ("T = 0.05\nfoo = 1\n", "unknown key 'foo'"),
        ("[solvers.nosuch]\nx = 1\n", "solvers.nosuch"),
        ("[solvers.rcprop]\nI_max = 0.5\n", "rcprop.I_max must be an integer"),
        ("Np = true\n", "Np must be an integer"),
    ],
)
def test_malformed_scenario_files(content, message, cwd):
    f = scenario_file(cwd, content)
    line = refused(["run", f, "--out", cwd / "o"], cwd, str(f))
    assert message in line, line


def test_no_traceback_from_the_console_script(cwd):
    p = subprocess.run(
        [sys.executable, "-m", "benchmarks", "run", "eight", "--set", "T=0"],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )
    assert p.returncode == 2
    assert p.stderr.strip() == "nmpcbench: error: eight with T=0: T must be > 0, got 0.0"
    assert list(cwd.iterdir()) == []


# -- numbers: finite and in range, from --set and from scenario files ----------------------------
#: (key, TOML value) that must be refused; ``SOLVER.OPTION`` is ``[solvers.SOLVER]`` in a file.
NOT_FINITE = [
    ("Q", "[nan, 1.0, 1.0, 1.0, 1.0, 1.0]"),
    ("Q", "[1.0, 1.0, inf, 1.0, 1.0, 1.0]"),
    ("Q0", "[1.0, inf, 1.0, 1.0, 1.0, 1.0]"),
    ("R", "[nan, 0.01, 0.01]"),
    ("noise_std", "[nan, 0.0, 0.0, 0.0, 0.0, 0.0]"),
    ("noise_std", "[0.0, 0.0, inf, 0.0, 0.0, 0.0]"),
    ("actuator_gain", "[inf, 1.0, 1.0]"),
    ("actuator_gain", "[1.0, nan, 1.0]"),
    ("actuator_gain", "[1.0, 1.0, -inf]"),
    ("rcprop.eta_plus", "inf"),
]
OUT_OF_RANGE = [
    ("Q", "[1e308, 1.0, 1.0, 1.0, 1.0, 1.0]"),
    ("mu", "1e308"),
    ("paper_table", "-3"),
    ("seed", "-1"),  # numpy's generator would refuse it mid-run
    ("period", "1e-300"),  # one step against an infinite reference
]


def _as_set(key: str, value: str) -> str:
    return f"{key}={value.replace(' ', '')}"


def _as_toml(key: str, value: str) -> str:
    if "." in key:
        solver, option = key.split(".", 1)
        return f"duration = 0.2\n[solvers.{solver}]\n{option} = {value}\n"
    return f"duration = 0.2\n{key} = {value}\n"


def _number_cases(cases):
    out = []
    for key, value in cases:
        for form in ("set", "file"):
            out.append(pytest.param(form, key, value, id=f"{form}-{key}={value.replace(' ', '')}"))
    return out


@pytest.mark.parametrize("form,key,value", _number_cases(NOT_FINITE))
def test_non_finite_numbers_are_refused(form, key, value, cwd):
    _refused_number(form, key, value, cwd)


@pytest.mark.parametrize("form,key,value", _number_cases(OUT_OF_RANGE))
def test_numbers_out_of_range_are_refused(form, key, value, cwd):
    _refused_number(form, key, value, cwd)


def test_non_finite_per_solver_weights_are_refused(cwd):
    f = scenario_file(cwd, "duration = 0.2\n[weights.rcprop]\nQ = [nan, 1.0, 1.0, 1.0, 1.0, 1.0]\n")
    refused(["run", f, *TINY, "--out", cwd / "out"], cwd, "weights.rcprop", str(f))


def _refused_number(form, key, value, cwd):
    option = key.split(".")[-1]
    if form == "set":
        refused([*TINY_RUN, "--set", _as_set(key, value), "--out", cwd / "out"], cwd, option)
    else:
        f = scenario_file(cwd, _as_toml(key, value))
        refused(["run", f, *TINY, "--out", cwd / "out"], cwd, option, str(f))


# -- input that is merely odd ---------------------------------------------------------------------
NESTED = "[" * 5000 + "]" * 5000


@pytest.mark.parametrize(
    "argv",
    [
        pytest.param(["--set", "duration=1e300", "--set", "T=1e-300"], id="1e300-over-1e-300"),
        pytest.param(["--set", "duration=0.2", "--set", f"Q={NESTED}"], id="5000-nested-arrays"),
    ],
)
def test_odd_values_are_one_line_not_a_traceback(argv, cwd):
    refused([*QUICK_RUN, *argv, "--out", cwd / "out"], cwd)


def test_a_scenario_file_of_5000_nested_arrays_is_one_line(cwd):
    f = scenario_file(cwd, f"Q = {NESTED}\n")
    refused(["run", f, *TINY, "--out", cwd / "out"], cwd, str(f))


# -- plans too large to be meant: refused before anything runs, naming the limit -----------------
def _values(n: int, start: int = 0) -> str:
    return ",".join(str(i) for i in range(start, start + n))


OVERSIZED = {
    # 1e12 closed-loop steps: more than the memory holds
    "steps: duration=1e9, T=1e-3": [*QUICK_RUN, "--set", "duration=1e9", "--set", "T=1e-3"],
    # a million runs: minutes of planning alone
    "runs: 1000 x 1000 sweep": [
        *TINY_RUN,
        "--set",
        f"seed={_values(1000)}",
        "--set",
        f"rcprop.I_max={_values(1000, 1)}",
    ],
    # a horizon of 100000: minutes of CasADi building, and its memory
    "horizon: Np=100000": [*TINY_RUN, "--set", "Np=100000"],
    # measure: 2e13 steps
    "measure --duration 1e12": [
        "measure",
        "eight",
        "--solver",
        "rcprop",
        "--repeats",
        "1",
        "--duration",
        "1e12",
        "--quiet",
    ],
}


@pytest.mark.parametrize("argv", list(OVERSIZED.values()), ids=list(OVERSIZED))
def test_plans_too_large_to_be_meant_are_refused_naming_the_limit(argv, cwd, tmp_path_factory):
    """In a forked child killed after 2 s: let through, some of these would spend minutes in
    compiled code, out of an alarm's reach."""
    err = tmp_path_factory.mktemp("stderr") / "err.txt"
    before = snapshot(cwd)
    res = cli_in_child([*argv, "--out", cwd / "out"], err, timeout=2.0)
    line = assert_one_line_error(res, ("--max-", "limit"))
    assert re.search(r"\d", line), f"the message gives no limit: {line}"
    assert_unchanged(before, cwd, "the working folder")


# -- sweeps: two axes naming one key; long values cut in messages --------------------------------
@pytest.mark.parametrize(
    "sets,key",
    [
        (["Np:Nc=6:3,8:4", "Np=10"], "Np"),
        (["Np=6,8", "Np=10"], "Np"),
        (["rcprop.I_max=10", "rcprop.I_max=20"], "I_max"),
        (["Np:Np=6:6,8:8"], "Np"),
    ],
    ids=["Np:Nc-and-Np", "Np-twice", "solver-option-twice", "one-axis-names-Np-twice"],
)
def test_two_axes_naming_one_key_are_one_line(sets, key, cwd):
    argv = [*TINY_RUN, "--out", cwd / "out"]
    for s in sets:
        argv += ["--set", s]
    refused(argv, cwd, key)


BIG_Q = "[" + ", ".join(["1.0"] * 20000) + "]"


@pytest.mark.parametrize("form", ["set", "file"])
def test_a_huge_value_is_cut_in_the_message(form, cwd):
    if form == "set":
        refused([*TINY_RUN, "--set", f"Q={BIG_Q}", "--out", cwd / "out"], cwd, "Q", max_len=500)
    else:
        f = scenario_file(cwd, f"Q = {BIG_Q}\n")
        refused(["run", f, *TINY, "--out", cwd / "out"], cwd, "Q", max_len=500)


# -- a file or folder in the working directory does not hide a built-in scenario -----------------
def _steps(out: Path) -> int:
    return len(pd.read_csv(out / "steps.csv"))


@pytest.mark.parametrize("decoy", ["folder", "file"])
def test_a_builtin_name_wins_over_the_working_directory(decoy, cwd):
    if decoy == "folder":
        (cwd / "eight").mkdir()
    else:  # a plain file named like a built-in, which must not be loaded instead of it
        (cwd / "eight").write_text("Np = 8\nT = 0.1\n")
    res = cli([*TINY_RUN, "--out", cwd / "out"])
    assert res.code == 0, res.err
    assert _steps(cwd / "out") == 4  # the built-in eight: T = 0.05 over 0.2 s, not the file's 0.1


@pytest.mark.parametrize("spelling", ["./eight", "eight.toml"])
def test_a_path_still_names_a_file(spelling, cwd):
    """A slash or a .toml suffix makes the argument a path."""
    (cwd / spelling).write_text("Np = 8\nT = 0.1\n")
    res = cli(["run", spelling, *TINY, "--out", cwd / "out"])
    assert res.code == 0, res.err
    assert _steps(cwd / "out") == 2  # the file's T = 0.1


# -- text values: no control character in them, every message one line whatever the input holds --
@pytest.mark.parametrize(
    "value",
    [
        pytest.param('"a\\nb"', id="toml-escaped-new-line"),
        pytest.param('"a\\u0000b"', id="toml-escaped-nul"),
        pytest.param('"a\\u2028b"', id="line-separator"),
        pytest.param('"a\\u001b[31mb"', id="terminal-escape"),
    ],
)
@pytest.mark.parametrize("key", ["description", "title"])
def test_a_control_character_in_a_text_value_is_refused(key, value, cwd):
    refused([*TINY_RUN, "--set", f"{key}={value}", "--out", cwd / "out"], cwd, key, "control")
    f = scenario_file(cwd, f"duration = 0.2\n{key} = {value}\n")
    refused(["run", f, *TINY, "--out", cwd / "out"], cwd, key, "control", str(f))


@pytest.mark.parametrize(
    "argv",
    [
        pytest.param([*TINY_RUN, "--set", 'description="a\nb"'], id="raw-new-line-in-set"),
        pytest.param([*TINY_RUN, "--cluster", "local:\n2"], id="raw-new-line-in-cluster"),
        pytest.param(["run", "eig\nht", *TINY], id="raw-new-line-in-scenario"),
        pytest.param([*TINY_RUN, "--jobs", "1\r\n2"], id="argparse-message"),
    ],
)
def test_a_message_echoing_a_new_line_stays_one_line(argv, cwd):
    line = refused([*argv, "--out", cwd / "out"], cwd)
    assert "\\n" in line


# -- a replay source that cannot run the scenario: refused before the first solve ----------------
@pytest.mark.parametrize(
    "how",
    [
        pytest.param(["--precision", "--replay-source", "rcprop"], id="replay-source"),
        pytest.param(["--set", "replay=rcprop"], id="set-replay"),
        pytest.param("file", id="scenario-file"),
    ],
)
def test_a_replay_source_without_hard_constraints_is_refused_at_planning(how, cwd):
    solver = ["--solver", "ipopt", "--no-suboptimality", "--quiet", "--out", cwd / "out"]
    if how == "file":
        f = scenario_file(cwd, 'duration = 0.2\nconstraints = "hard"\nreplay = "rcprop"\n')
        argv = ["run", f, *solver]
    else:
        argv = ["run", "eight", "--set", "duration=0.2", "--set", "constraints=hard", *how, *solver]
    refused(argv, cwd, "the replay source rcprop has no hard constraints", timeout=20)


# -- measure: its bad counts are refused before anything is measured --------------------------------
@pytest.mark.parametrize(
    "flags, message",
    [
        (["--repeats", "0"], "--repeats must be between 1 and 100, got 0"),
        (["--repeats", "1000000000"], "--repeats must be between 1 and 100, got 1000000000"),
        (
            ["--repeats", "5", "--max-rounds", "4"],
            "--max-rounds must be between --repeats (5) and 100, got 4",
        ),
        (["--block", "0"], "--block must be >= 1, got 0"),
        (["--duration", "0"], "--duration must be > 0, got 0.0"),
        (["--duration", "-1"], "--duration must be > 0, got -1.0"),
        (
            ["--duration", "1e300"],
            (
                "eight with duration=1e+300: 1e+300 s at T = 0.05 s is 2e+301 steps, above the "
                "limit of 1000000 (raise it with --max-steps)"
            ),
        ),
        (
            ["--duration", "nan"],
            "eight with duration=nan: duration must be a finite number, got nan",
        ),
    ],
)
def test_measure_refuses_bad_counts_in_one_line(flags, message, cwd):
    line = refused(["measure", "--out", cwd / "m", "--quiet", *flags], cwd, timeout=30)
    assert line == f"{ERROR_PREFIX} {message}"


def test_measure_refuses_a_cpu_it_cannot_run_on(cwd):
    line = refused(["measure", "--out", cwd / "m", "--quiet", "--cpu", "4096"], cwd, timeout=30)
    assert line.startswith(f"{ERROR_PREFIX} --cpu must be one of this process's CPUs [")
    assert line.endswith("], got 4096")
