"""Shared test set-up: a third-party solver distribution on the path, as if it were installed.

``tests/plugin_dist`` holds the package ``nmpcbench_toy`` and its distribution metadata (an entry
point in the ``nmpcbench.solvers`` group). With it on ``sys.path`` the registry finds ``toy_lbfgs``
exactly as it would find a pip-installed plugin, so the conformance suite covers it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

PLUGIN_DIST = Path(__file__).resolve().parent / "plugin_dist"
if str(PLUGIN_DIST) not in sys.path:
    sys.path.insert(0, str(PLUGIN_DIST))
