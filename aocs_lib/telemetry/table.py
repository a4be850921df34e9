"""Any satellite's telemetry as a plain table -> the telemetry Dataset the fits read.

A table has one row per measurement and the columns of :data:`TABLE_COLUMNS`:

============  =====  ========  ==================================================
column        units  required  meaning
============  =====  ========  ==================================================
``time_utc``  UTC    yes       measurement time: ISO-8601 text (a zone offset is
                               converted, none means UTC) or datetime64
``sun_x``     1      yes       Sun direction in body axes, x (any norm)
``sun_y``     1      yes       ... y
``sun_z``     1      yes       ... z
``mag_x``     nT     no        magnetic field measured in body axes, x
``mag_y``     nT     no        ... y (the three together or none)
``mag_z``     nT     no        ... z
============  =====  ========  ==================================================

Other columns are ignored.  :func:`read_table` takes a ``pandas.DataFrame`` or a
CSV file with a header line and returns the Dataset that
:func:`aocs_lib.telemetry.frames.read_frames` returns for SatNOGS frames:
``sun_body`` normalised, ``sun_valid`` (all True: a table row is a measurement),
``mag_body`` in mG (1 mG = 100 nT, the frames' unit), ``data_source = "table"``.
A table is complete or refused: a missing column, a value that is not a number
(NaN included), a zero Sun vector, a time that does not parse or a repeated time
is a ``ValueError`` naming the column and the row.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

__all__ = ["Column", "TABLE_COLUMNS", "read_table", "is_table"]


@dataclass(frozen=True)
class Column:
    """One column of the telemetry table.

    Attributes
    ----------
    name : str
    units : str
        Of the values in the table.
    long_name : str
    required : bool
    variable : str
        Telemetry Dataset variable it fills (vector columns fill one ``axis``).
    to_variable : float
        Factor from the table's units to the variable's.
    """

    name: str
    units: str
    long_name: str
    required: bool
    variable: str
    to_variable: float = 1.0


#: the telemetry table's schema, declared once (validation, docs and attrs read it)
TABLE_COLUMNS = (
    Column(
        "time_utc", "UTC", "measurement time (ISO-8601 or datetime64; no zone = UTC)", True, "time"
    ),
    *(
        Column(f"sun_{a}", "1", f"Sun direction in body axes, {a} (any norm)", True, "sun_body")
        for a in "xyz"
    ),
    *(
        Column(f"mag_{a}", "nT", f"magnetic field in body axes, {a}", False, "mag_body", 0.01)
        for a in "xyz"
    ),
)

#: units of the Dataset variables the table fills (those of the frames path)
VARIABLE_ATTRS = {
    "sun_body": {"units": "1", "long_name": "Sun direction in body axes (normalised)"},
    "mag_body": {"units": "mG", "long_name": "magnetometer, body axes (table nT / 100)"},
}


def _columns(variable):
    return [c for c in TABLE_COLUMNS if c.variable == variable]


def _expected():
    req = [c.name for c in TABLE_COLUMNS if c.required]
    opt = [f"{c.name} [{c.units}]" for c in TABLE_COLUMNS if not c.required]
    return f"expected {', '.join(req)} and optionally {', '.join(opt)}"


def is_table(source) -> bool:
    """Is ``source`` a telemetry table (a DataFrame, or a CSV file whose header names
    ``time_utc``) rather than SatNOGS frames?"""
    if isinstance(source, pd.DataFrame):
        return True
    if isinstance(source, (str, os.PathLike)) and os.path.isfile(source):
        try:
            with open(source, encoding="utf-8-sig") as f:
                for line in f:
                    if line.strip():
                        return "time_utc" in [c.strip().strip('"') for c in line.split(",")]
        except (UnicodeDecodeError, OSError):
            return False  # not a text table; the frames reader says what it is
    return False


def _numbers(df, name):
    raw = df[name]
    x = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(x)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"telemetry table column {name!r} row {df.index[i]!r}: {raw.iloc[i]!r} is not a "
            f"finite number ({int(bad.sum())} such rows); a table row must be complete"
        )
    return x


def _times(df):
    raw = df["time_utc"]
    t = pd.to_datetime(raw, utc=True, format="ISO8601", errors="coerce")
    bad = t.isna().to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"telemetry table column 'time_utc' row {df.index[i]!r}: cannot read "
            f"{raw.iloc[i]!r} as a UTC time (ISO-8601, e.g. '2022-01-10T18:00:00Z')"
        )
    t64 = t.dt.tz_convert(None).to_numpy().astype("datetime64[ns]")
    _, first, counts = np.unique(t64, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = t64[first[counts > 1][0]]
        rows = [df.index[i] for i in np.flatnonzero(t64 == dup)]
        raise ValueError(
            f"telemetry table column 'time_utc': rows {rows} have the same time {dup}; "
            "one measurement per time"
        )
    return t64


def read_table(source):
    """Telemetry table (DataFrame or CSV path) -> telemetry Dataset (dim ``time``).

    Parameters
    ----------
    source : pandas.DataFrame, or path of a CSV file with a header line
        Columns of :data:`TABLE_COLUMNS`.

    Returns
    -------
    xarray.Dataset
        ``sun_body`` (unit vectors), ``sun_valid``, ``mag_body`` [mG] when the table
        has the magnetometer; rows sorted by time; attrs ``data_source = "table"``,
        ``source`` (the path, if any), ``n_rows``.

    Raises
    ------
    ValueError
        For a missing column, a value that is not a finite number, a zero Sun vector,
        an unreadable or repeated time (naming the column and the row), or no rows.
        Rows are named by the DataFrame's index label (for a CSV file: 0 is the
        first line after the header).
    """
    path = ""
    if isinstance(source, pd.DataFrame):
        df = source
    elif isinstance(source, (str, os.PathLike)):
        path = str(source)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"telemetry table {path} not found")
        try:
            df = pd.read_csv(path, dtype={"time_utc": str}, encoding="utf-8-sig")
        except (ValueError, UnicodeDecodeError) as exc:  # pandas' parser errors are ValueErrors
            raise ValueError(f"{path}: not a readable CSV table ({exc})") from None
    else:
        raise ValueError(
            f"telemetry table source is a {type(source).__name__}; expected a pandas "
            "DataFrame or the path of a CSV file"
        )
    try:
        return _table_dataset(df, path)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}" if path else str(exc)) from None


def _table_dataset(df, path):
    df = df.rename(columns=lambda c: str(c).strip())
    missing = [c.name for c in TABLE_COLUMNS if c.required and c.name not in df.columns]
    if missing:
        raise ValueError(f"telemetry table has no column {missing}; {_expected()}")
    mag = [c.name for c in _columns("mag_body")]
    have = [m for m in mag if m in df.columns]
    if have and len(have) < len(mag):
        raise ValueError(
            f"telemetry table has magnetometer column(s) {have} but not "
            f"{[m for m in mag if m not in have]}; give all three or none"
        )
    if len(df) == 0:
        raise ValueError(f"telemetry table{' ' + path if path else ''} has no rows")
    time = _times(df)
    sun = np.stack([_numbers(df, c.name) for c in _columns("sun_body")], axis=1)
    norm = np.linalg.norm(sun, axis=1)
    if (norm == 0).any():
        i = int(np.flatnonzero(norm == 0)[0])
        raise ValueError(
            f"telemetry table row {df.index[i]!r}: Sun vector (sun_x, sun_y, sun_z) is zero; "
            "leave out rows without a Sun direction (e.g. in eclipse)"
        )
    variables = {
        "sun_body": (("time", "axis"), sun / norm[:, None], VARIABLE_ATTRS["sun_body"]),
        "sun_valid": ("time", np.ones(len(df), bool), {"units": "1", "long_name": "table row"}),
    }
    if have:
        cols = _columns("mag_body")
        b = np.stack([_numbers(df, c.name) * c.to_variable for c in cols], axis=1)
        variables["mag_body"] = (("time", "axis"), b, VARIABLE_ATTRS["mag_body"])
    ds = xr.Dataset(
        variables,
        coords={
            "time": ("time", time, {"long_name": "measurement time (UTC)"}),
            "axis": ["x", "y", "z"],
        },
    ).sortby("time")
    ds.attrs.update(
        {
            "title": "telemetry table",
            "source": path,
            "data_source": "table",
            "n_rows": int(len(df)),
            "columns": ", ".join(c.name for c in TABLE_COLUMNS if c.name in df.columns),
        }
    )
    return ds
