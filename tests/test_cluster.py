"""Sweeps on Dask workers keep the in-process guarantees: same deterministic results, a killed
worker loses only its group (run again, nothing partial written), a killed client resumes, a worker
of another version is refused, bad options are one line. Dask is required (``.[test]``): without
it this file fails, it is not skipped."""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import cloudpickle
import pandas as pd
import pytest

import benchmarks.harness.cluster as cluster_mod
from benchmarks.cli import main
from benchmarks.report.document import build
from benchmarks.store import ResultsFolder
from benchmarks.store.schema import ITERATION_COLUMNS, STEP_COLUMNS, SUMMARY_COLUMNS

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the worker patches below

# tiny groups: 10 steps of rcprop and ipopt, no reference; 2 scenarios x 2 settings = 4 groups;
# two timed solves of every step (the loop's own and one re-solve, whose input must be the loop's
# on any engine) and no more for a disturbed block: these tests compare no times
SWEEP = [
    "run",
    "eight",
    "eight_constrained",
    "--solver",
    "rcprop",
    "--solver",
    "ipopt",
    "--set",
    "duration=0.5",
    "--set",
    "Np=6,8",
    "--no-suboptimality",
    "--rounds",
    "2",
    "--max-rounds",
    "2",
    "--quiet",
]
RUNS, STEPS = 8, 10
#: One group of one run (RCPROP on eight, four steps), for a test of where the runs ran.
ONE_GROUP = ["run", "eight", "--solver", "rcprop", "--set", "duration=0.2", "--no-suboptimality"]
ONE_GROUP += ["--rounds", "1", "--quiet"]


#: The columns that differ between two runs of one sweep, named in one place: clock readings (every
#: column in seconds, ``*_s``, the ratios of times, the spread of a step's timed solves,
#: ``noise_rel``, how many solves the machine's disturbances asked for, ``rounds`` and
#: ``disturbed_share``, and a mark's ``timing`` figures, which hold them) and where a run ran (a
#: mark's ``where``). Every other column of steps.csv,
#: iterations.csv and summary.csv, and every other field of a mark, is deterministic and must be
#: equal whatever engine ran the sweep.
def nondeterministic(column: str) -> bool:
    return (
        column.endswith("_s")
        or column.startswith("ratio_")
        or column in ("where", "noise_rel", "rounds", "disturbed_share", "timing")
    )


def deterministic(folder: Path) -> dict[str, object]:
    out: dict[str, object] = {}
    for name, cols in (
        ("steps.csv", STEP_COLUMNS),
        ("iterations.csv", ITERATION_COLUMNS),
        ("summary.csv", SUMMARY_COLUMNS),
    ):
        df = pd.read_csv(folder / name)
        keep = [c for c in df.columns if not nondeterministic(c)]
        assert set(cols) <= set(df.columns)
        df = df[keep]
        out[name] = df.sort_values(keep[:5]).reset_index(drop=True)
    marks = {}
    for f in (folder / "runs").glob("*.json"):
        mark = json.loads(f.read_text())
        marks[f.name] = {
            k: v for k, v in mark.items() if not nondeterministic(k) and k != "summary"
        }
    out["marks"] = marks
    return out


def assert_same(a: dict[str, object], b: dict[str, object]) -> None:
    for name in ("steps.csv", "iterations.csv", "summary.csv"):
        pd.testing.assert_frame_equal(a[name], b[name], check_dtype=False)
    assert a["marks"] == b["marks"]


def assert_whole(out: Path) -> None:
    """Every planned run once, each with all of its steps, and nothing else."""
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and len(meta["planned"]) == RUNS
    steps = pd.read_csv(out / "steps.csv")
    counts = steps.groupby(["scenario", "settings", "solver"]).size()
    assert len(counts) == RUNS and (counts == STEPS).all()
    for f in (out / "runs").glob("*.steps.csv"):
        assert len(pd.read_csv(f)) == STEPS
    assert len(list((out / "runs").glob("*.json"))) == RUNS


