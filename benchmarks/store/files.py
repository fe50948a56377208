"""The files of a results folder: how a table or a JSON document is written and read back.

Every file goes to a temporary name first and is renamed into place (:func:`write_text`), so a
reader never sees half of one. The tables are CSV as pandas writes them (:func:`csv_text`: floats
by :data:`FLOAT_FORMAT`, missing values empty, ``\\n`` line ends); the JSON documents are strict
(:func:`strict_json`: NaN and infinities are ``null``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.store.schema import KEY_COLUMNS
from solvers.errors import ResultsError

FLOAT_FORMAT = "%.9g"  # enough digits to round-trip timings (ns) and states
_KEY_CONVERTERS = {c: str for c in KEY_COLUMNS}  # read as text, never as NaN or numbers


def _atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    """``text`` at ``path``, atomically."""
    _atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented, strict JSON at ``path``, atomically (non-finite numbers: ``null``)."""
    text = json.dumps(strict_json(data), indent=2, allow_nan=False, default=str) + "\n"
    write_text(path, text)


def strict_json(o: Any) -> Any:
    """``o`` with numpy scalars and arrays as Python numbers and lists, tuples and sets as lists,
    and every NaN or infinity as None: what ``json.dumps(..., allow_nan=False)`` accepts."""
    if isinstance(o, dict):
        return {(k if isinstance(k, str) else str(k)): strict_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set, frozenset)):
        return [strict_json(v) for v in o]
    if isinstance(o, np.ndarray):
        return strict_json(o.tolist())
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


def csv_text(df: pd.DataFrame) -> str:
    """A table as the folder's CSV text: floats by :data:`FLOAT_FORMAT`, missing values empty,
    other cells as pandas prints them, quoted where the csv module must, ``\\n`` line ends."""
    return df.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")


def write_csv(path: Path, df: pd.DataFrame) -> None:
    write_text(path, csv_text(df))


def read_table(path: Path, columns: Sequence[str]) -> pd.DataFrame:
    """A CSV table of the folder with at least ``columns``; key columns as text."""
    try:
        df = pd.read_csv(path, converters=_KEY_CONVERTERS)
    except FileNotFoundError:
        raise ResultsError(f"{path}: missing") from None
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError) as e:
        raise ResultsError(f"{path}: unreadable ({str(e).splitlines()[0]})") from None
    if df.empty and not len(df.columns):
        return pd.DataFrame(columns=list(columns))
    lacking = [c for c in columns if c not in df.columns]
    if lacking:
        more = f" and {len(lacking) - 3} more" if len(lacking) > 3 else ""
        raise ResultsError(
            f"{path}: not a results table (no column {', '.join(lacking[:3])}{more})"
        )
    return df


def ends_a_row(path: Path) -> bool:
    """Whether the file ends with a line end, as every table the folder writes does (a row cut
    by a kill, a full disk or a hand still parses, its missing cells as NaN)."""
    try:
        with open(path, "rb") as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"
    except OSError:  # empty: no header either
        return False
