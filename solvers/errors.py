"""The project's exception hierarchy.

Every error a user can cause (an unknown name, a malformed file, a value out of range) is a
:class:`ConfigError`; the command line prints its message on one line and exits with status 2.
"""

from __future__ import annotations


class NmpcbenchError(Exception):
    """Base of every error nmpcbench raises on purpose."""


class ConfigError(NmpcbenchError):
    """Bad input: unknown scenario/solver/key, ill-typed or out-of-range value, malformed file."""


class SolverBuildError(NmpcbenchError):
    """A backend could not be built for a problem (raised from the backend's own error)."""


class ResultsError(NmpcbenchError):
    """A folder is not a results folder, or is inconsistent with the requested operation."""
