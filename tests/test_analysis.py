"""Tests of aocs_lib.methods.statistics on hand-built Datasets of the simulator's shape."""


import numpy as np
import pytest
import xarray as xr
from conftest import assert_same_discrete
from matplotlib.cbook import boxplot_stats

from aocs_lib.methods.sampling import dkw_epsilon
from aocs_lib.methods.statistics import (
    box_stats,
    diverged_members,
    ecss_interpretations,
    factorial_effects,
    histogram_probabilities,
    sobol_indices,
    wilks_statement,
    worst_member_table,
)
from aocs_lib.papers import compare_with_paper, p1
from aocs_lib.space import PARAMETER_NAMES, ParameterSpace

REF = p1.reference()
J = (0.14, 0.125, 0.09)


def ensemble(params, psi, status=None):
    """A Dataset shaped like the simulator's output."""
    n = len(psi)
    ds = ParameterSpace.default().to_dataset(params)  # params from .sample(): dim "member"
    ds["psi"] = ("member", np.asarray(psi, float), {"units": "deg", "long_name": "worst angle"})
    st = np.zeros(n, np.int8) if status is None else np.asarray(status, np.int8)
    ds["status"] = ("member", st, {"units": "1", "long_name": "0 ok, 1 diverged"})
    return ds


def test_worst_member_table_reproduces_p1_table6_and_counts_diverged():
    params = ParameterSpace.default().fix(drho=1.25).sample(20, seed=0)
    t6 = REF["table6"]["six_params"]
    params.loc[7, list(PARAMETER_NAMES)] = t6["dJ_ii"] + t6["dphi_deg"] + [1.25]
    psi = np.full(20, 30.0)
    psi[7] = t6["psi_deg"]
    psi[3], psi[11] = np.nan, 80.0  # two diverged members: NaN psi, and status = 1
    status = np.zeros(20)
    status[11] = 1
    ds = ensemble(params, psi, status)
    t = worst_member_table(ds, J)
    assert t["member"] == 7 and t["psi_deg"] == t6["psi_deg"]
    assert t["n_diverged"] == 2 and t["n_members"] == 20
    cmp = compare_with_paper(t.to_dict(), p1.paper_worst_values(t6)).set_index("quantity")
    jp = [k for k in cmp.index if k.startswith("J_pert")]
    assert len(jp) == 9 and cmp.loc[jp, "abs_diff"].abs().max() <= 2e-4  # docs/conventions.md §2.2
    assert cmp.loc["psi_deg", "rel_diff"] == 0.0
    assert cmp.loc["n_members", "paper"] != cmp.loc["n_members", "paper"]  # NaN: not in P1
    bad = diverged_members(ds)
    assert bad.index.tolist() == [3, 11] and bad["status"].tolist() == [0, 1]


def test_worst_member_table_without_converged_member_raises():
    params = ParameterSpace.default().sample(3, seed=0)
    with pytest.raises(ValueError, match="no converged member"):
        worst_member_table(ensemble(params, [1.0, 2.0, 3.0], [1, 1, 1]), J)


def test_compare_with_paper_differences_and_flattening():
    df = compare_with_paper({"a": 2.0, "m": [[1.0, 2.0]], "x": 5.0}, {"a": 1.6, "m": [[1.0, 0.0]]})
    assert df.columns.tolist()[:3] == ["quantity", "ours", "paper"] and "rel_diff" in df
    d = df.set_index("quantity")
    assert d.loc["a", "rel_diff"] == pytest.approx(0.25, rel=1e-12)
    assert d.loc["m[1,2]", "abs_diff"] == 2.0 and np.isnan(d.loc["m[1,2]", "rel_diff"])
    assert np.isnan(d.loc["x", "paper"])  # ours-only rows are kept


def test_histogram_probabilities_bins_counts_and_dkw_band():
    psi = np.array([10.0, 10.2, 10.49, 10.5, 11.9, 12.0, np.nan, 10.7])
    h = histogram_probabilities(psi, bin_deg=0.5, p=0.01)
    np.testing.assert_allclose(h["bin_lo"], [10.0, 10.5, 11.0, 11.5, 12.0])
    assert h["count"].values.tolist() == [3, 2, 0, 1, 1]  # half-open [lo, hi)
    assert h.attrs["n"] == 8 and h.attrs["n_nonfinite"] == 1
    np.testing.assert_allclose(h["probability"], np.array([3, 2, 0, 1, 1]) / 8)
    # the diverged member is the missing mass: ecdf tops out at 7/8
    assert float(h["ecdf"][-1]) == pytest.approx(7 / 8)
    eps = dkw_epsilon(8, 0.01)
    assert h.attrs["epsilon"] == eps
    np.testing.assert_allclose(h["ecdf_hi"], np.clip(h["ecdf"] + eps, 0, 1))
    assert all("units" in h[v].attrs and "long_name" in h[v].attrs for v in h.variables)


