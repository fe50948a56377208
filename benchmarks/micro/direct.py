"""Direct loops: what each solver costs with no harness around it, in the same process.

The harness times ``solver.solve(state, window, warm)`` (:mod:`benchmarks.harness.closed_loop`). Whatever
that call adds to the bare solver is overhead charged to the solver. Here the same closed loop (same
scenario, warm start, plant) is run again, timing only the bare call:

- IPOPT and active set: the CasADi ``nlpsol`` object, built from the shared problem with the
  backend's own native options, called as ``f(x0=..., p=..., lbx=..., ...)``; timed together with
  reading the input out of CasADi (``direct+readout``), which every loop must do before it can
  apply the input and which the backend's ``solve`` does inside the timed call, and, for
  information, the call alone (``direct``); the status (``stats()``) is read after the timer in
  both, as the backend does;
- the compiled backends (RCPROP, Gauss-Newton, RTI and any other with ``entry``): the compiled
  entry their ``solve`` calls, which writes the step's state and reference window into the
  parameter vector and runs the loop, called with the backend's own buffer table (``entry``); and
  the loop alone on a parameter vector packed before the timer (``kernel``, the numba dispatcher
  unboxing each of its six or seven arrays);
- RCPROP's floor: ``I_max + 1`` (21) bare cost-and-gradient evaluations through the same function
  pointer the kernel calls, from one compiled loop at the step's state and warm start.

``python -m benchmarks.micro.direct`` prints each solver's median step through the harness over the
direct loop's (aim: within 1.3x of the bare call with the same readout, for every call path) and
RCPROP's over the 21 evaluations' (aim: within 2x); harness and direct loops alternate, repeat by
repeat, and the ratio is the median of the per-repeat ratios.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numba import njit

from benchmarks.harness.closed_loop import run_closed_loop
from scenarios import Scenario, load
from solvers.base import NoOptions, Solver, SolveResult, SolverInfo, Status
from solvers.compiled.ccall import call_fg
from solvers.compiled.rcprop_kernel import rprop_solve
from solvers.nlpsol.backend import quiet_stdout, shooting_path
from solvers.problem.ocp import OCP
from solvers.registry import SOLVERS, make_solver, register

AIM_PEER = 1.3  # harness / the bare call with the same readout, every call path
AIM_RCPROP = 2.0  # RCPROP through the harness / 21 bare cost-and-gradient evaluations
NLPSOL_SOLVERS = ("ipopt", "active_set")
COMPILED_SOLVERS = ("rcprop", "gauss_newton", "rti")


@njit(cache=True)
def cost_grad_n(fg, w, p, grad, n):
    """``n`` evaluations of the cost-and-gradient at address ``fg`` in one compiled loop."""
    total = 0.0
    for _ in range(n):
        total += call_fg(fg, w.ctypes.data, p.ctypes.data, grad.ctypes.data)
    return total


class NullSolver(Solver):
    """Returns the warm start unchanged: what the closed-loop runner costs around a solve."""

    info: ClassVar[SolverInfo] = SolverInfo(
        name="null",
        description=(
            "Returns the warm start unchanged: what the closed-loop runner costs around a solve."
        ),
        options=NoOptions,
        notes="does nothing; measures the runner's own cost per step",
    )

    def __init__(self, ocp: OCP, options: Mapping[str, Any]) -> None:
        super().__init__(ocp, options)
        self._zeros = np.zeros(ocp.spec.n_u)

    def solve(
        self, state: np.ndarray, ref_window: np.ndarray, warm: np.ndarray | None
    ) -> SolveResult:
        return SolveResult(self._zeros if warm is None else warm, 0.0, Status.CONVERGED, 0)


@contextmanager
def null_solver_registered() -> Iterator[str]:
    """The null solver in the registry for the ``with`` block only (``nmpcbench list`` never shows
    it); yields its name."""
    register(NullSolver)
    try:
        yield NullSolver.info.name
    finally:
        SOLVERS.pop(NullSolver.info.name, None)


@dataclass
class Loop:
    """Per-step wall times (s) of one closed loop, and whether every solve succeeded."""

    times: np.ndarray
    ok: bool

    @property
    def median(self) -> float:
        return float(np.median(self.times))


def _closed_loop(sc: Scenario, ocp: OCP, step) -> Loop:
    """The harness's closed loop with ``step(q, window, warm) -> (u, ok, seconds)`` as the solve."""
    n, Np = sc.n_steps, sc.spec.Np
    refs = sc.reference_trajectory(n + Np + 1)
    q = np.array(sc.q0, dtype=float)
    warm = np.zeros(ocp.spec.n_u)
    times = np.empty(n)
    ok = True
    for j in range(n):
        u, good, times[j] = step(q, refs[j : j + Np + 1], warm)
        ok &= good
        warm = ocp.shift(u)
        q = ocp.model.plant_step(q, u[:3], sc.spec.T)
    return Loop(times, ok)