def marks(out: Path) -> list[dict]:
    return [json.loads(f.read_text()) for f in sorted((out / "runs").glob("*.json"))]


@pytest.fixture
def scheduler(running):
    """The running scheduler, its workers' fingerprints taken afresh (the tree's commit may have
    moved since the last test: a worker keeps the one it took first)."""
    running[1].run(_pretend_numpy, None)
    return running


#: Dask's periodic checks in the module's scheduler and workers (event loop, memory, system), less
#: often than its defaults (20 ms, 100 ms, 500 ms): idle between tests, the cluster spends its CPU
#: on little else. What a test asserts depends on none of them.
QUIET = {
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


@pytest.fixture(scope="module")
def running():
    """A running scheduler with two single-threaded workers, as `dask scheduler` and two
    `dask worker --nthreads 1` would be. Dask is imported here, not at the top: collecting the
    suite in a process that runs none of these tests need not import it.

    Its worker processes, and the one the nanny starts again after a test kills a worker, are
    forked from a server process that imported Dask, CasADi, numba and the harness once (Dask's
    ``forkserver`` start method): each is still a process of its own, started without the 1-2 s
    of imports a fresh interpreter spends."""
    import dask
    from distributed import Client, LocalCluster

    forkserver = cluster_mod.local_start_config()  # as --cluster local:N starts its workers
    with dask.config.set(forkserver):  # the nanny's restart of a killed worker too
        with dask.config.set({**cluster_mod.WORKER_CONFIG, **QUIET}), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the HTTP server's port 8787 in use by another one
            cluster = LocalCluster(
                n_workers=2,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
        client = Client(cluster)
        yield cluster, client
        client.close()
        cluster.close()


def _imports_dask() -> bool:
    return any(m.split(".")[0] in ("dask", "distributed") for m in sys.modules)


def _plain_run(argv: list[str]) -> None:
    """In a forked child: the sweep in-process; exit 10 if it imported Dask."""
    rc = main(argv)
    sys.exit(rc or 10 * _imports_dask())


class PlainRun:
    """A plain (in-process) sweep in another process, beside the cluster run; its exit status is
    its own, or 10 if it imported Dask. A forked copy of this process while this process has not
    imported Dask itself (the same check as in a fresh interpreter, without its 1-2 s of imports),
    else a fresh interpreter."""

    def __init__(self, argv: list[str]) -> None:
        self._proc: subprocess.Popen | None = None
        self._fork = None
        if _imports_dask():
            code = (
                "import sys; from benchmarks.cli import main; "
                f"rc = main({argv!r}); "
                "sys.exit(rc or 10 * any(m.split('.')[0] in ('dask', 'distributed') "
                "for m in sys.modules))"
            )
            self._proc = subprocess.Popen([sys.executable, "-c", code])
        else:
            self._fork = multiprocessing.get_context("fork").Process(
                target=_plain_run, args=(argv,)
            )
            self._fork.start()

    def wait(self, timeout: float) -> int | None:
        if self._proc is not None:
            return self._proc.wait(timeout=timeout)
        self._fork.join(timeout)
        if self._fork.exitcode is None:
            self._fork.kill()
            self._fork.join()
            raise TimeoutError(f"the in-process run still running after {timeout} s")
        return self._fork.exitcode


def _command(argv: list[str], err: str, session: bool) -> None:
    """In a process of :class:`Command`: ``nmpcbench ARGV``, stdout to /dev/null, stderr to the
    file ``err`` (file descriptor 2, so the processes it starts write there too); it exits with
    the command's status."""
    if session:
        os.setsid()
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # beneath sys.stdout and sys.stderr
    os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), 2)
    sys.exit(main(argv))


