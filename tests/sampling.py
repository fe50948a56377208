"""Sampled steps of a scenario, shared by the tests that compare a solver with IPOPT's optimum."""

from __future__ import annotations

import numpy as np


def sampled_steps(sc, ocp, ip):
    """About five sampled steps of scenario ``sc``: IPOPT's (``ip``) own first closed-loop steps
    from the scenario's initial state (nominal plant), then perturbed states further along the
    reference; each as ``(state, window, warm start, IPOPT's result)``."""
    Np = sc.spec.Np
    refs = sc.reference_trajectory(400 + Np + 1)
    q, warm = np.array(sc.q0), None
    for j in range(3):
        window = refs[j : j + Np + 1]
        best = ip.solve(q, window, warm)
        yield q, window, warm, best
        warm = ocp.shift(best.u)
        q = ocp.predict(best.u, q)[1]
    rng = np.random.default_rng(4)
    for j in (150, 300):
        window = refs[j : j + Np + 1]
        q = refs[j] + rng.normal(scale=[0.05, 0.05, 0.05, 0.2, 0.2, 0.2])
        yield q, window, None, ip.solve(q, window, None)


def robot_scenarios() -> list[str]:
    """The built-in scenarios of the paper's robot (each other model's are checked in its own
    test file, tests/test_model_<name>.py), without those that differ from another only in their
    plant (``robust_*``: the same problem)."""
    from scenarios import load, scenario_names

    return [
        n
        for n in scenario_names()
        if load(n).spec.model == "robot" and not load(n).plant_off_nominal
    ]
