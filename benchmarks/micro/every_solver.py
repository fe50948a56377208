"""Every solver on every model: a few closed-loop steps of each (scenario, solver), one at a time.

``python -m benchmarks.micro.every_solver [--steps N] [--limit S] [--scenario NAME] [--solver NAME]
[--qpsols] [--keep DIR]`` runs ``nmpcbench run SCENARIO --solver NAME`` for every registered solver
that works here (``nmpcbench list``) on one built-in scenario of every model (:data:`SCENARIOS`),
``N`` steps each (``--set duration=N*T``), without the suboptimality reference and with one timed
solve a step. Each run is a subprocess of its own with a wall-time limit of ``S`` seconds, so that
a solver that hangs stops only its own run. ``--qpsols`` adds ``sqp`` with each of its other QP
solvers. It prints one Markdown table, a row per run:

- ``status``: ``ok``; ``failed steps k of n`` (and where the plant state became non-finite);
  ``refused: ...`` (the command's one line, exit status 2: a solver that cannot take the model);
  ``error: ...`` (the last line of any other exit, or the build's failure); ``time limit``;
- ``build s`` and ``median step ms`` (every step's time, failed ones included), from the run's
  ``summary.csv``; ``wall s``: the subprocess's, start-up and imports included;
- ``noise``: lines the run wrote on stderr or stdout other than the command's own (its
  ``results:`` line, its one-line ``nmpcbench:`` warnings and error); with ``--quiet``, anything
  else there (a warning, a library's print-out, a traceback) breaks its one-line output.

Not part of ``make test``: the whole matrix takes tens of minutes.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

#: One built-in scenario of each model.
SCENARIOS = (
    "eight_constrained",
    "cartpole_balance",
    "navigation",
    "quadrotor",
    "quadrotor_figure8",
    "chain_mass_3",
    "cstr",
)
STEPS = 3  # closed-loop steps of each run
LIMIT = 300.0  # s, the wall-time limit of one run
ROOT = Path(__file__).resolve().parents[2]  # the repository: the subprocesses import from it
#: How the command's own lines on stdout and stderr begin (anything else is noise).
OWN = ("results:", "nmpcbench: ")


@dataclass(frozen=True)
class Entry:
    """One solver of the matrix: a registered name and the ``--set`` options it runs with."""

    solver: str
    sets: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return self.solver + "".join(f" {s.split('.', 1)[1]}" for s in self.sets)


@dataclass(frozen=True)
class Row:
    scenario: str
    entry: Entry
    status: str
    build_s: float = float("nan")
    median_ms: float = float("nan")
    wall_s: float = float("nan")
    noise: int = 0


def entries(solvers: list[str] | None, qpsols: bool) -> list[Entry]:
    """The solvers of the matrix: ``solvers`` or every registered one, and with ``qpsols`` sqp
    with each QP solver it may use here other than its default."""
    from solvers.nlpsol.sqp import QPSOLS, SqpOptions
    from solvers.registry import available_solvers

    out = [Entry(s) for s in (solvers or available_solvers())]
    if qpsols:
        default = SqpOptions().qpsol
        out += [Entry("sqp", (f"sqp.qpsol={q}",)) for q in QPSOLS if q != default]
    return out


def command(scenario: str, entry: Entry, steps: int, out: Path) -> list[str]:
    """The ``nmpcbench run`` of one cell: ``steps`` closed-loop steps, one timed solve each."""
    from scenarios import load

    duration = f"{steps * load(scenario).spec.T:.12g}"
    sets = [a for s in (f"duration={duration}", *entry.sets) for a in ("--set", s)]
    return [
        sys.executable, "-m", "benchmarks", "run", scenario, "--solver", entry.solver, *sets,
        "--no-suboptimality", "--quiet", "--rounds", "1", "--max-rounds", "1", "--out", str(out),
    ]  # fmt: skip


def run_one(scenario: str, entry: Entry, steps: int, limit: float, out: Path) -> Row:
    """One cell of the matrix, in a subprocess (its own session, so that a run past ``limit`` is
    killed with whatever it started)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        command(scenario, entry, steps, out),
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        errors="replace",
        start_new_session=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        wall = time.perf_counter() - t0
        return Row(scenario, entry, f"time limit ({limit:g} s)", wall_s=wall)
    wall = time.perf_counter() - t0
    lines = [ln for ln in (stderr + "\n" + stdout).splitlines() if ln.strip()]
    noise = [ln for ln in lines if not ln.startswith(OWN)]
    if proc.returncode != 0:
        last = lines[-1] if lines else f"exit status {proc.returncode}"
        kind = "refused" if proc.returncode == 2 else "error"
        last = last.removeprefix("nmpcbench: error: ")
        return Row(scenario, entry, f"{kind}: {last}", wall_s=wall, noise=len(noise))
    return _from_summary(scenario, entry, out / "summary.csv", wall, len(noise))


def _from_summary(scenario: str, entry: Entry, path: Path, wall: float, noise: int) -> Row:
    """A finished run's row, from its ``summary.csv``."""
    with open(path, newline="") as f:
        (r,) = list(csv.DictReader(f))

    def num(key: str) -> float:
        return float(r[key]) if r.get(key) not in (None, "") else float("nan")

    run_status = r["run_status"]
    if run_status.startswith(("build failed", "replay failed")):
        return Row(scenario, entry, f"error: {run_status}", num("build_time_s"), wall_s=wall,
                   noise=noise)  # fmt: skip
    steps, failures = int(r["steps"]), int(r["failures"])
    status = "ok" if failures == 0 else f"failed steps {failures} of {steps}"
    if run_status != "done":
        status = f"{status}; {run_status}" if failures else run_status
    median_ms = 1e3 * num("time_median_s")
    return Row(scenario, entry, status, num("build_time_s"), median_ms, wall, noise)


def table(rows: list[Row]) -> str:
    """The matrix as a Markdown table."""
    head = "| scenario | solver | status | build s | median step ms | wall s | noise |"
    lines = [head, "|---|---|---|---:|---:|---:|---:|"]
    for r in rows:
        cells = [r.scenario, r.entry.label, r.status.replace("|", "/"), _num(r.build_s, ".2f"),
                 _num(r.median_ms, ".3g"), _num(r.wall_s, ".0f"), str(r.noise)]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _num(v: float, spec: str) -> str:
    return "" if math.isnan(v) else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.micro.every_solver",
        description="every solver on one scenario of every model, a few steps each",
    )
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument(
        "--limit", type=float, default=LIMIT, help=f"a run's time limit, s (default {LIMIT:g})"
    )
    ap.add_argument("--scenario", action="append", help="repeatable; default: one per model")
    ap.add_argument("--solver", action="append", help="repeatable; default: every one")
    ap.add_argument("--qpsols", action="store_true", help="also sqp with its other QP solvers")
    ap.add_argument("--keep", metavar="DIR", help="keep each run's results under DIR (a new one)")
    args = ap.parse_args(argv)
    if args.steps < 1 or not args.limit > 0:
        ap.error("--steps must be >= 1 and --limit > 0")
    from scenarios import load
    from solvers.errors import ConfigError
    from solvers.registry import solver_class

    try:
        scenarios = args.scenario or list(SCENARIOS)
        for s in scenarios:
            load(s)
        for name in args.solver or []:
            solver_class(name)
    except ConfigError as e:
        print(f"every_solver: error: {e}", file=sys.stderr)
        return 2
    cells = [(s, e) for s in scenarios for e in entries(args.solver, args.qpsols)]
    rows = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="every_solver-") as tmp:
        base = Path(args.keep) if args.keep else Path(tmp)
        for i, (scenario, entry) in enumerate(cells):
            out = base / f"{scenario}-{entry.label.replace(' ', '-')}"
            row = run_one(scenario, entry, args.steps, args.limit, out)
            print(f"[{i + 1}/{len(cells)}] {scenario} {entry.label}: {row.status}", file=sys.stderr,
                  flush=True)  # fmt: skip
            rows.append(row)
    print(table(rows))
    print(f"\n{len(rows)} runs of {args.steps} steps in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