class Command:
    """``nmpcbench ARGV`` in a process of its own, forked from the server process that forks the
    local workers (:func:`~benchmarks.harness.cluster_worker.local_start_config`; it imported
    Dask, CasADi, numba and the harness once and started no thread): a separate process, as the
    command is, without a fresh interpreter's 1-2 s of imports. With ``session``, it leads a
    process group of its own, as a terminal's job does."""

    def __init__(self, argv: list[str], err: Path, session: bool = False) -> None:
        cluster_mod.local_start_config()  # the server's imports, if it is not running yet
        self.err_path = err
        context = multiprocessing.get_context("forkserver")
        self._proc = context.Process(target=_command, args=(argv, str(err), session))
        self._proc.start()
        self.pid = self._proc.pid

    def wait(self, timeout: float) -> int | None:
        """The exit status, or None (the process killed) if it still runs after ``timeout``."""
        self._proc.join(timeout)
        if self._proc.exitcode is None:
            self.kill()
            return None
        return self._proc.exitcode

    def kill(self) -> None:
        self._proc.kill()
        self._proc.join()

    @property
    def err(self) -> str:
        return self.err_path.read_text(encoding="utf-8") if self.err_path.exists() else ""


def test_local_cluster_equals_in_process_and_plain_runs_import_no_dask(tmp_path):
    here = tmp_path / "in-process"
    plain = PlainRun([*SWEEP, "--out", str(here)])  # beside the cluster run
    there = tmp_path / "local2"
    assert main([*SWEEP, "--out", str(there), "--cluster", "local:2"]) == 0
    assert plain.wait(timeout=120) == 0, "an in-process run failed or imported Dask"
    assert_whole(there)
    assert_same(deterministic(here), deterministic(there))
    workers = {m["where"]["worker"] for m in marks(there)}
    assert len(workers) == 2 and all(w.startswith("tcp://") for w in workers)
    assert {m["where"]["worker"] for m in marks(here)} == {"in-process"}
    groups: dict[tuple, set] = {}
    for m in marks(there):  # a group's runs ran in one worker: no ratio mixes two
        groups.setdefault((m["scenario"], m["settings"]), set()).add(m["where"]["worker"])
    assert all(len(w) == 1 for w in groups.values())
    meta = json.loads((there / "run.json").read_text())
    assert meta["invocations"][-1]["engine"] == "local:2"
    assert [m["index"] for m in marks(here)] == [m["index"] for m in marks(there)]
    check_report_hosts(there)


def check_report_hosts(folder: Path) -> None:
    """One host: one line naming it. Two hosts of two CPU models: times per host, and saying so."""
    one = build(ResultsFolder(folder).read(), "now").markdown
    assert one.count("Host: every run on") == 1 and "**Hosts.**" not in one
    for f in sorted((folder / "runs").glob("*.json"))[:4]:  # two groups on another machine
        mark = json.loads(f.read_text())
        mark["where"] = {"host": "elsewhere", "cpu": "Other CPU", "worker": "tcp://10.0.0.2:1"}
        f.write_text(json.dumps(mark))
    two = build(ResultsFolder(folder).read(), "now").markdown
    assert "Host: every run on" not in two and "The runs ran on 2 hosts" in two
    assert "CPU models are mixed" in two and "Other CPU: elsewhere" in two
    assert "| elsewhere | Other CPU | 1 Dask worker | 4 |" in two


