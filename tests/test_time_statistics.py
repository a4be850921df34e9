"""The ECSS interpretations of a whole ensemble from per-member error histograms
(issue 14, item 3), against the stored-series form on the same members, and the status of
members that lost tracking in the tables (issue 11, item 5)."""

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from aocs_lib.methods import ensemble
from aocs_lib.methods.statistics import (
    ecss_from_histograms,
    ecss_interpretations,
    worst_member,
    worst_member_table,
)
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import psi_or_nan
from aocs_lib.studies.ensembles import time_statistics

XI = [1.0, 2.5, 5.0, 10.0, 20.0]


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(duration_orbits=0.3, settle_s=120.0)


@pytest.fixture(scope="module")
def mixed_members(short):
    """Twelve members: ten ordinary ones, one diverged at t = 0 and one whose k_d x 100
    makes it tumble (status 2) -- with time series at every step and histograms."""
    p = ParameterSpace.default().sample(12, seed=4)
    p["init_wx"] = [0.0] * 10 + [2.0, 0.0]
    p["k_d"] = [short.k_d_N_m] * 11 + [100 * short.k_d_N_m]
    ds = simulate(short.replace(duration_orbits=1.0), p, timeseries=short.step_s,
                  timeseries_vars=("angles",), angle_histogram_deg=0.5)
    assert ds.status.values.tolist() == [0] * 10 + [1, 2]
    return ds


def test_histogram_form_equals_the_series_form_on_the_same_samples(mixed_members):
    """With the series at every RK4 step the two forms see the same samples: every
    interpretation equal (to rounding), stopped members counted as outside xi."""
    ds = mixed_members.where(mixed_members.time >= 120.0, drop=True)
    a = ecss_interpretations(ds["angles"], XI)
    b = ecss_from_histograms(mixed_members["angle_histogram"], XI)
    for k in ("ensemble", "temporal_fraction", "temporal_min", "temporal_mean", "mixed"):
        np.testing.assert_allclose(b[k].values, a[k].values, rtol=0, atol=1e-15, err_msg=k)
    frac = b["temporal_fraction"].sel(xi=20.0).values
    assert frac[10] == 0.0 and 0.0 < frac[11] < 1.0  # diverged at t = 0; lost part-way
    assert float(b["ensemble"].sel(xi=20.0)) <= 10 / 12


def test_histogram_form_refuses_a_requirement_inside_a_bin(mixed_members):
    with pytest.raises(ValueError, match="not on a bin edge"):
        ecss_from_histograms(mixed_members["angle_histogram"], [5.2])
    one = ecss_from_histograms(mixed_members["angle_histogram"], 180.0)
    assert float(one["mixed"]) == pytest.approx(
        float(mixed_members.angle_histogram.sum()) / (12 * one.attrs["n_samples"]))


def test_time_statistics_covers_the_whole_ensemble_and_checks_the_series(short):
    """ecss_* come from every member of the ensemble passed in; ecss_series_* (the first
    n members' series at every step) and ecss_check_* (the same members' histograms)
    count the same samples and agree; ensemble.run stores the histograms."""
    space = ParameterSpace.default()
    whole = ensemble.run(short, space, 40, seed=3, chunk=16, progress=False)
    assert whole["angle_histogram"].sizes == {"member": 40, "angle_bin": 360}
    out, ts = time_statistics(short, space, 8, 3, XI, members=whole, progress=False)
    assert out.attrs["n_ecss"] == 40 and out.attrs["n_timeseries"] == 8
    np.testing.assert_array_equal(ts["psi"].values, whole["psi"].values[:8])
    np.testing.assert_array_equal(ts["angle_histogram"].values,
                                  whole["angle_histogram"].values[:8])
    ref = ecss_from_histograms(whole["angle_histogram"], XI)
    np.testing.assert_array_equal(out["ecss_mixed"].values, ref["mixed"].values)
    assert out.attrs["ecss_check_max_abs_diff"] < 1e-12
    assert out.attrs["timeseries_s"] == short.step_s
    for var in out.data_vars.values():
        assert var.attrs["units"] == "1" and var.attrs["long_name"]


