"""The measurement of a group's runs: interleaved blocks, rotated orders, repeated rounds.

A group's runs (one scenario and base settings, every solver and rung of it,
:class:`~benchmarks.harness.groups.RunGroup`) are timed side by side, so that a drift of the machine's
speed falls on all of them alike and a ratio compares solves made close together:

- **block**: :attr:`TimingPlan.block` consecutive steps of one run, solved back to back: a solver's
  data stays in the caches within a block (switching solver at every step evicts it and makes
  every solve slower, by a different share for each solver);
- **round**: every block of every run once. In round 1 the closed loops themselves advance block
  by block, each timing its steps inline; later rounds solve every recorded step again from the
  inputs it had in the loop (measured state, reference window, warm start), with the same timer;
- **order**: in round ``r`` at block ``b`` the runs go in the group's order rotated by ``r + b``,
  reversed in every other round (ABBA), so that no run always follows the same one or always
  runs first after a switch;
- **disturbed blocks**: a short probe of the machine (:mod:`benchmarks.harness.probe`) is read
  before and after every block. After :attr:`TimingPlan.rounds` rounds, the blocks that have not
  yet run once between two undisturbed readings run again, in the same interleaved order, until
  each has or :attr:`TimingPlan.max_rounds` rounds are spent; a step left without an undisturbed
  solve is counted (``disturbed_share``) and the report warns about it.

Each step's time is the **fastest** of its timed solves. The solves of one step do the same work on
the same inputs, so what tells them apart is the machine: other jobs, interrupts, and on this
project's virtual machine spells of tens of milliseconds to seconds in which a small compiled
kernel runs up to about twice as slow and a CasADi call less so (the caches it shares with
other guests are in use). Such a spell changes a ratio however closely the solvers are interleaved,
since it does not slow them alike; the fastest of repeats, at least one of them outside such a
spell, is the time least disturbed by it (the hanging-chain benchmark of Kouzoupis et al. keeps
each step's minimum over 5 runs for the same reason).

Each re-solved input is compared with the loop's (``resolve_max_du``: 0 when every repeat returned
the same input, bit for bit), so what was timed is what was assessed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.errors import ConfigError

if TYPE_CHECKING:  # the command line reads this module's defaults without importing CasADi
    from benchmarks.harness.closed_loop import Loop

#: Timed solves of every step (the loop's own and R - 1 re-solves).
ROUNDS = 3
#: The most rounds a block runs to get one undisturbed solve (the default of ``--max-rounds``).
MAX_ROUNDS_DEFAULT = 9
#: Steps per block.
BLOCK = 40
#: The most rounds a measurement may ask for (more is taken for a typo).
MAX_ROUNDS = 100


def timing_plan(
    rounds: int, block: int, max_rounds: int | None = None, what: str = "--rounds"
) -> TimingPlan:
    """A checked :class:`TimingPlan` (ConfigError naming the option otherwise); ``max_rounds``
    None: :data:`MAX_ROUNDS_DEFAULT`, or ``rounds`` if that is more."""
    if not 1 <= rounds <= MAX_ROUNDS:
        raise ConfigError(f"{what} must be between 1 and {MAX_ROUNDS}, got {rounds}")
    if block < 1:
        raise ConfigError(f"--block must be >= 1, got {block}")
    if max_rounds is None:
        max_rounds = max(rounds, MAX_ROUNDS_DEFAULT)
    if not rounds <= max_rounds <= MAX_ROUNDS:
        raise ConfigError(
            f"--max-rounds must be between {what} ({rounds}) and {MAX_ROUNDS}, got {max_rounds}"
        )
    return TimingPlan(rounds, block, max_rounds)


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
    """How a group's runs are timed (:mod:`benchmarks.harness.timing`): ``rounds`` timed solves of
    every step, in blocks of ``block`` steps, and up to ``max_rounds`` for a block until one of its
    rounds ran undisturbed."""

    rounds: int = ROUNDS
    block: int = BLOCK
    max_rounds: int = MAX_ROUNDS_DEFAULT

    def describe(self) -> dict[str, str]:
        """run.json's ``timing`` entries of this measurement."""
        return {
            "rounds": f"at least {self.rounds} timed solves of every step: the closed loop's own, "
            f"then re-solves of the recorded step from the inputs it had; a block without a solve "
            f"between two undisturbed probe readings is solved again, up to {self.max_rounds} "
            "times; a step's time is the fastest of its solves (the least disturbed by the machine)",
            "block": f"a group's runs (one scenario and settings, every solver and rung) take "
            f"turns in blocks of {self.block} consecutive steps, in an order rotated at every "
            "block and reversed in every other round (ABBA)",
            "probe": "before and after every block, a pointer chase through 256 KB (the faster of "
            "two); a block is undisturbed when both readings are within 50% of the fastest",
            "interval": "95% interval of a two-level bootstrap (the rounds and blocks of 10 steps "
            "drawn with replacement, 2000 resamples, fixed seed), centred on the run's figure; a "
            "ratio draws the same rounds and blocks for both runs (paired) and is widened by the "
            "run-to-run allowance",
            "noise": "each run's noise_rel: the median over its steps of 1.4826 MAD / median of "
            "the step's first timed solves; disturbed_share: its steps without an undisturbed "
            "solve; above 0.10 either way, its ratios are not to be trusted",
        }


