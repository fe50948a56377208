"""How far one measurement's ratios move when it is made again, and whether its intervals say so.

``python -m benchmarks.micro.reproduce [--repeats K] [--rounds R] [SCENARIO ...]`` measures each
scenario's group (RCPROP, IPOPT, the active set, Gauss-Newton, RTI; the suboptimality reference off)
K times in this process, each time with new solver instances, as ``nmpcbench run`` times a group
(:mod:`benchmarks.harness.timing`). For every (scenario, solver) it prints the K median ratios to
RCPROP, their spread (largest over smallest), and how many of the K within-run intervals hold the
K measurements' median: with the bootstrap alone (:func:`~benchmarks.store.intervals.ratio_interval`
with no allowance) and with the allowance the intervals carry
(:data:`~benchmarks.store.intervals.RUN_TO_RUN`). The last line gives the smallest allowance that
would make 95% of the intervals hold their median on the machine it ran on.

The K measurements run minutes apart at most; five separate ``make bench`` runs are the test the
allowance is meant to pass (docs/timing.md).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.harness.groups import GroupRunner, plan_groups
from benchmarks.harness.plan import plan
from benchmarks.harness.timing import BLOCK, ROUNDS, timing_plan
from benchmarks.store.intervals import RUN_TO_RUN, ratio_interval, resampled_medians

SOLVERS = ["rcprop", "ipopt", "active_set", "gauss_newton", "rti"]


def measure(
    scenarios: list[str], repeats: int, rounds: int, max_rounds: int | None = None
) -> dict[str, list[dict]]:
    """Per scenario, ``repeats`` measurements of its group: per solver, its timings (s)."""
    from threadpoolctl import threadpool_limits

    out: dict[str, list[dict]] = {}
    runner = GroupRunner(timing=timing_plan(rounds, BLOCK, max_rounds))  # one probe, as in a sweep
    with threadpool_limits(limits=1):
        for k in range(repeats):
            for scen in scenarios:
                runs = plan([scen], SOLVERS, ["suboptimality=false"])
                (group,) = plan_groups(runs, rotate=True)
                t0 = time.perf_counter()
                o = runner.run(group, reference=False, trace=False)
                out.setdefault(scen, []).append(
                    {d.key.solver: d.out.timings * 1e-9 for d in o.runs}
                )
                rounds_used = max(d.timing["rounds"] for d in o.runs)
                disturbed = max(d.timing["disturbed_share"] for d in o.runs)
                print(
                    f"  {scen} measurement {k + 1}: {time.perf_counter() - t0:.1f} s, up to "
                    f"{rounds_used:.1f} solves a step, up to {disturbed:.0%} of a run's steps "
                    "without an undisturbed solve",
                    flush=True,
                )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.micro.reproduce")
    ap.add_argument("scenarios", nargs="*", default=["eight", "eight_constrained", "eight_heading"])
    ap.add_argument("--repeats", type=int, default=6)
    ap.add_argument("--rounds", type=int, default=ROUNDS)
    ap.add_argument("--max-rounds", type=int, default=None)
    args = ap.parse_args()
    data = measure(args.scenarios, args.repeats, args.rounds, args.max_rounds)
    misses: list[float] = []  # per interval: the allowance it would need to hold the median
    held = {0.0: 0, RUN_TO_RUN: 0}
    total = 0
    for scen, reps in data.items():
        base_us = [float(np.median(np.fmin.reduce(r["rcprop"], axis=1))) * 1e6 for r in reps]
        print(f"{scen:18s} rcprop        median step (us) {' '.join(f'{v:.4g}' for v in base_us)}")
        for s in SOLVERS[1:]:
            points, bounds = [], []
            for rep in reps:
                draws = resampled_medians([rep["rcprop"], rep[s]])
                theta = float(
                    np.median(np.fmin.reduce(rep[s], axis=1))
                    / np.median(np.fmin.reduce(rep["rcprop"], axis=1))
                )
                points.append(theta)
                bounds.append((theta, draws[1] / draws[0]))
            med = float(np.median(points))
            for theta, ratio_draws in bounds:
                total += 1
                for allowance in held:
                    lo, hi = ratio_interval(theta, ratio_draws, allowance)
                    held[allowance] += lo <= med <= hi
                lo, hi = ratio_interval(theta, ratio_draws, 0.0)
                need = max(lo / med, med / hi, 1.0) - 1.0
                misses.append(need)
            p = np.array(points)
            print(
                f"{scen:18s} {s:13s} ratios {' '.join(f'{v:.4g}' for v in p)}  "
                f"spread x{p.max() / p.min():.3f}"
            )
    for allowance, n in held.items():
        print(f"intervals holding their median, allowance {allowance:.1%}: {n} of {total}")
    need95 = float(np.quantile(misses, 0.95))
    print(f"smallest allowance for 95% of the intervals to hold their median: {need95:.1%}")


if __name__ == "__main__":
    main()
