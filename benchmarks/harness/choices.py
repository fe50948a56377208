"""The points the paper leaves open and the timing rules: recorded in every run.json and report.

Each choice is explained in ``docs/paper.md#choices-where-the-paper-is-open``.
"""

from __future__ import annotations

#: The points the paper leaves open, and what this harness does (docs/paper.md#choices-where-the-paper-is-open).
CHOICES: dict[str, dict[str, str]] = {
    "sampling_time": {
        "value": "T = 0.05 s (simulation), 0.07 s (robot scenarios)",
        "why": "not given for the simulations; 0.05 s reproduces Table 1's RMS",
    },
    "penalty_weight": {
        "value": "mu = 100 for all six limits",
        "why": "mu_i not given; closest to Table 2 for RCPROP at I_max = 20",
    },
    "penalised_stages": {
        "value": "k = 0..Np-1 (terminal state: terminal cost only)",
        "why": "eq. 16 as written; terminal_penalty = true is the variant",
    },
    "move_blocking": {
        "value": "inputs after Nc hold u_{Nc-1} (blocking = hold)",
        "why": "the paper does not say; 'zero' is the alternative",
    },
    "rcprop_Delta_0": {
        "value": "Delta_0 = 0.1 for every input, restarted every step",
        "why": "the paper does not give the initial step size",
    },
    "rcprop_first_step": {
        "value": "u - sign(g) Delta_0 from the warm start, no acceptance test",
        "why": "there is no previous point to compare with",
    },
    "rcprop_convergence": {
        "value": "max |g| <= delta",
        "why": "Algorithm 1 prints max(dH/du) <= delta",
    },
    "rcprop_budget": {
        "value": "I_max reached returns the lowest-cost accepted point; a normal "
        "outcome (budget_exhausted), not a failure",
        "why": "never return an unevaluated step",
    },
    "warm_start": {
        "value": "previous solution shifted by one stage, last input repeated; "
        "zeros at step 0; primal only, the same for every solver",
        "why": "the paper warm starts from prior inputs",
    },
    "failed_step": {
        "value": "a failed step applies the warm start's first input and counts as a "
        "failure; its time counts in the statistics",
        "why": "a failed solve is never a fast one",
    },
    "rms_samples": {
        "value": "every state the controller acted on, the initial state included",
        "why": "eq. 22 does not say which samples",
    },
    "heading_reference": {
        "value": "theta_d = atan2(yd', xd') unwrapped; omega_d its derivative",
        "why": "eq. 23 prints tan(yd'/xd') + k pi",
    },
    "robot_weights": {
        "value": "every solver gets the paper's RCPROP weights; "
        "eight_robot_paper_weights gives each method its own",
        "why": "a fair comparison solves one problem",
    },
    "active_set_hessian": {
        "value": "Gauss-Newton (custom hess_lag = lam_f J_r' J_r)",
        "why": "exact-Hessian sqpmethod diverged or threw from Np = 20-50",
    },
    "run_length": {"value": "one period P", "why": "the paper does not give the run length"},
}

TIMING = {
    "timer": "time.perf_counter_ns() around solver.solve(state, reference window, warm start) "
    "alone, the same for every solver; ratios use this wall time",
    "solver_time": "the solver's own t_wall_total (CasADi record_time) stored beside it; "
    "ratio_solver_median is the ratio on the solvers' own clocks (a compiled loop, which has no "
    "clock of its own, counts its wall time)",
    "call_cost": "each run's fixed per-call cost: the median of 51 timed solves of a trivial step "
    "(at rest on a reference at rest, zero warm start, J = 0 at the start), after its loop",
    "timed_region": "per solver, what the timed call holds (the report's settings section)",
    "gc": "garbage collection off inside the timed region",
    "blas_threads": "BLAS/OpenMP pools limited to 1 thread (threadpoolctl) for the whole sweep",
    "cold_step": "the first step (cold caches) is kept in every statistic and reported alone",
    "failed_steps": "failed steps count in the time statistics and in failures",
    "build_time": "building/compiling a solver is timed apart (build_time_s), never in a step",
    "ratios": "ratio_* is a run's time over RCPROP's at the scenario's own RCPROP options in the "
    "same scenario and swept scenario keys; a sweep of one solver's option varies that solver "
    "alone (the others run once per remaining settings, RCPROP's base run is kept)",
    "replay": "a scenario with replay = SOLVER solves that solver's recorded closed-loop states "
    "(each step warm-started from its shifted plan of the step before) instead of a plant: every "
    "solver solves the same problems; rows say mode = replay",
    "suboptimality": "a tight reference re-solves each step to max|g| <= 1e-10 (best of a warm "
    "start from the answer under test and a cold start) after its loop has finished: a compiled "
    "Newton method on the shared cost and exact gradient, IPOPT at tol 1e-10 with hard limits or "
    "where Newton converges from neither start; never while a loop is timed",
}