@pytest.fixture(scope="module")
def settled(p1_methods):
    """P1 by P1's methods over 2 orbits: psi and its histogram after the first orbit."""
    scn = p1_methods.replace(duration_orbits=2.0)
    assert scn.settle_orbits == 1.0 and scn.settle_s == 0.0
    return scn


def test_the_two_forms_agree_with_a_settle_window_in_orbits(settled):
    """The issue-19 case: P1's scenario at 2 orbits (settle 1 orbit), 64 members. Before
    the fix the histograms counted the first orbit's samples as missing (ensemble 0 at
    every xi, temporal fractions at most 1/2); now both forms read the same samples."""
    xi = [10.0, 20.0, 40.0, 60.0]
    p = ParameterSpace.default().sample(64, seed=5)
    ds = simulate(settled, p, timeseries=settled.step_s, timeseries_vars=("angles",),
                  angle_histogram_deg=0.5)
    assert ds["angle_histogram"].attrs["angle_histogram_samples"] == settled.psi_samples
    assert int(ds["angle_histogram"].sum("angle_bin").max()) == settled.psi_samples
    window = ds["angles"].isel(time=slice(settled.settle_step, None))
    assert float(window["time"][0]) >= settled.settle_time_s - 1e-9
    a = ecss_interpretations(window, xi)
    b = ecss_from_histograms(ds["angle_histogram"], xi)
    for k in ("ensemble", "temporal_fraction", "temporal_min", "temporal_mean", "mixed"):
        np.testing.assert_allclose(b[k].values, a[k].values, rtol=0, atol=1e-15, err_msg=k)
    psi = ds["psi"].values
    np.testing.assert_array_equal(b["ensemble"].values, [(psi < x).mean() for x in xi])
    assert float(b["ensemble"].sel(xi=60.0)) == 1.0 and float(b["mixed"].sel(xi=60.0)) == 1.0


def test_a_check_that_fails_stops_the_study(settled, monkeypatch):
    """A histogram form that miscounts (here: told a run has 10 more samples) no longer
    prints its difference and carries on: the study raises, naming the quantity."""
    from aocs_lib.checks import CrossCheckError
    from aocs_lib.studies import ensembles as ens_mod

    real = ens_mod.statistics.ecss_from_histograms

    def miscounted(hist, xi, n_samples=None):
        return real(hist, xi, n_samples=int(hist.attrs["angle_histogram_samples"]) + 10)

    monkeypatch.setattr(ens_mod.statistics, "ecss_from_histograms", miscounted)
    scn = settled.replace(duration_orbits=1.2)
    with pytest.raises(CrossCheckError, match="ECSS .* time series vs histograms"):
        time_statistics(scn, ParameterSpace.default(), 8, 3, XI, progress=False)


def test_lost_members_are_counted_beside_diverged_ones_and_never_the_worst(mixed_members):
    ds = mixed_members[["psi", "status", *[c for c in mixed_members.data_vars
                                            if c.startswith(("dJ", "dphi", "drho"))]]]
    J = np.diag([0.14, 0.125, 0.09])
    t = worst_member_table(ds, J)
    assert (t["n_members"], t["n_diverged"], t["n_lost"]) == (12, 1, 1)
    assert t["member"] < 10
    w = worst_member(ds, J)
    assert (int(w["n_diverged"]), int(w["n_lost"])) == (1, 1)
    psi = psi_or_nan(ds)
    assert np.isnan(psi[10:]).all() and np.isfinite(psi[:10]).all()
    assert np.isnan(ds.psi.values[10]) and np.isfinite(ds.psi.values[11])  # kept to the loss


def test_psi_or_nan_reads_every_status_code():
    ds = xr.Dataset({"psi": ("member", [1.0, 2.0, 3.0, np.nan]),
                     "status": ("member", np.array([0, 1, 2, 1], np.int8))})
    np.testing.assert_array_equal(np.isnan(psi_or_nan(ds)), [False, True, True, True])
    assert pd.isna(psi_or_nan(ds)[2])
