"""The machine's state between two blocks of timed solves: a short pointer chase.

On this project's virtual machine the solvers' speed switches, for tens of milliseconds to seconds
at a time, between two levels: in the slow one a small compiled kernel (RCPROP, the Gauss-Newton
loop) takes up to about twice as long and a CasADi call less so: the caches this process shares
with other guests of the host are being used by them. A pointer chase through a :data:`PROBE_BYTES` array (one
dependent load after the other, each a likely miss in the first-level cache) slows down by the
same factor in the same spells, while arithmetic alone does not; a reading takes microseconds. :class:`Probe` reads it before and after every block
(:class:`~benchmarks.harness.timing.GroupTiming`), and a block between two readings within
:data:`DISTURBED_ABOVE` of the fastest reading so far counts as undisturbed.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

#: The chased array: larger than the first-level cache, small enough that one reading evicts
#: little of what a solver keeps in the second level.
PROBE_BYTES = 256 * 1024
#: Dependent loads per reading.
PROBE_LOADS = 1000
#: A reading this much above the fastest one so far marks a disturbed spell.
DISTURBED_ABOVE = 0.5
#: Readings taken when a probe is made, so that its fastest reading is known before the first block.
WARM_READINGS = 20


@njit(cache=True)
def _chase(idx: np.ndarray, n: int) -> int:
    j = 0
    for _ in range(n):
        j = idx[j]
    return j


class Probe:
    """Readings of the pointer chase (ns) and the fastest one so far."""

    def __init__(self) -> None:
        n = PROBE_BYTES // 8
        order = np.random.default_rng(0).permutation(n).astype(np.int64)
        self._next = np.empty(n, dtype=np.int64)  # one cycle through every entry, in random order
        self._next[order[:-1]] = order[1:]
        self._next[order[-1]] = order[0]
        self.best = math.inf
        for _ in range(WARM_READINGS):
            self.read()

    def read(self) -> float:
        """One reading (ns): the faster of two chases after one untimed chase, which brings the
        array back into the caches whatever ran before (a reading is of the machine, not of what
        the last block evicted); it lowers :attr:`best` when it is the fastest yet."""
        _chase(self._next, PROBE_LOADS)
        t = math.inf
        for _ in range(2):
            t0 = time.perf_counter_ns()
            _chase(self._next, PROBE_LOADS)
            t = min(t, time.perf_counter_ns() - t0)
        self.best = min(self.best, t)
        return t

    def undisturbed_array(self, readings: np.ndarray) -> np.ndarray:
        """Per reading: whether it is within :data:`DISTURBED_ABOVE` of the fastest so far."""
        return readings <= (1.0 + DISTURBED_ABOVE) * self.best