def order(n_runs: int, round_: int, block: int) -> list[int]:
    """The runs' order in round ``round_`` (0-based) at block ``block``: rotated by
    ``round_ + block``, reversed in odd rounds."""
    k = (round_ + block) % max(n_runs, 1)
    runs = list(range(k, n_runs)) + list(range(k))
    return runs[::-1] if round_ % 2 else runs


class GroupTiming:
    """One group's measurement in progress: its loops, the next round to run and, per run and
    block, whether a solve of it ran between two calm probe readings.

    :meth:`run_round` runs the next of the first :attr:`TimingPlan.rounds` rounds (the first one
    advances the loops themselves), :meth:`finish` the extra rounds of the blocks that never ran
    undisturbed, then leaves each loop its timings and, per step, ``undisturbed``. A sweep may run
    the rounds of several groups in turn (:meth:`~benchmarks.harness.groups.GroupRunner.run_groups`),
    so that a group's rounds lie further apart than its own duration.
    """

    def __init__(self, loops: list[Loop], plan: TimingPlan, probe: Any) -> None:
        self.loops, self.plan, self.probe = loops, plan, probe
        self.n_blocks = -(-max((lp.n for lp in loops), default=0) // plan.block)
        # per run and block: the calmest round's probe reading (the slower of the two around it)
        self.reading = np.full((len(loops), self.n_blocks), np.inf)
        self.next_round = 0
        self._live: list[int] = []

    @property
    def rounds_done(self) -> bool:
        """Whether the first :attr:`TimingPlan.rounds` rounds have run."""
        return self.next_round >= self.plan.rounds

    def _cell(self, i: int, b: int, r: int) -> None:
        lp, B = self.loops[i], self.plan.block
        before = self.probe.read()
        if r == 0:
            lp.advance((b + 1) * B)
        else:
            lp.resolve(b * B, (b + 1) * B, lp.resolved[r - 1])
        self.reading[i, b] = min(self.reading[i, b], max(before, self.probe.read()))

    @property
    def calm(self) -> np.ndarray:
        """Per run and block: whether one of its rounds ran between two calm readings, judged
        against the fastest reading so far (which later blocks may lower)."""
        return self.probe.undisturbed_array(self.reading)

    def _round(self, r: int, extra: bool) -> None:
        calm = self.calm
        for b in range(self.n_blocks):
            for i in order(len(self.loops), r, b):
                if r == 0:
                    self._cell(i, b, 0)
                elif (
                    i in self._live
                    and not (extra and calm[i, b])
                    and b * self.plan.block < self.loops[i].steps_done
                ):
                    self._cell(i, b, r)

    def run_round(self) -> None:
        """The next of the first :attr:`TimingPlan.rounds` rounds."""
        r = self.next_round
        self._round(r, extra=False)
        if r == 0:
            self._live = [i for i, lp in enumerate(self.loops) if lp.failure is None]
            for i in self._live:
                lp = self.loops[i]
                lp.resolved = [
                    np.full(lp.steps_done, np.nan) for _ in range(self.plan.max_rounds - 1)
                ]
        self.next_round += 1

    def finish(self) -> None:
        """The extra rounds, then each loop's timings and ``undisturbed`` steps."""
        while not self.rounds_done:
            self.run_round()
        for r in range(self.plan.rounds, self.plan.max_rounds):
            if self.calm[self._live].all():
                break
            self._round(r, extra=True)
        calm = self.calm
        for i, lp in enumerate(self.loops):
            lp.resolved = [t for t in lp.resolved if np.isfinite(t).any()]
            lp.undisturbed = np.repeat(calm[i], self.plan.block)[: lp.steps_done]


def new_probe() -> Any:
    """A :class:`~benchmarks.harness.probe.Probe` (imported here: the command line reads this
    module without numba)."""
    from benchmarks.harness.probe import Probe

    return Probe()
