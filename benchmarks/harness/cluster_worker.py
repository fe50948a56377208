"""What runs in a Dask worker process of a sweep (:mod:`benchmarks.harness.cluster` is the client).

A worker runs one group at a time with the same :class:`~benchmarks.harness.groups.GroupRunner` as
an in-process sweep, BLAS at one thread, after checking that its nmpcbench commit and package
versions are the client's (a worker that differs returns :class:`Refused` instead). Here too are
the settings that start the workers of ``--cluster local:N``: Dask's options that would perturb the
timed loops, turned off, and the forkserver that imports the heavy modules once. Dask is imported
only inside the functions, so the client imports this module without it.
"""

from __future__ import annotations

import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any

from benchmarks.harness.groups import GroupOutput, GroupRunner, RunGroup
from benchmarks.harness.timing import TimingPlan
from benchmarks.store.provenance import host_identity, invocation_fingerprint, worker_difference

#: What a worker of ours changes from Dask's defaults: its profiler samples every thread's stack
#: every 10 ms, which would interrupt the timed loops; and a nanny starts its worker with
#: MALLOC_TRIM_THRESHOLD_=65536, which slows IPOPT's steps measurably (glibc then returns
#: memory to the system at every free of a large block). Both off (README: a worker by hand).
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


#: What the server process that forks ``--cluster local:N`` workers imports once, before it forks
#: any (Dask's ``forkserver`` start method, on Linux): each worker, and the one a nanny starts
#: again after a worker died, is still a process of its own, started without the imports a fresh
#: interpreter spends seconds on. Nothing in it starts a thread or opens a solver.
FORKSERVER_PRELOAD = (
    "distributed",
    "pandas",
    "casadi",
    "numba",
    "benchmarks.harness.cluster_worker",
    "solvers.registry",
)


def dask_setup(worker: Any = None) -> None:
    """Run by each ``--cluster local:N`` worker process as it starts (this module is its Dask
    preload, :func:`local_start_config`): Ctrl-C in the terminal reaches every process of its
    group, and the client alone answers it (it closes the workers and prints one line); a worker
    would only print a traceback."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def local_start_config() -> dict[str, Any]:
    """The Dask settings of local workers: each runs :func:`dask_setup` as it starts, and on Linux
    starts from a forkserver that imported :data:`FORKSERVER_PRELOAD` (set here, once per process;
    not where this Dask lacks the means: the workers then import everything themselves)."""
    import dask

    preload = {"distributed.worker.preload": [__name__]}
    if not sys.platform.startswith("linux"):  # macOS's system libraries: not safe in a fork
        return preload
    config = {**preload, "distributed.worker.multiprocessing-method": "forkserver"}
    try:  # Dask's own module; it sets a preload of its own on its first call, replaced here
        from distributed.utils import get_mp_context

        with dask.config.set(config):
            get_mp_context().set_forkserver_preload(list(FORKSERVER_PRELOAD))
    except (ImportError, AttributeError):
        return preload
    return config


@dataclass(frozen=True)
class Refused:
    """What a worker returns instead of running a group when it differs from the client."""

    worker: str
    where: dict[str, str]
    difference: str


_RUNNER: GroupRunner | None = None
_MINE: dict[str, Any] | None = None
_ONE_AT_A_TIME = threading.Lock()  # a worker with several threads still runs one group at a time


def _worker_address() -> str:
    from distributed import get_worker

    return str(get_worker().address)


def _fingerprint() -> dict[str, Any]:
    global _MINE
    if _MINE is None:
        _MINE = invocation_fingerprint()
    return _MINE


def identity(dask_worker: Any = None) -> tuple[dict[str, str], dict[str, Any]]:
    """This worker's place and fingerprint (``client.run`` passes ``dask_worker``)."""
    address = str(dask_worker.address) if dask_worker is not None else _worker_address()
    return host_identity(address), _fingerprint()


def run_group(
    group: RunGroup,
    reference: bool,
    trace: bool,
    client: dict[str, Any],
    timing: TimingPlan | None = None,
) -> GroupOutput | Refused:
    """Run one group in this worker process (a Dask task)."""
    global _RUNNER
    from threadpoolctl import threadpool_limits

    address = _worker_address()
    diff = worker_difference(client, _fingerprint())
    if diff:
        return Refused(address, host_identity(address), diff)
    with _ONE_AT_A_TIME, threadpool_limits(limits=1):
        if _RUNNER is None:
            _RUNNER = GroupRunner(worker=address)
        _RUNNER.timing = timing if timing is not None else TimingPlan()
        return _RUNNER.run(group, reference=reference, trace=trace)
