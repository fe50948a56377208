"""The measurement of a unit's runs: interleaved blocks, rotated orders, repeated rounds.

A unit's runs (one scenario and base settings, every solver and rung of it,
:class:`~benchmarks.harness.units.Unit`) are timed side by side, so that a drift of the machine's
speed falls on all of them alike and a ratio compares solves made close together:

- **block**: :attr:`TimingPlan.block` consecutive steps of one run, solved back to back: a solver's
  data stays in the caches within a block (switching solver at every step evicts it and makes
  every solve slower, by a different share for each solver);
- **round**: every block of every run once. In round 1 the closed loops themselves advance block
  by block, each timing its steps inline; rounds 2..R solve every recorded step again from the
  inputs it had in the loop (measured state, reference window, warm start), with the same timer;
- **order**: in round ``r`` at block ``b`` the runs go in the unit's order rotated by ``r + b``,
  reversed in every other round (ABBA), so that no run always follows the same one or always
  runs first after a switch.

Each step's time is the **fastest** of its R timed solves. The solves of one step do the same work
on the same inputs, so what tells them apart is the machine: other jobs, interrupts, and on this
project's virtual machine spells of tens of milliseconds to seconds in which a small compiled
kernel runs twice as slow and a CasADi call about 1.4 times as slow. Such a spell changes a ratio
however closely the solvers are interleaved, since it does not slow them alike; the fastest of
repeats spread over the whole measurement is the time least disturbed by it (the hanging-chain
benchmark of Kouzoupis et al. keeps each step's minimum over 5 runs for the same reason).

Each re-solved input is compared with the loop's (``resolve_max_du``: 0 when every repeat returned
the same input, bit for bit), so what was timed is what was assessed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from solvers.errors import ConfigError

if TYPE_CHECKING:  # the command line reads this module's defaults without importing CasADi
    from benchmarks.harness.closed_loop import Loop

#: Timed solves of each step (the loop's own and R - 1 re-solves).
ROUNDS = 3
#: Steps per block.
BLOCK = 40
#: The most rounds a measurement may ask for (more is taken for a typo).
MAX_ROUNDS = 100


def timing_plan(rounds: int, block: int, what: str = "--rounds") -> TimingPlan:
    """A checked :class:`TimingPlan` (ConfigError naming the option otherwise)."""
    if not 1 <= rounds <= MAX_ROUNDS:
        raise ConfigError(f"{what} must be between 1 and {MAX_ROUNDS}, got {rounds}")
    if block < 1:
        raise ConfigError(f"--block must be >= 1, got {block}")
    return TimingPlan(rounds, block)


def pin_cpu(cpu: int) -> None:
    """Run this process on CPU ``cpu`` alone (``--cpu``; Linux's ``sched_setaffinity``), so that
    the scheduler never moves a timed loop to another core and its caches."""
    if not hasattr(os, "sched_setaffinity"):
        raise ConfigError("--cpu: this platform cannot pin a process to a CPU")
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        raise ConfigError(f"--cpu must be one of this process's CPUs {allowed}, got {cpu}")
    os.sched_setaffinity(0, {cpu})


@dataclass(frozen=True)
class TimingPlan:
    """How a unit's runs are timed: ``rounds`` timed solves of each step, in blocks of ``block``
    steps (:mod:`benchmarks.harness.timing`)."""

    rounds: int = ROUNDS
    block: int = BLOCK

    def describe(self) -> dict[str, str]:
        """run.json's ``timing`` entries of this measurement."""
        return {
            "rounds": f"{self.rounds} timed solves of every step: the closed loop's own, then "
            f"{self.rounds - 1} re-solves of the recorded step from the inputs it had; a step's "
            "time is the fastest of them (the least disturbed by the machine)",
            "block": f"a unit's runs (one scenario and settings, every solver and rung) take "
            f"turns in blocks of {self.block} consecutive steps, in an order rotated at every "
            "block and reversed in every other round (ABBA)",
            "interval": "95% percentile interval of a block bootstrap (blocks of 10 steps, 2000 "
            "resamples, fixed seed); a ratio resamples the same blocks of both runs (paired)",
            "noise": "each run's noise_rel: the median over its steps of 1.4826 MAD / median of "
            "the step's timed solves; above 0.10 its ratios are not to be trusted",
        }


def order(n_runs: int, round_: int, block: int) -> list[int]:
    """The runs' order in round ``round_`` (0-based) at block ``block``: rotated by
    ``round_ + block``, reversed in odd rounds."""
    k = (round_ + block) % max(n_runs, 1)
    runs = list(range(k, n_runs)) + list(range(k))
    return runs[::-1] if round_ % 2 else runs


def time_unit(loops: list[Loop], plan: TimingPlan) -> None:
    """Advance every loop of a unit to its end and re-solve its steps, interleaved as the module
    says; each loop then holds its timings (:meth:`~benchmarks.harness.closed_loop.Loop.timings`)."""
    n_blocks = -(-max((lp.n for lp in loops), default=0) // plan.block)
    for b in range(n_blocks):
        for i in order(len(loops), 0, b):
            loops[i].advance((b + 1) * plan.block)
    live = [lp for lp in loops if lp.failure is None]
    for lp in live:
        lp.resolved = [np.full(lp.steps_done, np.nan) for _ in range(plan.rounds - 1)]
    for r in range(1, plan.rounds):
        for b in range(n_blocks):
            for i in order(len(loops), r, b):
                lp = loops[i]
                if lp.failure is None:
                    lp.resolve(b * plan.block, (b + 1) * plan.block, lp.resolved[r - 1])