# before the tests of the module's scheduler (`running`), so that no idle cluster runs beside it
def test_ctrl_c_of_a_local_cluster_sweep_is_one_line(tmp_path):
    """Ctrl-C in a terminal reaches the whole process group: the client, its workers and their
    forkserver. Only the client answers, in one line, and every finished run is kept."""
    out = tmp_path / "swept"
    argv = [*SWEEP, "--out", str(out), "--cluster", "local:2"]
    proc = Command(argv, tmp_path / "stderr", session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list((out / "runs").glob("*.json")):
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    code, err = proc.wait(timeout=60), proc.err
    assert code == 130, err[-3000:]
    assert err.splitlines() == [
        "nmpcbench: interrupted; every finished run is kept (use --resume)"
    ], err[-3000:]
    assert list((out / "runs").glob("*.json"))


def _die_on_second_run(marker: str) -> None:
    """In one worker: the second closed loop it starts kills the process (mid-group)."""
    import benchmarks.harness.groups as ex

    inner, calls = ex.Loop, []

    class Dying(inner):
        def __init__(self, sc, solver, settings, *a, **k):
            calls.append(solver)
            if len(calls) == 2:
                Path(marker).write_text(json.dumps([sc.name, settings, calls]))
                os.kill(os.getpid(), signal.SIGKILL)
            super().__init__(sc, solver, settings, *a, **k)

    ex.Loop = Dying


def test_a_worker_killed_mid_unit_loses_only_that_group(scheduler, tmp_path):
    cluster, client = scheduler
    victim = min(client.scheduler_info()["workers"])
    marker = tmp_path / "killed.json"
    client.run(_die_on_second_run, str(marker), workers=[victim])
    out = tmp_path / "swept"
    assert main([*SWEEP, "--out", str(out), "--scheduler", cluster.scheduler_address]) == 0
    scenario, settings, calls = json.loads(marker.read_text())  # it died after one finished loop
    assert len(calls) == 2
    assert_whole(out)
    lost = [m for m in marks(out) if m["scenario"] == scenario and m["settings"] == settings]
    assert len(lost) == 2 and all(m["run_status"] == "done" for m in lost)
    assert all(m["where"]["worker"] != victim for m in lost)  # run again, on another process


def test_a_killed_client_resumes(scheduler, tmp_path):
    cluster, _ = scheduler
    out = tmp_path / "swept"
    args = [*SWEEP, "--out", str(out), "--scheduler", cluster.scheduler_address]
    proc = Command(args, tmp_path / "stderr")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list((out / "runs").glob("*.json")):
        time.sleep(0.01)
    proc.kill()  # SIGKILL
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    assert 1 <= sum(n.endswith(".json") for n in before) < RUNS, "killed too late to test"
    assert main([*args, "--resume"]) == 0
    assert_whole(out)
    for name, mtime in before.items():  # nothing finished was redone
        assert (out / "runs" / name).stat().st_mtime_ns == mtime
    meta = json.loads((out / "run.json").read_text())
    assert len(meta["invocations"]) == 2


def _pretend_numpy(version: str | None) -> None:
    import benchmarks.harness.cluster_worker as c
    from benchmarks.store.provenance import invocation_fingerprint

    fp = invocation_fingerprint()
    if version is not None:
        fp["packages"] = {**fp["packages"], "numpy": version}
    c._MINE = fp


def test_a_worker_of_another_version_is_refused(scheduler, tmp_path, capsys):
    cluster, client = scheduler
    odd = sorted(client.scheduler_info()["workers"])[1]
    client.run(_pretend_numpy, "0.0.1", workers=[odd])
    out = tmp_path / "swept"
    try:
        rc = main([*SWEEP, "--out", str(out), "--scheduler", cluster.scheduler_address])
    finally:
        client.run(_pretend_numpy, None, workers=[odd])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert f"worker {odd}" in err[0] and "package numpy is 0.0.1 on the worker" in err[0]
    assert not out.exists()  # refused before anything was written


def _fail_eight_constrained(on: bool) -> None:
    import benchmarks.harness.groups as ex
    from benchmarks.harness.closed_loop import Loop

    class Failing(Loop):
        def __init__(self, sc, *a, **k):
            if sc.name == "eight_constrained":
                raise RuntimeError("this group cannot run")
            super().__init__(sc, *a, **k)

    ex.Loop = Failing if on else Loop


def test_a_unit_failing_every_try_becomes_failed_runs(scheduler, tmp_path, capsys):
    cluster, client = scheduler
    client.run(_fail_eight_constrained, True)
    out = tmp_path / "swept"
    try:
        rc = main([*SWEEP, "--out", str(out), "--scheduler", cluster.scheduler_address])
    finally:
        client.run(_fail_eight_constrained, False)
    assert rc == 0
    by_status = {(m["scenario"], m["run_status"].split(":")[0]) for m in marks(out)}
    assert by_status == {("eight", "done"), ("eight_constrained", "failed")}
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == RUNS and json.loads((out / "run.json").read_text())["complete"]
    failed = summary[summary["scenario"] == "eight_constrained"]
    assert (failed["steps"] == 0).all() and failed["time_median_s"].map(math.isnan).all()
    assert "RuntimeError: this group cannot run" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flags", "says"),
    [
        (["--cluster", "foo"], "--cluster foo: expected local:N"),
        (["--cluster", "local:0"], "--cluster local:0: N must be >= 1"),
        (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: cannot connect"),
        (["--cluster", "local:2", "--scheduler", "tcp://x:1"], "exclude each other"),
        (["--cluster", "local:100000"], "--cluster local:100000: at most"),
        (["--scheduler", "garbage"], "--scheduler 'garbage': expected PROTOCOL://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:abc"], "'tcp://127.0.0.1:abc': expected PROTOCOL"),
        (["--scheduler", "foo://127.0.0.1:8786"], "'foo://127.0.0.1:8786': expected PROTOCOL"),
        (["--scheduler", "inproc://xyz"], "--scheduler 'inproc://xyz': expected PROTOCOL"),
        (["--scheduler", "tcp://127.0.0.1:99999"], "PORT in 1..65535"),
    ],
)
def test_bad_engine_options_are_one_line(flags, says, tmp_path, capsys):
    out = tmp_path / "never"
    assert main([*SWEEP, "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and "Traceback" not in err[0], err
    assert not out.exists()


def test_the_scheduler_from_the_environment(scheduler, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(cluster_mod.SCHEDULER_ENV, "tcp://127.0.0.1:9")
    assert main([*SWEEP, "--out", str(tmp_path / "never")]) == 2
    assert "$NMPCBENCH_SCHEDULER tcp://127.0.0.1:9: cannot connect" in capsys.readouterr().err
    monkeypatch.setenv(cluster_mod.SCHEDULER_ENV, scheduler[0].scheduler_address)
    out = tmp_path / "swept"
    assert main([*ONE_GROUP, "--out", str(out)]) == 0
    assert [m["where"]["worker"].split(":")[0] for m in marks(out)] == ["tcp"]


@pytest.mark.parametrize("value", ["garbage", "inproc://xyz"])
def test_a_bad_scheduler_in_the_environment_is_one_line(value, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(cluster_mod.SCHEDULER_ENV, value)
    assert main([*SWEEP, "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"$NMPCBENCH_SCHEDULER {value!r}: expected PROTOCOL" in err[0], err
    assert not (tmp_path / "never").exists()


def test_a_server_that_is_not_a_scheduler_is_one_line_at_once(tmp_path, monkeypatch, capsys):
    """A plain HTTP server on 127.0.0.1 says nothing until asked: refused after the handshake's
    wait, not after Dask's connect timeout (or never)."""
    import http.server
    import threading

    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    monkeypatch.setattr(cluster_mod, "HANDSHAKE_TIMEOUT_S", 0.1)
    address = f"tcp://127.0.0.1:{server.server_address[1]}"
    try:
        t0 = time.monotonic()
        rc = main([*SWEEP, "--out", str(tmp_path / "never"), "--scheduler", address])
        took = time.monotonic() - t0
    finally:
        server.shutdown()
        server.server_close()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert f"--scheduler {address}: not a Dask scheduler (the server there sent nothing" in err[0]
    assert took < 5 and not (tmp_path / "never").exists()
