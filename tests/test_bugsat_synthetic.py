"""The shipped synthetic set: labelled synthetic, P2 table 1 counts, truth beside the frames.

Regenerated, it is compared with the shipped files by parsed values: the frames,
timestamps, ids and TLEs are integers and fixed-column text, exact; the truth's floats
(torque-free motion by solve_ivp, IGRF by NumPy, both round by CPU) to ``TRUTH_RTOL``
(tests/conftest.py, sized in tests/test_tolerances.py). The frames' integers are robust
to that tolerance: the Sun vectors they quantise lie further from a rounding boundary."""

import json

import numpy as np
import xarray as xr
from conftest import TRUTH_RTOL, assert_close_to_stored, assert_same_discrete

from aocs_lib.io import data_path
from aocs_lib.papers import p2
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.intervals import parse_intervals
from aocs_lib.telemetry.synthetic import TRUTH_DEFAULTS, write_dataset


def test_truth_file_documents_mu_rates_and_is_labelled_synthetic():
    truth = xr.open_dataset(str(data_path("bugsat1", "bugsat1_synthetic_truth.nc")))
    assert truth.attrs["data_source"] == "synthetic" and "SYNTHETIC" in truth.attrs["title"]
    np.testing.assert_allclose(truth.mu.values, 0.30)
    np.testing.assert_allclose(
        truth.omega0.values[:, 1], TRUTH_DEFAULTS["omega_y_deg_s"], atol=0.02
    )
    cfg = json.loads(truth.attrs["config"])
    assert cfg["sun_noise_deg"] == 1.0


def test_each_interval_has_p2_counts_eclipse_gaps_and_starts_near_its_start():
    ds = read_frames(str(data_path("bugsat1", "bugsat1_synthetic_frames.json")))
    t = ds.time.values
    for (start, dur), (_, _, n) in zip(parse_intervals(p2.intervals()), p2.INTERVALS, strict=True):
        lo = np.datetime64(start.replace(tzinfo=None), "ns")
        m = (t >= lo) & (t <= lo + np.timedelta64(int(dur), "s"))
        assert int(ds.sun_valid.values[m].sum()) == n
        assert int((~ds.sun_valid.values[m]).sum()) > 0  # eclipse beacons: Sun vector zero
    # the sunlit vectors are unit vectors to the 1/16384 quantisation
    norms = np.linalg.norm(ds.sun_body.values[ds.sun_valid.values], axis=1)
    assert np.abs(norms - 1).max() < 3e-4


def _no_floats(x):
    if isinstance(x, dict):
        return all(_no_floats(v) for v in x.values())
    if isinstance(x, list):
        return all(_no_floats(v) for v in x)
    return not isinstance(x, float)


def test_regenerating_the_shipped_set_gives_the_same_files(tmp_path):
    # the generator is the documentation of the synthetic set: it must still make it
    write_dataset(tmp_path, intervals=p2.INTERVALS)
    shipped = data_path("bugsat1")
    name = "bugsat1_synthetic_frames.json"
    page = json.loads((shipped / name).read_text())
    assert _no_floats(page), "the frames page holds a float: compare it to a tolerance"
    assert json.loads((tmp_path / name).read_text()) == page, name
    for name in ("bugsat1_synthetic_frames.csv", "bugsat1_synthetic_tle.txt"):
        assert (tmp_path / name).read_text() == (shipped / name).read_text(), name
    with (
        xr.open_dataset(tmp_path / "bugsat1_synthetic_truth.nc") as new,
        xr.open_dataset(shipped / "bugsat1_synthetic_truth.nc") as old,
    ):
        assert new.attrs == old.attrs and list(new.variables) == list(old.variables)
        for v in old.variables:
            assert new[v].dims == old[v].dims and new[v].attrs == old[v].attrs, v
            if old[v].dtype.kind == "f":
                assert_close_to_stored(f"truth {v}", new[v].values, old[v].values, TRUTH_RTOL)
            else:
                assert_same_discrete(f"truth {v}", new[v].values, old[v].values)
        # the frames hold round(16384 s) of each sunlit truth Sun vector s: no s lies
        # within the tolerance of a rounding boundary, so the frames' integers are exact
        s = 16384.0 * old["beacon_sun_body"].values[~old["beacon_eclipse"].values]
        margin = np.abs(s - np.floor(s) - 0.5).min()
        assert margin > 16384.0 * TRUTH_RTOL, margin
        _eclipse_flags_are_clear_of_the_shadow_edge(old)


def _eclipse_flags_are_clear_of_the_shadow_edge(truth):
    """The eclipse flags (compared exactly above) and the beacons drawn by them are
    decided by the cylindrical shadow test of telemetry.geometry.in_eclipse on floats:
    no candidate beacon of the generator (every beacon period of an interval) lies within
    1e-9 Earth radii (6 mm) of the shadow's edge, so no CPU's rounding flips one."""
    import datetime as dt

    from aocs_lib.physics.environment import sun_position_eci
    from aocs_lib.physics.orbit import R_EARTH
    from aocs_lib.telemetry.geometry import geometry

    period = int(json.loads(truth.attrs["config"])["beacon_period_s"])
    m = 1e-9 * R_EARTH
    for k in range(truth.sizes["interval"]):
        start = dt.datetime.fromtimestamp(
            truth["start"].values[k].astype("datetime64[s]").astype(int), dt.timezone.utc
        )
        mine = truth["beacon_interval"].values == k
        t_kept = truth["beacon_rtc_s"].values[mine] - start.timestamp()
        t = np.arange(int(t_kept[0]) % period, truth["duration_s"].values[k], period, float)
        tle = (str(truth["tle_line1"].values[k]), str(truth["tle_line2"].values[k]))
        geo = geometry(tle, start, t)
        kept = np.searchsorted(t, t_kept)
        assert_same_discrete(f"eclipse, interval {k + 1}", geo.eclipse[kept],
                             truth["beacon_eclipse"].values[mine])  # the same test, remade
        sun = sun_position_eci(start, t)
        s = sun / np.linalg.norm(sun, axis=1, keepdims=True)
        along = np.sum(geo.r * s, axis=1)
        off = np.linalg.norm(geo.r - along[:, None] * s, axis=1) - R_EARTH
        clear = (off > m) | (along > m) | ((np.abs(along) > m) & (np.abs(off) > m))
        assert clear.all(), f"interval {k + 1}: a beacon within {m:.3g} km of the shadow edge"
