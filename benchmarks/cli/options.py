"""The option groups that ``run`` and ``measure`` share: the plan's size limits and the timing."""

from __future__ import annotations

import argparse

from solvers.errors import ConfigError


def add_limits(p: argparse.ArgumentParser) -> None:
    """The plan's size limits (a plan beyond one is taken for a typo and refused)."""
    from benchmarks.harness.plan import PlanLimits

    d = PlanLimits()
    p.add_argument(
        "--max-runs",
        type=int,
        default=d.max_runs,
        metavar="N",
        help=f"refuse a plan of more runs (default {d.max_runs})",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        default=d.max_steps,
        metavar="N",
        help=f"refuse a run of more closed-loop steps (default {d.max_steps})",
    )
    p.add_argument(
        "--max-horizon",
        type=int,
        default=d.max_horizon,
        metavar="N",
        help=f"refuse a prediction horizon Np above N (default {d.max_horizon})",
    )


def limits(args: argparse.Namespace):
    """The checked :class:`~benchmarks.harness.plan.PlanLimits` of ``args``."""
    from benchmarks.harness.plan import PlanLimits

    for name in ("max_runs", "max_steps", "max_horizon"):
        if getattr(args, name) < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return PlanLimits(args.max_runs, args.max_steps, args.max_horizon)


def add_timing(p: argparse.ArgumentParser, rounds: str | None) -> None:
    """How every step is timed (docs/timing.md); ``rounds``: the option of the round count."""
    from benchmarks.harness.timing import BLOCK, MAX_ROUNDS_DEFAULT, ROUNDS

    if rounds is not None:
        p.add_argument(
            rounds,
            type=int,
            default=ROUNDS,
            metavar="R",
            help=f"timed solves of every step, interleaved with the group's other runs "
            f"(default {ROUNDS}): the loop's own, then R - 1 re-solves; a step's time is the "
            "fastest",
        )
    p.add_argument(
        "--max-rounds",
        type=int,
        default=None,
        metavar="R",
        help=f"timed solves of a block at most, while none of them ran between two calm probe "
        f"readings (default {MAX_ROUNDS_DEFAULT})",
    )
    p.add_argument(
        "--block",
        type=int,
        default=BLOCK,
        metavar="N",
        help=f"steps of one run solved back to back before the next run's turn (default {BLOCK})",
    )
    p.add_argument(
        "--cpu",
        type=int,
        default=None,
        metavar="N",
        help="pin the command's process to CPU N (Linux), so that no timed loop changes core",
    )


def timing(args: argparse.Namespace, rounds: int, what: str):
    """The checked timing plan of ``args``, this process pinned to ``--cpu`` if given."""
    from benchmarks.harness.timing import pin_cpu, timing_plan

    plan = timing_plan(rounds, args.block, args.max_rounds, what)
    if args.cpu is not None:
        pin_cpu(args.cpu)
    return plan
