"""The tight reference's two methods side by side: Newton against IPOPT, per solve, by horizon.

``python -m benchmarks.micro.optimum`` solves the same perturbed states of ``eight`` (the
reference trajectory plus Gaussian noise, cold start) with :class:`~benchmarks.harness.optimum.
Optimum` by each method, ``Np:Nc`` = 6:3, 20:10, 50:25 and 100:50, and prints the median time
per step of each (over ``--repeats`` passes, after one warm-up pass), their ratio, the largest
relative difference of the costs, and how many steps Newton left to IPOPT (fallbacks).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from benchmarks.harness.optimum import Optimum
from scenarios import load
from solvers.problem.ocp import OCP

HORIZONS = ((6, 3), (20, 10), (50, 25), (100, 50))
NOISE = (0.05, 0.05, 0.05, 0.2, 0.2, 0.2)  # m, m, rad, m/s, m/s, rad/s


def _states(sc, Np: int, n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    refs = sc.reference_trajectory(20 * n + Np + 1)
    rng = np.random.default_rng(1)
    at = range(0, 20 * n, 20)
    states = np.array([refs[j] + rng.normal(scale=NOISE) for j in at])
    return states, [refs[j : j + Np + 1] for j in at]


def _per_step(ref: Optimum, states, windows, repeats: int) -> tuple[float, np.ndarray]:
    none = [None] * len(states)
    costs = ref.costs(states, windows, none)  # warm-up: numba, CasADi, IPOPT's first call
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ref.costs(states, windows, none)
        times.append((time.perf_counter() - t0) / len(states))
    return float(np.median(times)), costs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10, help="perturbed states per horizon")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes per method")
    args = parser.parse_args(argv)
    sc = load("eight")
    print("Np  Nc  newton_ms  ipopt_ms  ipopt/newton  max_rel_diff  newton_fallbacks")
    for Np, Nc in HORIZONS:
        ocp = OCP(dataclasses.replace(sc.spec, Np=Np, Nc=Nc))
        states, windows = _states(sc, Np, args.steps)
        newton = Optimum(ocp, "newton")
        t_n, a = _per_step(newton, states, windows, args.repeats)
        t_i, b = _per_step(Optimum(ocp, "ipopt"), states, windows, args.repeats)
        rel = float(np.max(np.abs(a - b) / np.abs(b)))
        print(
            f"{Np:<3d} {Nc:<3d} {t_n * 1e3:9.3f}  {t_i * 1e3:8.3f}  {t_i / t_n:12.1f}  "
            f"{rel:12.1e}  {newton.fallbacks:16d}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
