"""Each backend's declaration of which CasADi plugins work here matches what a probe finds.

Every declared plugin is built and solves the first step of ``eight_constrained`` in another
process (hpipm segfaults in-process; on Linux a forked copy of this one): a declared-working plugin
must converge, a declared-failing one must crash, raise or fail there, not in this process. The
declared-working ones share one process, each declared-failing one has its own.
"""

from __future__ import annotations

import faulthandler
import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from guarantees_helpers import fork

from benchmarks.cli import main
from solvers import plugins
from solvers.registry import available_solvers, solver_class


def _probe(cases: list, out) -> None:
    """Build and solve each ``(backend, options)`` at the first step of ``eight_constrained``,
    writing one ``PROBE [name, options, outcome]`` line to ``out`` after each."""
    import numpy as np

    from scenarios import load
    from solvers.problem.ocp import OCP

    sc = load("eight_constrained")
    ocp = OCP(sc.problem())
    ref, q0 = sc.reference_trajectory(sc.spec.Np + 1), np.array(sc.q0)
    for name, options in cases:
        cls = solver_class(name)
        try:  # built directly: resolve_options would refuse a declared-failing plugin
            r = cls(ocp, {**cls.info.defaults, **options}).solve(q0, ref, None)
            outcome = "converged" if r.converged else f"{r.status.value} {r.extras}"
        except Exception as e:  # noqa: BLE001 -- a build or solve error the declaration may claim
            outcome = f"raised {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
        out.write("PROBE " + json.dumps([name, options, outcome]) + "\n")
        out.flush()


PROBE = f"""
import json, sys
sys.path[:0] = {[str(Path(__file__).parent)]!r}
from test_probe import _probe
_probe(json.loads(sys.argv[1]), sys.stdout)
"""


class _Forked:
    """:func:`_probe` in a forked copy of this process (CasADi, numpy and the harness already
    imported, so a probe costs no fresh interpreter's imports): its lines through a pipe, the
    plugins' own output to /dev/null; ``returncode`` negative when a signal ended it."""

    def __init__(self, cases: list) -> None:
        r, w = os.pipe()

        def child() -> int:
            os.close(r)
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 1)  # what a plugin prints, from C too
            os.dup2(null, 2)
            # pytest's fault handler writes to its own copy of stderr: the crash a declaration
            # expects (hpipm's segfault) is read from the signal, not dumped into the test output
            faulthandler.disable()
            with os.fdopen(w, "w") as out:
                _probe(cases, out)
            return 0

        self._pid = fork(child)
        os.close(w)
        self._r = r
        self.returncode: int | None = None

    def communicate(self, timeout: float) -> tuple[str, None]:
        chunks, deadline = [], time.monotonic() + timeout
        with os.fdopen(self._r, "rb") as f:
            while select.select([f], [], [], max(0.0, deadline - time.monotonic()))[0]:
                chunk = os.read(f.fileno(), 65536)
                if not chunk:
                    break
                chunks.append(chunk)
        if time.monotonic() >= deadline:
            os.kill(self._pid, signal.SIGKILL)
        self.returncode = os.waitstatus_to_exitcode(os.waitpid(self._pid, 0)[1])
        return b"".join(chunks).decode(), None


def _declared() -> tuple[list, list]:
    """``(working, failing)``: ``(backend, options, plugin)`` for every declared plugin."""
    working, failing = [], []
    for name in available_solvers():
        info = solver_class(name).info
        for p in info.plugins:
            (working if p.works else failing).append((name, dict(p.probe), p))
        for option, choices in info.choices.items():
            for p in choices:
                (working if p.works else failing).append((name, {option: p.name, **p.probe}, p))
    return working, failing


def _run(cases: list) -> _Forked | subprocess.Popen:
    """The probe of ``cases`` in another process: forked on Linux, a fresh interpreter elsewhere
    (macOS's system libraries are not safe in a forked child)."""
    pairs = [[name, options] for name, options, _ in cases]
    if sys.platform.startswith("linux"):
        return _Forked(pairs)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONFAULTHANDLER"}
    return subprocess.Popen(
        [sys.executable, "-c", PROBE, json.dumps(pairs)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,  # plugins' own output: not the probe's concern
        text=True,
        env=env,
    )


def _outcomes(out: str) -> dict:
    rows = [json.loads(line[6:]) for line in out.splitlines() if line.startswith("PROBE ")]
    return {(name, json.dumps(options, sort_keys=True)): outcome for name, options, outcome in rows}


def test_every_declared_plugin_behaves_as_declared_in_a_subprocess():
    working, failing = _declared()
    assert working and failing  # sqp declares both kinds
    procs = [(_run(working), working)] + [(_run([case]), [case]) for case in failing]
    problems = []
    for proc, cases in procs:
        out, _ = proc.communicate(timeout=60)
        seen = _outcomes(out)
        for name, options, plugin in cases:
            outcome = seen.get((name, json.dumps(options, sort_keys=True)))
            if plugin.works and outcome != "converged":
                problems.append(
                    f"{name} {options}: declared working, probe: {outcome or 'crashed'}"
                )
            if not plugin.works and outcome == "converged":
                problems.append(f"{name} {options}: declared {plugin.reason!r}, yet it converged")
            if not plugin.works and outcome is None and proc.returncode >= 0:
                # no outcome and no signal (hpipm's segfault is one): the probe itself broke
                problems.append(f"{name} {options}: probe exited {proc.returncode} without a word")
    assert not problems, "\n".join(problems)


def test_declared_plugins_are_installed_here():
    """A declaration is about this casadi: every declared plugin is in the installed wheel."""
    for name in available_solvers():
        info = solver_class(name).info
        for p in info.plugins:
            assert plugins.installed(p), (name, p.name)
        for choices in info.choices.values():
            for p in choices:
                assert plugins.installed(p), (name, p.name)


def _refused(argv: list[str], capsys) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, (code, err)
    return err


def test_asking_for_an_unavailable_plugin_is_one_line_and_exit_2(capsys):
    err = _refused(
        ["run", "eight", "--solver", "sqp", "--set", "sqp.qpsol=hpipm", "--dry-run"], capsys
    )
    assert "hpipm" in err and "segfaults" in err
    err = _refused(
        ["run", "eight", "--solver", "sqp", "--set", "sqp.qpsol=proxqp", "--dry-run"], capsys
    )
    assert "proxqp" in err and "stalls" in err


@pytest.mark.parametrize("backend", ["fatrop", "alpaqa"])
def test_a_backend_whose_plugin_is_missing_is_refused(backend, capsys, monkeypatch):
    real = plugins._installed
    monkeypatch.setattr(
        plugins, "_installed", lambda kind, name: name != backend and real(kind, name)
    )
    err = _refused(["run", "eight", "--solver", backend, "--dry-run"], capsys)
    assert f"no nlpsol plugin '{backend}'" in err
    assert main(["list"]) == 0
    out = capsys.readouterr().out.split("unavailable here:\n")[1]
    assert f"  {backend:28s} the installed casadi has no nlpsol plugin {backend!r}" in out
