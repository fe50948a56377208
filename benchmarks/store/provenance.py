"""What machine and which versions produced a run (for run.json and the report's header)."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from benchmarks.store.files import strict_json

PACKAGES = (
    "casadi",
    "numpy",
    "scipy",
    "pandas",
    "numba",
    "llvmlite",
    "matplotlib",
    "tqdm",
    "fpdf2",
    "threadpoolctl",
    "nmpcbench",
)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def memory_gib() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return float("nan")


def machine() -> dict[str, Any]:
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "memory_gib": memory_gib(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
    }


def packages() -> dict[str, str]:
    """The installed version of each of :data:`PACKAGES` ("not installed" where it is not)."""
    return dict(_installed_versions())


@functools.cache
def _installed_versions() -> tuple[tuple[str, str], ...]:
    """Read once per process: the versions this process runs with (looking them up scans every
    installed distribution)."""
    out = []
    for name in PACKAGES:
        try:
            out.append((name, importlib.metadata.version(name)))
        except importlib.metadata.PackageNotFoundError:
            out.append((name, "not installed"))
    return tuple(out)


def git_commit() -> str:
    here = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def blas_info() -> list[dict[str, Any]]:
    """The BLAS/OpenMP pools numpy uses and their thread counts (threadpoolctl)."""
    from threadpoolctl import threadpool_info

    return [
        {k: p.get(k) for k in ("internal_api", "num_threads", "version")} for p in threadpool_info()
    ]


# -- fingerprints: what a run solved, so that --resume never mixes two of them ---------------------
def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's content (a CSV reference)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def invocation_fingerprint() -> dict[str, Any]:
    """The part of every run's fingerprint that one invocation shares: commit, CPU, versions."""
    return {"git_commit": git_commit(), "cpu": cpu_model(), "packages": packages()}


def run_fingerprint(
    scenario: dict[str, Any],
    options: dict[str, Any],
    reference_file: str | None,
    suboptimality: bool,
    shared: dict[str, Any],
) -> dict[str, Any]:
    """A run's fingerprint (:data:`~benchmarks.store.schema.RUN_FINGERPRINT_KEYS`), JSON-normal:
    as it reads back from a mark, so that two fingerprints compare with ``==``."""
    fp = {
        "scenario": scenario,
        "options": options,
        "reference_sha256": file_sha256(reference_file) if reference_file else None,
        "suboptimality": bool(suboptimality),
        **shared,
    }
    return json.loads(json.dumps(strict_json(fp), allow_nan=False, sort_keys=True))


def fingerprint_digest(fp: dict[str, Any]) -> str:
    """The SHA-256 of a fingerprint's canonical JSON (run.json keeps this for every planned run)."""
    return hashlib.sha256(json.dumps(fp, sort_keys=True, allow_nan=False).encode()).hexdigest()


_FIELD_NAMES = {  # in the order a difference is looked for
    "scenario": "scenario",
    "options": "option",
    "reference_sha256": "the reference file's SHA-256",
    "suboptimality": "the suboptimality reference",
    "git_commit": "git commit",
    "cpu": "CPU",
    "packages": "package",
    "timing": "timing",
}


def _short(v: Any, width: int = 40) -> str:
    """``v`` as JSON (a string as is), long values cut: ``[75.0, 75.0, 75.0, ...]``."""
    text = v if isinstance(v, str) else json.dumps(v, sort_keys=True)
    if len(text) <= width:
        return text
    close = text[-1] if text[-1] in "]}" else ""
    return text[:width].rstrip(", ") + ", ..." + close if close else text[:width] + "..."


def fingerprint_difference(
    old: dict[str, Any], new: dict[str, Any], template: str = "{name} was {old} and is now {new}"
) -> str | None:
    """The first field in which two fingerprints differ, as words ("scenario Q was [..] and is now
    [..]"; ``template`` words it otherwise), or None when they are equal."""
    if old == new:
        return None
    keys = list(dict.fromkeys([*_FIELD_NAMES, *old, *new]))
    for k in keys:
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        name = _FIELD_NAMES.get(k, k)
        if isinstance(a, dict) and isinstance(b, dict):
            for sub in dict.fromkeys([*a, *b]):
                if a.get(sub, _MISSING) != b.get(sub, _MISSING):
                    return template.format(
                        name=f"{name} {sub}",
                        old=_word(a.get(sub, _MISSING)),
                        new=_word(b.get(sub, _MISSING)),
                    )
        return template.format(name=name, old=_word(a), new=_word(b))
    return "its fingerprint differs"


#: What a worker must share with the client that sends it work (its CPU may differ: recorded)
WORKER_MATCH_KEYS = ("git_commit", "packages")


def worker_difference(client: dict[str, Any], worker: dict[str, Any]) -> str | None:
    """How a worker's :func:`invocation_fingerprint` differs from the client's in commit or
    package versions ("package numpy is 2.1.0 on the worker and 2.0.2 on the client"), or None."""
    return fingerprint_difference(
        {k: client.get(k) for k in WORKER_MATCH_KEYS},
        {k: worker.get(k) for k in WORKER_MATCH_KEYS},
        "{name} is {new} on the worker and {old} on the client",
    )


def host_identity(worker: str) -> dict[str, str]:
    """Where a group of a sweep runs: this host's name, its CPU model, and ``worker`` (a Dask
    worker's address, or ``in-process``); a run mark's ``where``."""
    return {"host": platform.node() or "unknown", "cpu": cpu_model(), "worker": worker}


_MISSING = object()


def _word(v: Any) -> str:
    if v is _MISSING:
        return "absent"
    if v is None:
        return "none"
    return _short(v)
