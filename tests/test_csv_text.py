"""The results folder's CSV writer gives pandas's own text for every kind of column."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from benchmarks.store.folder import FLOAT_FORMAT, csv_text


def _pandas(df: pd.DataFrame) -> str:
    return df.to_csv(index=False, float_format=FLOAT_FORMAT)


def test_every_kind_of_cell_is_written_as_pandas_writes_it() -> None:
    df = pd.DataFrame(
        {
            "f": [1.0, math.nan, -0.0, math.inf, -math.inf, 1.234567890123e-300, 12345678901.0],
            "i": np.arange(7, dtype=np.int64),
            "nullable": pd.array([1, None, 3, 4, 5, 6, 7], dtype="Int64"),
            "b": [True, False, True, True, False, False, True],
            "text": pd.array(
                ["plain", None, "a, comma", 'a "quote"', "new\nline", "", "ünïcode"],
                dtype="string",
            ),
            "obj": ["x", 1.5, None, 3, math.nan, "y", True],
        }
    )
    assert csv_text(df) == _pandas(df)


def test_an_empty_table_is_its_header() -> None:
    df = pd.DataFrame({"a": pd.Series([], dtype=float), "b": pd.Series([], dtype=object)})
    assert csv_text(df) == _pandas(df) == "a,b\n"


@pytest.mark.parametrize("seed", [0, 1])
def test_random_floats_round_trip_as_pandas_writes_them(seed: int) -> None:
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(rng.standard_normal((200, 3)) * 10.0 ** rng.integers(-12, 12, (200, 3)))
    df.iloc[::7, 1] = np.nan
    assert csv_text(df) == _pandas(df)