def nlpsol_stepper(sc: Scenario, ocp: OCP, solver: str, readout: bool = False):
    """A bare ``nlpsol`` call with the backend's options, single shooting as the backend's default.

    With ``readout`` the timer also covers what any loop must do with the answer before it can
    apply it: read the input out of CasADi (the first Python work after a solve runs on cold
    caches, whatever it is). The status is read after the timer either way, as the backend does.
    """
    backend = make_solver(solver, ocp, sc.solver_options(solver))
    if shooting_path(backend.options.get("shooting", "single"), ocp) != "single":
        raise ValueError("the direct loop covers single shooting only")
    nlp = ocp.nlp_single()
    with quiet_stdout():
        f = ca.nlpsol(
            f"direct_{solver}",
            backend.PLUGIN,
            {k: nlp[k] for k in ("x", "p", "f", "g")},
            backend.native(nlp),
        )
    bounds = {k: ca.DM(nlp[k]) for k in ("lbx", "ubx", "lbg", "ubg")}  # as the backend does
    p = np.empty(ocp.spec.n_p)

    def step(q, window, warm):
        p[:6] = q
        p[6:] = window.ravel()
        t0 = time.perf_counter_ns()
        sol = f(x0=warm, p=p, **bounds)
        if readout:
            x = sol["x"].full().ravel()
        t1 = time.perf_counter_ns()
        if not readout:
            x = sol["x"].full().ravel()
        status = f.stats()["return_status"]
        return x, status in backend.STATUS_MAP, (t1 - t0) * 1e-9

    return step


def rcprop_kernel(sc: Scenario, ocp: OCP):
    """The rcprop backend (built as the harness builds it) and a check that calling its kernel
    directly returns what its ``solve`` returns."""
    backend = make_solver("rcprop", ocp, sc.solver_options("rcprop"))
    q, ref = np.array(sc.q0, float), sc.reference_trajectory(sc.spec.Np + 1)
    fg, p, opt, trace = backend.kernel_inputs(q, ref)
    w0 = np.zeros(ocp.spec.n_u)
    if not np.array_equal(backend.solve(q, ref, None).u, rprop_solve(fg, w0, p, opt, trace)[0]):
        raise RuntimeError("the direct RCPROP kernel call no longer matches the rcprop backend")
    return backend


def kernel_stepper(sc: Scenario, ocp: OCP, solver: str):
    """A bare call of a compiled backend's kernel (its inputs prepared outside the timer), checked
    to return what the backend's ``solve`` returns."""
    backend = (
        rcprop_kernel(sc, ocp)
        if solver == "rcprop"
        else make_solver(solver, ocp, sc.solver_options(solver))
    )
    kernel = backend.kernel
    q, ref = np.array(sc.q0, float), sc.reference_trajectory(sc.spec.Np + 1)
    first, *rest = backend.kernel_inputs(q, ref)
    if not np.array_equal(
        backend.solve(q, ref, None).u, kernel(first, np.zeros(ocp.spec.n_u), *rest)[0]
    ):
        raise RuntimeError(f"the direct {solver} kernel call no longer matches the backend")

    def step(q, window, warm):
        first, *rest = backend.kernel_inputs(q, window)
        t0 = time.perf_counter_ns()
        w = kernel(first, warm, *rest)[0]
        t1 = time.perf_counter_ns()
        return w, bool(np.all(np.isfinite(w))), (t1 - t0) * 1e-9

    return step


def entry_stepper(sc: Scenario, ocp: OCP, solver: str):
    """A bare call of the compiled entry a compiled backend's ``solve`` calls (the parameter write
    and the loop, in compiled code), checked to return what the backend's ``solve`` returns."""
    backend = make_solver(solver, ocp, sc.solver_options(solver))
    f, table = backend.entry
    q, ref = np.array(sc.q0, float), sc.reference_trajectory(sc.spec.Np + 1)
    w0 = np.zeros(ocp.spec.n_u)
    if not np.array_equal(backend.solve(q, ref, None).u, f(table, w0, q, ref)[0]):
        raise RuntimeError(f"the direct {solver} entry call no longer matches the backend")

    def step(q, window, warm):
        t0 = time.perf_counter_ns()
        w = f(table, warm, q, window)[0]
        t1 = time.perf_counter_ns()
        return w, bool(np.all(np.isfinite(w))), (t1 - t0) * 1e-9

    return step


def cost_grad_stepper(sc: Scenario, ocp: OCP):
    """``I_max + 1`` bare cost-and-gradient evaluations at the step's state and warm start; the loop
    itself follows RCPROP's solution so that the states are the same as RCPROP's."""
    backend = rcprop_kernel(sc, ocp)
    n_eval = int(backend.options["I_max"]) + 1
    grad = np.empty(ocp.spec.n_u)

    def step(q, window, warm):
        fg, p, opt, trace = backend.kernel_inputs(q, window)
        t0 = time.perf_counter_ns()
        cost_grad_n(fg, warm, p, grad, n_eval)
        t1 = time.perf_counter_ns()
        w = rprop_solve(fg, warm, p, opt, trace)[0]
        return w, True, (t1 - t0) * 1e-9

    return step


