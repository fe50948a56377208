"""Every bad input is one line: exit 2, ``nmpcbench: error: ...``, no traceback, nothing written.

Issue "Nothing lost, nothing mixed", cases 5 (built-in scenario names), 6 (NaN, inf and numbers out
of range), 7 (tracebacks, plans too large to be meant) and 9 (overlapping sweeps, values cut in
messages). Each test runs the command line in-process in an empty working folder and checks that
the folder is exactly as it was afterwards.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from guarantees_helpers import (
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


# -- 6. numbers: finite and in range, from --set and from scenario files -------------------------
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
    ("seed", "-1"),  # a traceback today (numpy's generator refuses it mid-run)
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


# -- 7. crashes on input that is merely odd ------------------------------------------------------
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


def _immutable_folder(cwd: Path) -> Path:
    """An empty folder that even root cannot write into (``chattr +i``), or, where the file system
    has no such attribute, a path that cannot be created either."""
    d = cwd / "readonly"
    d.mkdir()
    ok = (
        shutil.which("chattr")
        and subprocess.run(["chattr", "+i", str(d)], capture_output=True, check=False).returncode
        == 0
    )
    if ok:
        return d
    d.rmdir()
    return Path("/proc/self/readonly")


@pytest.mark.parametrize(
    "kind", ["a file", "/dev/null", "below a file", "/proc/self/foo", "a read-only folder"]
)
def test_an_out_that_cannot_be_written_is_one_line(kind, cwd):
    (cwd / "afile").write_text("mine\n")
    out = {
        "a file": cwd / "afile",
        "/dev/null": Path("/dev/null"),
        "below a file": cwd / "afile" / "sub",
        "/proc/self/foo": Path("/proc/self/foo"),
    }.get(kind)
    if kind == "a read-only folder":
        out = _immutable_folder(cwd)
    try:
        refused([*TINY_RUN, "--out", out], cwd, (str(out), out.name))
    finally:
        if kind == "a read-only folder" and out.is_relative_to(cwd):
            subprocess.run(["chattr", "-i", str(out)], check=False)
    assert (cwd / "afile").read_text() == "mine\n"


def test_a_deleted_working_directory_is_one_line(cwd, monkeypatch):
    gone = cwd / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    res = cli(TINY_RUN)  # the default results folder is under the (deleted) working directory
    assert_one_line_error(res)


def test_a_deleted_working_directory_does_not_lose_the_run_silently(cwd, monkeypatch):
    """With an absolute --out the run either works (every step solved) or is refused up front;
    today its solver cannot be built and the run is recorded as a build failure, exit 0."""
    gone = cwd / "gone"
    gone.mkdir()
    out = cwd / "out"
    monkeypatch.chdir(gone)
    gone.rmdir()
    res = cli([*TINY_RUN, "--out", out])
    assert "Traceback" not in res.err, res.err
    if res.code == 2:
        assert_one_line_error(res)
        assert not out.exists()
    else:
        assert res.code == 0, res.err
        assert res.lines == [], f"warnings instead of a run: {res.err}"
        steps = pd.read_csv(out / "steps.csv")
        assert len(steps) == 4 and steps["success"].astype(bool).all()


# -- 7. plans too large to be meant: refused before anything runs, naming the limit --------------
def _values(n: int, start: int = 0) -> str:
    return ",".join(str(i) for i in range(start, start + n))


OVERSIZED = {
    # 1e12 closed-loop steps: a MemoryError traceback today, run.json left behind
    "steps: duration=1e9, T=1e-3": [*QUICK_RUN, "--set", "duration=1e9", "--set", "T=1e-3"],
    # a million runs: planned one by one today, for minutes
    "runs: 1000 x 1000 sweep": [
        *TINY_RUN,
        "--set",
        f"seed={_values(1000)}",
        "--set",
        f"rcprop.I_max={_values(1000, 1)}",
    ],
    # a horizon of 100000: CasADi builds for minutes, memory grows
    "horizon: Np=100000": [*TINY_RUN, "--set", "Np=100000"],
    # measure: 2e13 steps; a traceback today, a partial folder left behind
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
    """In a forked child killed after 2 s: today some of these spend minutes in compiled code."""
    err = tmp_path_factory.mktemp("stderr") / "err.txt"
    before = snapshot(cwd)
    res = cli_in_child([*argv, "--out", cwd / "out"], err, timeout=2.0)
    line = assert_one_line_error(res, ("--max-", "limit"))
    assert re.search(r"\d", line), f"the message gives no limit: {line}"
    assert_unchanged(before, cwd, "the working folder")


# -- 9. sweeps: two axes naming one key; long values cut in messages -----------------------------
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


# -- 5. a file or folder in the working directory does not hide a built-in scenario --------------
def _steps(out: Path) -> int:
    return len(pd.read_csv(out / "steps.csv"))


@pytest.mark.parametrize("decoy", ["folder", "file"])
def test_a_builtin_name_wins_over_the_working_directory(decoy, cwd):
    if decoy == "folder":
        (cwd / "eight").mkdir()
    else:  # a plain file named like a built-in; loaded silently instead of it today
        (cwd / "eight").write_text("Np = 8\nT = 0.1\n")
    res = cli([*TINY_RUN, "--out", cwd / "out"])
    assert res.code == 0, res.err
    assert _steps(cwd / "out") == 4  # the built-in eight: T = 0.05 over 0.2 s, not the file's 0.1


@pytest.mark.parametrize("spelling", ["./eight", "eight.toml"])
def test_a_path_still_names_a_file(spelling, cwd):
    """A slash or a .toml suffix makes the argument a path (holds today)."""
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