def test_histogram_dkw_band_covers_true_cdf_at_p1_sample_size():
    # 26492 uniform draws on [0, 50] deg: the true CDF lies inside the 99 % band
    rng = np.random.default_rng(0)
    psi = rng.uniform(0.0, 50.0, 26492)
    h = histogram_probabilities(psi)
    assert h.attrs["epsilon"] <= 0.01
    true = np.clip(h["bin_hi"].values / 50.0, 0, 1)
    assert np.all((h["ecdf_lo"].values <= true) & (true <= h["ecdf_hi"].values))
    assert int(h["count"].sum()) == 26492


def test_box_stats_match_matplotlib_definition():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(20, 2, 500), [40.0, 41.0, 2.0]])
    s = box_stats(np.append(x, np.nan))
    ref = boxplot_stats(x, whis=1.5)[0]
    for ours, theirs in [
        ("median", "med"),
        ("q1", "q1"),
        ("q3", "q3"),
        ("whisker_lo", "whislo"),
        ("whisker_hi", "whishi"),
    ]:
        assert s[ours] == pytest.approx(ref[theirs], rel=1e-12)
    assert s["n_outliers"] == len(ref["fliers"]) and s["n_outliers"] >= 3
    assert s["n"] == 503 and s["n_nonfinite"] == 1


def test_ecss_interpretations_on_hand_built_time_series():
    # 4 members x 10 samples; xi = 1 deg
    err = np.zeros((4, 10))
    err[1, :3] = 2.0  # member 1 exceeds for 30 % of the time
    err[2, :] = 0.5  # always within
    err[3, 9] = np.nan  # diverged at the end: counts as exceeding
    t = np.arange(10) * 60.0
    angles = xr.DataArray(
        np.stack([err, -err, 0.1 * err], axis=-1),
        dims=("member", "time", "axis"),
        coords={"time": t, "axis": ["alpha", "beta", "gamma"]},
    )
    r = ecss_interpretations(angles, 1.0)
    assert float(r["ensemble"]) == pytest.approx(2 / 4)  # members 0 and 2
    np.testing.assert_allclose(r["temporal_fraction"], [1.0, 0.7, 1.0, 0.9])
    assert float(r["temporal_min"]) == pytest.approx(0.7)
    assert float(r["mixed"]) == pytest.approx(36 / 40)
    rv = ecss_interpretations(angles, [0.4, 1.0, 3.0])
    assert rv.sizes["xi"] == 3
    np.testing.assert_allclose(rv["ensemble"], [1 / 4, 2 / 4, 3 / 4])
    # ensemble <= mixed by construction of the definitions
    assert np.all(rv["ensemble"] <= rv["mixed"])
    # a plain (member, time) array gives the same answers
    rn = ecss_interpretations(np.abs(angles.values).max(axis=-1), 1.0)
    assert float(rn["mixed"]) == float(r["mixed"]) and float(rn["ensemble"]) == 0.5


def test_factorial_effects_recover_planted_coefficients():
    # psi = 30 + 2 x_dJ11 - x_dphi2 + 0.5 x_dJ11 x_drho on the 2^7 paper corners:
    # effect = 2 * coefficient in +-1 coding
    s = ParameterSpace.default()
    c = s.corners()
    x = {k: np.where(c[k] == s.bounds_of(k)[1], 1.0, -1.0) for k in PARAMETER_NAMES}
    psi = 30 + 2 * x["dJ11"] - x["dphi2_deg"] + 0.5 * x["dJ11"] * x["drho"]
    ds = s.to_dataset(c)
    ds["psi"] = ("corner", psi, {"units": "deg", "long_name": "worst angle"})
    ds["status"] = ("corner", np.zeros(128, np.int8))
    e = factorial_effects(ds)
    assert e.attrs["n_corners"] == 128 and e.sizes["parameter"] == 7
    expected = dict.fromkeys(PARAMETER_NAMES, 0.0) | {"dJ11": 4.0, "dphi2_deg": -2.0}
    np.testing.assert_allclose(
        e["main_effect"].sel(parameter=list(expected)), list(expected.values()), atol=1e-12
    )
    assert float(e["interaction"].sel(parameter="dJ11", parameter_2="drho")) == pytest.approx(1.0)
    off = e["interaction"].values[~np.eye(7, dtype=bool)]
    assert np.sum(np.abs(off) > 1e-12) == 2  # only (dJ11, drho) and its mirror
    assert float(e["mean"]) == pytest.approx(30.0)
    # fixed drho -> 6 factors on 64 corners; an incomplete factorial is refused
    s6 = s.fix(drho=1.25)
    ds6 = s6.to_dataset(s6.corners())
    ds6["psi"] = ("corner", np.arange(64.0))
    assert factorial_effects(ds6).sizes["parameter"] == 6
    with pytest.raises(ValueError, match="full 2\\^6"):
        factorial_effects(ds6.isel(corner=slice(0, 63)))
    ds6["status"] = ("corner", np.r_[np.zeros(63), 1].astype(np.int8))
    with pytest.raises(ValueError, match="diverged"):
        factorial_effects(ds6)


