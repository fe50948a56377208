"""Shared test set-up: a third-party solver distribution on the path, as if it were installed; the
committed results folders the report's tests read; the units of work of ``make test``.

``tests/plugin_dist`` holds the package ``nmpcbench_toy`` and its distribution metadata (an entry
point in the ``nmpcbench.solvers`` group). With it on ``sys.path`` the registry finds ``toy_lbfgs``
exactly as it would find a pip-installed plugin, so the conformance suite covers it too.

Bytecode is cached even where ``PYTHONDONTWRITEBYTECODE`` is set: pytest rewrites the asserts of
every module of a distribution that registers a pytest plugin (Hypothesis: about a hundred
modules), and without its cache each test process parses and rewrites them all again, about a
second each. The cache (``__pycache__``, ignored by git) changes nothing a test sees.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.dont_write_bytecode = False

# One OpenBLAS thread in every test process and every process a test starts, as the harness
# itself limits the BLAS pools for a whole sweep (threadpoolctl): on a machine with few cores, a
# second thread per process only spins beside the test worker next to it. The variable is read
# when OpenBLAS loads, which is after this (numpy is not imported yet: checked below).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "numpy" in sys.modules:  # a plugin imported it first: limit the pools already loaded
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")

PLUGIN_DIST = Path(__file__).resolve().parent / "plugin_dist"
if str(PLUGIN_DIST) not in sys.path:
    sys.path.insert(0, str(PLUGIN_DIST))

#: Results folders written by the real runner and committed, for the report's tests that need only
#: tables (``make test-data`` rewrites them; ``tests/data/make_results.py`` says what each holds).
DATA = Path(__file__).resolve().parent / "data"


def _committed(name: str) -> Path:
    """``tests/data/NAME``, checked readable by this tree's store (tests copy it before changing
    anything in it)."""
    from benchmarks.store import ResultsFolder
    from solvers.errors import ResultsError

    folder = DATA / name
    try:
        ResultsFolder(folder).read()
    except ResultsError as e:
        pytest.fail(f"{e}: rewrite the committed results folders with `make test-data`")
    return folder


@pytest.fixture(scope="session")
def small_results() -> Path:
    """``eight`` for 1 s, RCPROP and IPOPT with the suboptimality reference, RCPROP's step 7
    marked failed."""
    return _committed("results-small")


@pytest.fixture(scope="session")
def tiny_results() -> Path:
    """RCPROP alone on ``eight`` for 0.2 s (four steps), none failed."""
    return _committed("results-tiny")


@pytest.fixture(scope="session")
def replayed_results() -> Path:
    """RCPROP replaying its own closed loop on ``eight`` for 0.2 s (what ``--precision-from``
    reads); of the same commit and machine as ``tiny_results``."""
    return _committed("results-replayed")


@pytest.fixture(scope="session")
def study_results() -> Path:
    """A work-precision study without the suboptimality reference: RCPROP and IPOPT on ``eight``
    for 0.2 s, each over a ladder of one rung, the scenario given a 300-character description."""
    return _committed("results-study")


#: Test files that share what a test process warms up once (matplotlib and its fonts, the drawing
#: modules, fpdf2, pypdf and Pillow): one unit of work between them, run by one worker.
SHARED_WORKER = {
    "test_report.py": "report",
    "test_report_files.py": "report",
    "test_report_failures.py": "report",
    "test_precision_report.py": "report",
    "test_report_layout.py": "report",
}


def pytest_collection_modifyitems(config, items):
    """The units of work ``make test`` hands its workers (pytest-xdist's ``--dist loadgroup``):
    a test file each, so that its module fixtures are built once, the files of
    :data:`SHARED_WORKER` one unit between them."""
    if not getattr(config.option, "loadgroup", False):  # set in each worker by pytest-xdist
        return
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            name = item.path.name
            item.add_marker(pytest.mark.xdist_group(SHARED_WORKER.get(name, name)))
