"""The results folder's CSV text: floats by FLOAT_FORMAT, missing cells empty, quotes where the csv
module needs them, ``\\n`` line ends, for every kind of column."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from benchmarks.store.files import FLOAT_FORMAT, csv_text

EVERY_KIND = (
    "f,i,nullable,b,text,obj\n"
    "1,0,1,True,plain,x\n"
    ",1,,False,,1.5\n"
    '-0,2,3,True,"a, comma",\n'
    'inf,3,4,True,"a ""quote""",3\n'
    '-inf,4,5,False,"new\nline",\n'
    "1.23456789e-300,5,6,False,,y\n"
    "1.23456789e+10,6,7,True,ünïcode,True\n"
)


def test_every_kind_of_cell_is_written_exactly() -> None:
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
    assert csv_text(df) == EVERY_KIND


def test_an_empty_table_is_its_header() -> None:
    df = pd.DataFrame({"a": pd.Series([], dtype=float), "b": pd.Series([], dtype=object)})
    assert csv_text(df) == "a,b\n"


@pytest.mark.parametrize("seed", [0, 1])
def test_random_floats_are_written_by_float_format(seed: int) -> None:
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(rng.standard_normal((200, 3)) * 10.0 ** rng.integers(-12, 12, (200, 3)))
    df.iloc[::7, 1] = np.nan
    rows = [",".join("" if math.isnan(v) else FLOAT_FORMAT % v for v in r) for r in df.to_numpy()]
    assert csv_text(df) == "\n".join(["0,1,2", *rows]) + "\n"
