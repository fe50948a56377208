"""Micro-benchmark fixtures (the problems and representative states are in ``points.py``)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    """BLAS/OpenMP pools at one thread, as in every measured run."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield
