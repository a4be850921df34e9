"""Plain telemetry tables: the schema, conversion to the telemetry Dataset of the frames
path, refusal of incomplete tables, and the authority: the synthetic truth's Sun vectors
written as a table reconstruct to the frames' result within the reported errors."""

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from aocs_lib.io import data_path
from aocs_lib.papers import p2
from aocs_lib.telemetry import read_frames, read_table, read_telemetry, reconstruct
from aocs_lib.telemetry.synthetic import compare_with_truth, truth_as_table
from aocs_lib.telemetry.table import TABLE_COLUMNS, is_table

FRAMES = str(data_path("bugsat1", "bugsat1_synthetic_frames.json"))
FRAMES_CSV = str(data_path("bugsat1", "bugsat1_synthetic_frames.csv"))
TLES = str(data_path("bugsat1", "bugsat1_synthetic_tle.txt"))
TRUTH = str(data_path("bugsat1", "bugsat1_synthetic_truth.nc"))


def _table(n=6):
    rng = np.random.default_rng(4)
    sun = rng.normal(size=(n, 3)) * rng.uniform(0.5, 3.0, (n, 1))  # any norm
    return pd.DataFrame(
        {
            "time_utc": [
                f"2022-01-10T18:{13 + 15 * i // 60:02d}:{15 * i % 60:02d}Z" for i in range(n)
            ],
            "sun_x": sun[:, 0],
            "sun_y": sun[:, 1],
            "sun_z": sun[:, 2],
            "mag_x": 20000.0 + np.arange(n),
            "mag_y": -5000.0,
            "mag_z": 30000.0,
            "comment": "ignored",
        }
    )


def test_schema_is_declared_once_with_units():
    assert [c.name for c in TABLE_COLUMNS] == [
        "time_utc",
        "sun_x",
        "sun_y",
        "sun_z",
        "mag_x",
        "mag_y",
        "mag_z",
    ]
    assert [c.required for c in TABLE_COLUMNS] == [True] * 4 + [False] * 3
    assert {c.units for c in TABLE_COLUMNS if c.name.startswith("mag")} == {"nT"}
    assert all(c.long_name for c in TABLE_COLUMNS)


def test_a_table_becomes_the_telemetry_dataset_of_the_frames_path(tmp_path):
    df = _table()
    ds = read_table(df)
    frames = read_frames(FRAMES)
    for name in ("sun_body", "sun_valid", "mag_body"):
        assert ds[name].dims == frames[name].dims
        assert ds[name].attrs["units"] == frames[name].attrs["units"]
    assert ds["time"].dtype == frames["time"].dtype
    np.testing.assert_allclose(np.linalg.norm(ds.sun_body.values, axis=1), 1.0, rtol=1e-15)
    sun = df[["sun_x", "sun_y", "sun_z"]].to_numpy()
    np.testing.assert_allclose(
        ds.sun_body.values, sun / np.linalg.norm(sun, axis=1, keepdims=True), rtol=1e-15
    )
    np.testing.assert_allclose(ds.mag_body.values[:, 0], (20000.0 + np.arange(6)) / 100)  # mG
    assert ds.sun_valid.values.all() and ds.attrs["data_source"] == "table"
    # a CSV file gives the same Dataset; zone offsets are converted, no zone is UTC
    path = tmp_path / "tm.csv"
    df2 = df.copy()
    df2.loc[0, "time_utc"] = "2022-01-10T19:13:00+01:00"
    df2.loc[1, "time_utc"] = "2022-01-10 18:13:15"
    df2.to_csv(path, index=False)
    assert is_table(str(path)) and not is_table(FRAMES_CSV) and not is_table(FRAMES)
    from_csv = read_telemetry(str(path))
    xr.testing.assert_allclose(from_csv.drop_attrs(), ds.drop_attrs())
    assert from_csv.attrs["source"] == str(path)
    # datetime64 times and unsorted rows
    df3 = df.assign(time_utc=pd.to_datetime(df.time_utc).dt.tz_localize(None)).iloc[::-1]
    xr.testing.assert_allclose(read_table(df3).drop_attrs(), ds.drop_attrs())
    # without the magnetometer there is no mag_body
    assert "mag_body" not in read_table(df.drop(columns=["mag_x", "mag_y", "mag_z"]))