# parameters without effect have identically zero indices: scipy's BCa bootstrap warns
@pytest.mark.filterwarnings("ignore:The BCa confidence interval cannot be calculated")
@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_sobol_indices_of_additive_function_match_variance_shares():
    # y = 10 dJ11 + 0.2 dphi1: Var shares 1/12 : 4/12 -> S = 0.2, 0.8, no interactions
    space = ParameterSpace.default().fix(drho=1.0)
    calls = []

    def func(df):
        calls.append(len(df))
        assert (df["drho"] == 1.0).all()
        return 10 * df["dJ11"].to_numpy() + 0.2 * df["dphi1_deg"].to_numpy()

    r = sobol_indices(func, space, n=1024, seed=0)
    assert sum(calls) == r.attrs["n_evaluations"] == 1024 * 8
    s1 = r["first_order"].to_series()
    st = r["total_order"].to_series()
    assert s1["dJ11"] == pytest.approx(0.2, abs=0.05) and s1["dphi1_deg"] == pytest.approx(
        0.8, abs=0.05
    )
    assert st["dJ11"] == pytest.approx(0.2, abs=0.05) and st["dphi1_deg"] == pytest.approx(
        0.8, abs=0.05
    )
    assert np.all(np.abs(st.drop(["dJ11", "dphi1_deg"])) < 0.02)
    with pytest.raises(ValueError, match="power of two"):
        sobol_indices(func, space, n=1000, seed=0)
    rb = sobol_indices(func, space, n=256, seed=1, confidence_level=0.9, n_resamples=50)
    lo, hi = (
        rb["first_order_lo"].sel(parameter="dphi1_deg"),
        rb["first_order_hi"].sel(parameter="dphi1_deg"),
    )
    assert 0.6 < lo <= hi < 1.0 and rb["first_order_hi"].attrs["units"] == "1"


def test_wilks_statement_for_p1_ensemble():
    w = wilks_statement(26492, 0.99, psi_max_deg=45.70)
    assert w["quantile"] == pytest.approx(0.01 ** (1 / 26492), rel=1e-12)
    assert "45.70°" in w["text"] and "99.983 %" in w["text"]


def test_ecss_accepts_the_simulators_angle_dimension():

    rng = np.random.default_rng(0)
    a = rng.uniform(-12, 12, (4, 50, 3))
    with_angle = xr.DataArray(a, dims=("member", "time", "angle"))
    with_axis = xr.DataArray(a, dims=("member", "time", "axis"))
    r1 = ecss_interpretations(with_angle, 10.0)
    r2 = ecss_interpretations(with_axis, 10.0)
    assert float(r1["ensemble"]) == float(r2["ensemble"])
    assert float(r1["mixed"]) == pytest.approx(np.mean(np.abs(a).max(axis=2) <= 10.0), abs=1e-12)


def test_sobol_bootstrap_bounds_are_reproducible_from_the_seed():
    space = ParameterSpace.default().fix(drho=1.0)

    def func(df):
        return 10 * df["dJ11"].to_numpy() + 0.2 * df["dphi1_deg"].to_numpy()

    np.random.seed(123)  # the global state must not matter ...
    a = sobol_indices(func, space, n=64, seed=3, confidence_level=0.9, n_resamples=20)
    np.random.seed(456)
    b = sobol_indices(func, space, n=64, seed=3, confidence_level=0.9, n_resamples=20)
    xr.testing.assert_identical(a, b)
    state = np.random.get_state()[1].copy()
    sobol_indices(func, space, n=64, seed=3, confidence_level=0.9, n_resamples=20)
    assert_same_discrete("global RNG state", np.random.get_state()[1], state)  # ... restored


@pytest.mark.filterwarnings("ignore:The BCa confidence interval cannot be calculated")
@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_sobol_indices_of_psi_with_a_lost_member_are_nan_not_made_up():
    # a member that did not converge has no psi: its indices are undefined, and a response
    # that stays finite (a requirement's indicator: a lost member violates) keeps its own
    space = ParameterSpace.default().fix(drho=1.0)

    def func(df):
        psi = 10 * df["dJ11"].to_numpy()
        psi[df["dJ11"].to_numpy() > 0.049] = np.nan  # lost near one bound
        return np.vstack([psi, (df["dphi1_deg"].to_numpy() > 0).astype(float)])

    with pytest.raises(ValueError, match="non-finite"):
        sobol_indices(func, space, n=256, seed=0, responses=("viol",))
    r = sobol_indices(func, space, n=256, seed=0, responses=("viol",), nonfinite="nan",
                      confidence_level=0.9, n_resamples=20)
    assert r.attrs["n_nonfinite"] > 0
    assert r["first_order"].isnull().all() and r["total_order"].isnull().all()
    assert r["total_order_lo"].isnull().all() and r["total_order_hi"].isnull().all()
    viol = r["response_total_order"].sel(response="viol").to_series()
    assert viol["dphi1_deg"] == pytest.approx(1.0, abs=0.1)
    with pytest.raises(ValueError, match="nonfinite"):
        sobol_indices(func, space, n=256, seed=0, nonfinite="zero")
