"""The simulated plant of a closed loop: the controller's model, or the mismatch its scenario says.

Built once per run from the scenario alone (:mod:`scenarios.plant` draws everything from its seed),
so that every solver of a scenario meets the same plant. At each step ``j`` the loop measures the
state (:meth:`Plant.measure`: the true state plus the step's noise and the bias), hands the solver's
input to :meth:`Plant.actuate` (which returns the input that reaches the actuators at this step,
``delay`` samples late) and steps the plant with it (:meth:`Plant.step`: the gain, the plant's own
parameters and integration, then the step's disturbance). Without a plant key set this is the
controller's own model, step for step the same numbers.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from scenarios import Scenario
from scenarios import plant as plant_keys


class Plant:
    """One run's plant, with every draw made for ``n`` steps (see the module's docstring)."""

    def __init__(self, sc: Scenario, n: int) -> None:
        self.model = plant_keys.plant_model(sc)
        self.T = sc.spec.T
        self.integrator = plant_keys.integrator(sc)
        self.substeps = sc.plant_substeps
        self.gain = plant_keys.gains(sc)
        self.offsets = plant_keys.measurement_offsets(sc, n)
        self.kicks = plant_keys.disturbances(sc, n)
        #: the inputs on their way, oldest first: the first ``delay`` steps apply the controller
        #: model's steady input (:meth:`~solvers.problem.model.Model.input_reference`)
        steady = np.asarray(sc.spec.system.input_reference(), dtype=float)
        self.pending = deque(steady.copy() for _ in range(sc.delay))

    def measure(self, j: int, q: np.ndarray) -> np.ndarray:
        """The state the controller measures at step ``j`` when the plant is at ``q``."""
        return q + self.offsets[j]

    def actuate(self, u: np.ndarray) -> np.ndarray:
        """The input that reaches the actuators now, ``u`` being the one computed now: ``u``
        itself, or with a delay of d samples the one computed d steps ago."""
        if not self.pending:
            return u
        self.pending.append(u)
        return self.pending.popleft()

    def step(self, j: int, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The plant's state one sample after step ``j``, from ``q`` under the input ``u`` (held
        over the sample, times the actuator gain)."""
        h = self.T / self.substeps
        applied = self.gain * u
        for _ in range(self.substeps):
            q = self.model.plant_step(q, applied, h, self.integrator)
        return q if self.kicks is None else q + self.kicks[j]
