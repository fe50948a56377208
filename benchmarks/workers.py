"""Worker processes that never outlive the command that started them.

The reference solves run in spawned processes (nothing of CasADi's or numba's state is forked);
the report's figures in forked ones where the platform allows it (:func:`fork_pool`). If the
command is killed outright (SIGKILL, the OOM killer), a pool's workers would otherwise stay
behind, idle, holding memory: here each worker asks the kernel for SIGTERM when its parent dies
(Linux ``prctl``), and elsewhere watches its parent from a thread.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

_PR_SET_PDEATHSIG = 1


def _die_with(parent: int) -> None:
    # Ctrl-C reaches every process of the terminal's group: the command alone answers it (it
    # shuts its pools down and prints one line), a worker would only print a traceback. A worker
    # started by start_forked() had SIGINT blocked until here, so none reached it before this.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM) == 0:
                if os.getppid() != parent:  # the parent died before prctl took effect
                    os._exit(0)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes (nothing of this process's CasADi, numba or
    matplotlib state is forked) that exit when this process does."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_die_with,
        initargs=(os.getpid(),),
    )


def can_fork() -> bool:
    """Whether :func:`fork_pool` may be used here and now: on Linux (macOS's system libraries are
    not safe to use in a forked child), from a process with no other thread running (a lock held
    by another thread at the fork would stay held in the child forever)."""
    return (
        sys.platform.startswith("linux")
        and "fork" in multiprocessing.get_all_start_methods()
        and threading.active_count() == 1
    )


def _die_with_then(parent: int, prepare: Callable[[], None]) -> None:
    _die_with(parent)
    prepare()


def start_forked(pool: ProcessPoolExecutor) -> None:
    """Fork every worker of ``pool`` (from :func:`fork_pool`) now, with SIGINT blocked meanwhile:
    the workers inherit the block until their initializer ignores SIGINT, so a Ctrl-C between the
    fork and the initializer never reaches them; in this process it is delivered after the fork."""
    held = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if held else None
    try:
        pool.submit(int)  # a fork pool starts all of its workers at its first task
    finally:
        if held:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def fork_pool(workers: int, prepare: Callable[[], None] | None = None) -> ProcessPoolExecutor:
    """A pool of ``workers`` forked processes (they start with what this process has imported;
    each runs ``prepare`` first, if given) that exit when this process does. Start it from the main
    thread, before other threads."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("fork"),
        initializer=_die_with if prepare is None else _die_with_then,
        initargs=(os.getpid(),) if prepare is None else (os.getpid(), prepare),
    )