def _with(df, row, column, value):
    df = df.copy()
    df[column] = df[column].astype(object)
    df.loc[row, column] = value
    return df


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda d: d.drop(columns=["sun_z"]), r"no column \['sun_z'\]; expected time_utc"),
        (lambda d: _with(d, 3, "sun_y", np.nan), r"column 'sun_y' row 3: nan is not a finite"),
        (lambda d: _with(d, 1, "mag_x", "abc"), r"column 'mag_x' row 1: 'abc' is not a finite"),
        (
            lambda d: d.assign(
                sun_x=np.where(d.index == 4, 0.0, d.sun_x),
                sun_y=np.where(d.index == 4, 0.0, d.sun_y),
                sun_z=np.where(d.index == 4, 0.0, d.sun_z),
            ),
            r"row 4: Sun vector \(sun_x, sun_y, sun_z\) is zero",
        ),
        (
            lambda d: _with(d, 2, "time_utc", "2022-13-01T00:00:00Z"),
            r"column 'time_utc' row 2: cannot read '2022-13-01T00:00:00Z' as a UTC time",
        ),
        (lambda d: _with(d, 2, "time_utc", None), r"column 'time_utc' row 2: cannot read None"),
        (lambda d: d.drop(columns=["mag_z"]), r"\['mag_x', 'mag_y'\] but not \['mag_z'\]"),
        (
            lambda d: _with(d, 2, "time_utc", d.time_utc[1]),
            r"column 'time_utc': rows \[1, 2\] have the same time",
        ),
        (lambda d: d.iloc[:0], "has no rows"),
    ],
    ids=["missing", "nan", "text", "zero", "time", "no-time", "partial-mag", "dup", "empty"],
)
def test_an_incomplete_table_is_refused_naming_column_and_row(change, match):
    with pytest.raises(ValueError, match=match):
        read_table(change(_table()))


def test_a_bad_csv_row_is_named_as_well(tmp_path):
    path = tmp_path / "bad.csv"
    _with(_table(), 5, "sun_x", "").to_csv(path, index=False)
    with pytest.raises(ValueError, match=r"column 'sun_x' row 5"):
        reconstruct(str(path), TLES, [("2022-01-10T18:13:00Z", 600)])


def test_truth_as_a_table_reconstructs_like_the_frames_within_the_errors():
    truth = xr.open_dataset(TRUTH)
    iv = [p2.intervals()[1]]
    table = truth_as_table(truth)
    ds_t = reconstruct(table, TLES, iv, model="euler", profile="quick", seed=0)
    ds_f = reconstruct(FRAMES, TLES, iv, model="euler", profile="quick", seed=0)
    assert ds_t.attrs["data_source"] == "table" and int(ds_t.n_vectors[0]) == 119
    for name in ("omega", "mu", "kappa", "alpha_k", "epsilon"):
        sigma = ds_f[f"{name}_sigma"] if f"{name}_sigma" in ds_f else ds_f["mu_sigma"]
        z = np.abs(ds_t[name].values - ds_f[name].values) / sigma.values
        assert np.all(z < 1.0), (name, z)
    assert abs(float(ds_t.delta_S[0] - ds_f.delta_S[0])) < 0.05
    row = compare_with_truth(ds_t, truth)[0]
    assert np.all(np.abs(row["omega_z"]) < 3) and abs(row["mu_err"]) < 0.02
    assert row["attitude_err_full_deg"] < 2.0  # the table's magnetometer fixes the spin angle