def harness_loop(sc: Scenario, ocp: OCP, solver: str) -> Loop:
    """The same closed loop through :func:`benchmarks.harness.closed_loop.run_closed_loop` (no reference)."""
    out = run_closed_loop(sc, solver, "direct", ocp, None)
    return Loop(out.steps["solve_time_s"].to_numpy(float), bool(out.steps["success"].all()))


def direct_loop(
    sc: Scenario, ocp: OCP, solver: str, readout: bool = False, packed: bool = False
) -> Loop:
    """The bare loop of ``solver``: ``nlpsol`` for IPOPT/active set; for a compiled one its entry,
    or with ``packed`` its kernel on a parameter vector packed before the timer."""
    if solver in COMPILED_SOLVERS:
        step = kernel_stepper if packed else entry_stepper
        stepper = step(sc, ocp, solver)
    else:
        stepper = nlpsol_stepper(sc, ocp, solver, readout)
    return _closed_loop(sc, ocp, stepper)


def cost_grad_loop(sc: Scenario, ocp: OCP) -> Loop:
    """21 bare cost-and-gradient evaluations per step along RCPROP's closed loop."""
    return _closed_loop(sc, ocp, cost_grad_stepper(sc, ocp))


@dataclass
class Comparison:
    scenario: str
    solver: str
    versus: str  # "direct", "direct+readout", "entry", "kernel" or "21 cost_grad"
    harness_s: float  # median over repeats of the harness's median step
    other_s: float
    ratio: float  # median over repeats of (harness median / other median)
    aim: float  # NaN: for information, no aim
    ok: bool  # every solve of every loop succeeded


def compare(scenarios: list[str], repeats: int = 5, duration: float = 6.0) -> list[Comparison]:
    """Harness against direct loops, alternating repeat by repeat, in this process."""
    out = []
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        for name in scenarios:
            sc = load(name).with_overrides({"duration": duration}, name)
            ocp = OCP(sc.problem())
            pairs = []
            for s in NLPSOL_SOLVERS:
                pairs.append((s, "direct", partial(direct_loop, sc, ocp, s), math.nan))
                pairs.append(
                    (s, "direct+readout", partial(direct_loop, sc, ocp, s, True), AIM_PEER)
                )
            for s in COMPILED_SOLVERS:
                pairs.append((s, "entry", partial(direct_loop, sc, ocp, s), AIM_PEER))
                pairs.append((s, "kernel", partial(direct_loop, sc, ocp, s, packed=True), AIM_PEER))
            pairs.append(("rcprop", "21 cost_grad", partial(cost_grad_loop, sc, ocp), AIM_RCPROP))
            for solver, versus, other, aim in pairs:
                h, o, ratios, ok = [], [], [], True
                harness_loop(sc, ocp, solver)  # warm-up: builds, first calls
                other()
                for _ in range(repeats):
                    a, b = harness_loop(sc, ocp, solver), other()
                    h.append(a.median)
                    o.append(b.median)
                    ratios.append(a.median / b.median)
                    ok &= a.ok and b.ok
                out.append(
                    Comparison(
                        name,
                        solver,
                        versus,
                        float(np.median(h)),
                        float(np.median(o)),
                        float(np.median(ratios)),
                        aim,
                        ok,
                    )
                )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.micro.direct", description=__doc__.splitlines()[0]
    )
    parser.add_argument("scenarios", nargs="*", default=["eight", "eight_constrained"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=6.0, help="seconds of each loop")
    args = parser.parse_args(argv)
    from tabulate import tabulate

    from benchmarks.store.provenance import machine

    rows = [
        [
            c.scenario,
            c.solver,
            c.versus,
            c.harness_s * 1e6,
            c.other_s * 1e6,
            c.ratio,
            f"<= {c.aim:g}" if math.isfinite(c.aim) else "-",
            ("-" if not math.isfinite(c.aim) else "yes" if c.ratio <= c.aim else "NO")
            + ("" if c.ok else " (failed solves)"),
        ]
        for c in compare(args.scenarios, args.repeats, args.duration)
    ]
    m = machine()
    print(
        f"# direct loops, {m['cpu']}, {m['cores']} cores; {args.repeats} repeats of "
        f"{args.duration:g} s loops; medians of per-step times"
    )
    print(
        tabulate(
            rows,
            headers=[
                "scenario",
                "solver",
                "versus",
                "harness_us",
                "other_us",
                "ratio",
                "aim",
                "within",
            ],
            floatfmt=".3g",
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
