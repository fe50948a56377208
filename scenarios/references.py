"""Reference trajectories of the paper's experiments, sampled on a time grid.

Each function returns an ``(n, 6)`` array ``[x, y, theta, vx, vy, omega]`` (velocities in the robot
frame, like the state) for the times ``t`` (s) and period ``P`` (s).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np


def eight(t: np.ndarray, P: float) -> np.ndarray:
    """Eq. 21: ``xd = -2 sin(2 pi t/P)``, ``yd = sin(4 pi t/P)``, ``vd = (xd', yd')``, heading zero."""
    a, b = 2 * np.pi / P, 4 * np.pi / P
    out = np.zeros((len(t), 6))
    out[:, 0] = -2 * np.sin(a * t)
    out[:, 1] = np.sin(b * t)
    out[:, 3] = -2 * a * np.cos(a * t)
    out[:, 4] = b * np.cos(b * t)
    return out


def eight_heading(t: np.ndarray, P: float) -> np.ndarray:
    """Eq. 23: ``xd = 0.5 sin(4 pi t/P)``, ``yd = 1.5 sin(2 pi t/P)``, facing along the path.

    The paper prints ``theta_d = tan(yd'/xd') + k pi``; it is read as the direction of travel,
    ``atan2(yd', xd')`` unwrapped to stay continuous (a choice: docs/paper.md#choices-where-the-paper-is-open), so that ``vxd = |vd| > 0`` and
    ``vyd = 0`` hold in the robot frame. ``omega_d`` is its exact time derivative.
    """
    a, b = 4 * np.pi / P, 2 * np.pi / P
    dx, dy = 0.5 * a * np.cos(a * t), 1.5 * b * np.cos(b * t)
    ddx, ddy = -0.5 * a * a * np.sin(a * t), -1.5 * b * b * np.sin(b * t)
    out = np.zeros((len(t), 6))
    out[:, 0] = 0.5 * np.sin(a * t)
    out[:, 1] = 1.5 * np.sin(b * t)
    out[:, 2] = np.unwrap(np.arctan2(dy, dx))
    out[:, 3] = np.hypot(dx, dy)
    out[:, 5] = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    return out


REFERENCES: dict[str, Callable[[np.ndarray, float], np.ndarray]] = {
    "eight": eight,
    "eight_heading": eight_heading,
}


# -- a reference from a data file ---------------------------------------------------------------
CSV_COLUMNS = ("t", "x", "y", "theta", "vx", "vy", "omega")


def is_file_reference(reference: str) -> bool:
    """Whether a scenario's ``reference`` names a CSV file rather than a built-in trajectory."""
    return reference.lower().endswith(".csv")


@functools.lru_cache(maxsize=16)
def _read_csv(path: str, mtime_ns: int) -> np.ndarray:
    import pandas as pd

    from solvers.errors import ConfigError

    try:
        df = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as e:
        raise ConfigError(f"reference file {path}: cannot read: {e}".splitlines()[0]) from None
    missing = [c for c in CSV_COLUMNS if c not in df.columns]
    if missing:
        raise ConfigError(
            f"reference file {path}: missing column(s) {', '.join(missing)}; "
            f"needs {', '.join(CSV_COLUMNS)}"
        )
    try:
        data = df[list(CSV_COLUMNS)].to_numpy(dtype=float)
    except ValueError:
        raise ConfigError(f"reference file {path}: every value must be a number") from None
    if len(data) < 2 or not np.all(np.isfinite(data)):
        raise ConfigError(f"reference file {path}: needs two or more rows of finite numbers")
    if not np.all(np.diff(data[:, 0]) > 0):
        raise ConfigError(f"reference file {path}: t must increase strictly")
    return data


def from_csv(path: str, t: np.ndarray) -> np.ndarray:
    """A tabulated reference (columns :data:`CSV_COLUMNS`, velocities in the robot frame) sampled
    at ``t`` by linear interpolation; before the first row and after the last it holds that row."""
    from pathlib import Path

    from solvers.errors import ConfigError

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"reference file {path} does not exist")
    data = _read_csv(str(p), p.stat().st_mtime_ns)
    return np.column_stack([np.interp(t, data[:, 0], data[:, i]) for i in range(1, 7)])
