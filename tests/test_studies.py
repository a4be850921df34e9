"""The studies on a tiny scenario: shapes, the worst member, factorial effects, the
ensemble summary (box, DKW histogram, Wilks, ECSS, Sobol'), the batched swarm, each
statistic alone, and bad input (sample size, eps/p, foreign stores, diverged members).
None of this knows a paper; P1's tables beside ours are in test_papers.py."""

import numpy as np
import pytest
import xarray as xr

import aocs_lib
from aocs_lib.papers import p1
from aocs_lib.profiles import EnsembleSizes, WorstCaseSizes
from aocs_lib.space import ParameterSpace
from aocs_lib.studies import ensembles as ens_mod
from aocs_lib.studies import worst_case as wc_mod
from aocs_lib.studies.common import combine_cases
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.ensembles import ensembles, summarize
from aocs_lib.studies.worst_case import worst_case

TWO_CASES = {
    "face": ParameterSpace.default().fix(drho=1.25),
    "box": ParameterSpace.default(),
}
SMALL = EnsembleSizes(n=24, n_timeseries=8, sobol_n=4)
BARE = EnsembleSizes(n=4, n_timeseries=0, sobol_n=0)


@pytest.fixture(scope="module")
def corners(tiny):
    return corner_sweep(tiny)


@pytest.fixture(scope="module")
def ens(tiny):
    return ensembles(tiny, TWO_CASES, sizes=SMALL, seed=3, progress=False)


def _check_schema(ds):
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    for key in ("git_revision", "created", "scenario", "seed", "sampler"):
        assert key in ds.attrs, key


def test_corner_sweep_has_all_128_corners_and_the_worst_one(corners):
    ds = corners
    assert ds.sizes["corner"] == 128
    i = int(ds["worst_corner"])
    assert float(ds["psi"][i]) == float(ds["psi"].max()) == float(ds["worst_psi"])
    for name in ("dJ11", "dphi2_deg", "drho"):
        assert float(ds[f"worst_{name}"]) == float(ds[name][i])
    assert set(np.unique(ds["dphi1_deg"].values)) == {-5.0, 5.0}  # corners on the bounds
    assert ds["worst_J_pert"].dims == ("axis", "axis_2") and "psi_nominal" in ds
    # J~ of the worst corner is dJ^T J dJ of its parameters
    dJ = ds["worst_dJ"].values
    np.testing.assert_allclose(ds["worst_J_pert"].values, dJ.T @ np.diag([0.14, 0.125, 0.09]) @ dJ)
    _check_schema(ds)
    assert not any(k.startswith("table") or k.startswith("P1") for k in [*ds.variables, *ds.attrs])


def test_corner_sweep_factorial_effects_are_those_of_the_corner_psi(corners):
    ds = corners
    assert list(ds["parameter"].values) == list(ParameterSpace.default().names)
    up = ds["drho"].values == 1.25
    expected = ds["psi"].values[up].mean() - ds["psi"].values[~up].mean()
    assert float(ds["main_effect"].sel(parameter="drho")) == pytest.approx(expected)
    inter = ds["interaction"].values
    np.testing.assert_allclose(inter, inter.T, equal_nan=True)
    assert float(ds["psi_corner_mean"]) == pytest.approx(float(ds["psi"].mean()))


def test_corner_sweep_of_a_small_misalignment_box(tiny):
    space = ParameterSpace.default(**{f"dphi{i}_deg": (-0.0873, 0.0873) for i in (1, 2, 3)})
    ds = corner_sweep(tiny, space)
    assert set(np.unique(ds["dphi3_deg"].values)) == {-0.0873, 0.0873}
    # the J~ off-diagonals are then of order 1e-4 kg m^2, not 1e-3
    assert abs(float(ds["worst_J_pert"].sel(axis="1", axis_2="3"))) < 2e-4


def test_ensembles_summary_box_histogram_worst_member_wilks(ens):
    summary, members = ens
    assert list(summary["case"].values) == ["face", "box"]
    assert (members["face"]["drho"].values == 1.25).all()
    assert members["box"]["drho"].std() > 0
    for case in TWO_CASES:
        psi = members[case]["psi"].values
        s = summary.sel(case=case)
        assert float(s["psi_max"]) == pytest.approx(psi.max()) == float(s["worst_psi"])
        assert float(s["psi_median"]) == pytest.approx(np.median(psi))
        assert int(s["count"].sum()) == psi.size
        assert float(s["ecdf"][-1]) == pytest.approx(1.0)
        i = int(s["worst_member"])
        assert float(s["worst_dJ22"]) == float(members[case]["dJ22"][i])
    assert 0 < float(summary["wilks_quantile"][0]) < 1
    assert "Wilks" in summary.attrs["wilks_text_face"]
    assert summary.attrs["n_hoeffding"] == 26492 and summary.attrs["n"] == 24
    _check_schema(summary)


def test_ensembles_ecss_from_timeseries_and_sobol(ens):
    summary, members = ens
    # the time-series members are the first members of the last case
    assert summary.attrs["timeseries_psi_matches_ensemble"] == 1
    assert summary.attrs["timeseries_case"] == "box"
    assert members["timeseries"]["angles"].dims == ("member", "time", "angle")
    e, m = summary["ecss_ensemble"].values, summary["ecss_mixed"].values
    assert np.all(e <= m + 1e-12) and np.all(np.diff(e) >= 0)
    assert summary.sizes["parameter"] == 7
    assert summary.attrs["sobol_n_evaluations"] == 4 * 9
    assert np.isfinite(summary["sobol_total_order"]).all()


def test_each_ensemble_statistic_can_be_called_alone(ens, tiny):
    summary, members = ens
    alone = summarize({c: members[c] for c in TWO_CASES}, tiny.inertia)
    for k in ("psi_median", "worst_psi", "probability", "wilks_quantile"):
        xr.testing.assert_equal(alone[k], summary[k])
    ecss, ts = ens_mod.time_statistics(
        tiny, TWO_CASES["box"], 8, 3, (5.0, 10.0, 20.0, 30.0, 40.0), progress=False
    )
    xr.testing.assert_equal(ecss["ecss_mixed"], summary["ecss_mixed"])
    np.testing.assert_array_equal(ts["psi"].values, members["timeseries"]["psi"].values)


def test_ensembles_without_histograms_give_the_same_statistics_and_refuse_where_counted(tiny):
    """The headline numbers of a spread need no member histograms: without them the
    summary is the same (the same kernel in one process: the same bits); where the whole
    ensemble's ECSS statistics count them (time-series members asked for), None is
    refused instead of silently counting fewer members."""
    sizes = EnsembleSizes(n=24, n_timeseries=0, sobol_n=0)
    with_h, kept = ensembles(tiny, TWO_CASES, sizes=sizes, seed=3, progress=False)
    without, members = ensembles(
        tiny, TWO_CASES, sizes=sizes, seed=3, progress=False, angle_histogram_deg=None
    )
    assert "angle_histogram" in kept["box"] and "angle_histogram" not in members["box"]
    for k in ("psi_median", "psi_max", "worst_psi", "probability", "wilks_quantile"):
        xr.testing.assert_equal(without[k], with_h[k])
    with pytest.raises(ValueError, match=r"angle_histogram_deg = None.*n_timeseries = 8"):
        ensembles(tiny, TWO_CASES, sizes=SMALL, seed=3, progress=False, angle_histogram_deg=None)


@pytest.mark.parametrize("kw", [{"eps": 0.0}, {"eps": 1.5}, {"p": 0.0}, {"p": 1.0}])
def test_ensembles_pass_eps_and_p_checks_through(tiny, kw):
    with pytest.raises(ValueError, match="open interval"):
        ensembles(tiny, sizes=BARE, progress=False, **kw)


@pytest.mark.parametrize("n", [0, -1])
def test_ensembles_refuse_sample_size_below_one(tiny, n):
    sizes = EnsembleSizes(n=n, n_timeseries=0, sobol_n=0)
    with pytest.raises(ValueError, match="n = "):
        ensembles(tiny, sizes=sizes, progress=False)


def test_ensemble_stores_are_per_run_resumed_and_never_deleted(tiny, tmp_path):
    kw = dict(sizes=BARE, progress=False, store_dir=tmp_path)
    ensembles(tiny, TWO_CASES, seed=1, **kw)
    stores = sorted(p.name for p in tmp_path.iterdir())
    assert len(stores) == 2 and all(s.endswith(".zarr") for s in stores)
    ensembles(tiny, TWO_CASES, seed=1, **kw)  # the same run resumes (nothing left to do)
    assert sorted(p.name for p in tmp_path.iterdir()) == stores
    ensembles(tiny, TWO_CASES, seed=2, **kw)  # another run: its own stores, the old ones kept
    ensembles(tiny.replace(duration_orbits=0.04), TWO_CASES, seed=1, **kw)
    assert len(list(tmp_path.iterdir())) == 6 and set(stores) <= {
        p.name for p in tmp_path.iterdir()
    }


def test_diverged_members_are_flagged_counted_and_shown(tiny):
    # absurd density (1e-4 kg/m^3) with drho in [0, 1.25]: drho = 1.25 corners are spun up
    # beyond 1 rad/s; drho = 0 corners stay below it but tumble (psi 150-175 deg, lost
    # tracking by the kernel's criterion): with the criterion off they count as converged
    wild = tiny.replace(density_kg_m3=1e-4, lost_tracking_deg=180.0)
    ds = corner_sweep(wild, ParameterSpace.default(drho=(0.0, 1.25)))
    status = ds["status"].values
    assert ds.sizes["corner"] == 128
    assert (status[ds["drho"].values == 1.25] == 1).all()
    assert (status[ds["drho"].values == 0.0] == 0).all()
    assert int(ds["n_diverged"]) == 64
    assert float(ds["worst_drho"]) == 0.0  # the worst is taken among converged corners
    assert "diverged" in ds.attrs["factorial_note"] and "main_effect" not in ds
    summary, members = ensembles(
        wild.replace(density_kg_m3=1e-3),
        TWO_CASES,
        sizes=EnsembleSizes(6, 0, 0),
        progress=False,
    )
    assert members["box"].sizes["member"] == 6
    assert (summary["n_diverged"].values == 6).all()
    assert (members["face"]["status"].values == 1).all()
    assert (summary["worst_member"].values == -1).all() and np.isnan(summary["worst_psi"]).all()


def test_worst_case_batches_the_swarm(tiny, monkeypatch):
    calls = []
    real = wc_mod.simulate_psi  # the search's objective: the array path

    def counting(scenario, values, names=None, **kw):
        calls.append(len(values))
        return real(scenario, values, names, **kw)

    monkeypatch.setattr(wc_mod, "simulate_psi", counting)
    space = ParameterSpace.default().fix(drho=1.25)
    ds = worst_case(tiny, space, sizes=WorstCaseSizes({6: 5}, 3, 1), seed=1, progress=False)
    nit = int(ds["n_iterations"])
    assert calls[: nit + 1] == [5] * (nit + 1)  # one batch per iteration, whole swarm
    assert int(ds["n_evaluations"]) == 5 * (nit + 1) and int(ds["n_particles"]) == 5
    assert float(ds["psi_worst"]) == pytest.approx(np.nanmax(ds["value"].values))
    assert float(ds["worst_psi"]) == pytest.approx(float(ds["psi_worst"]))
    assert list(ds["parameter"].values) == list(space.free_names)
    assert list(ds["parameter_units"].values) == ["1"] * 3 + ["deg"] * 3
    lo, hi = ds["lower"].values, ds["upper"].values
    assert np.all((ds["x_worst"].values >= lo) & (ds["x_worst"].values <= hi))
    assert float(ds["worst_drho"]) == 1.25
    _check_schema(ds)


def test_same_seed_same_swarm(tiny):
    sizes = WorstCaseSizes({7: 4}, 2, 1)
    a = worst_case(tiny, sizes=sizes, seed=5, progress=False)
    b = worst_case(tiny, sizes=sizes, seed=5, progress=False)
    xr.testing.assert_equal(a.drop_attrs(), b.drop_attrs())


def test_worst_case_restarts_keep_the_best_swarm(tiny):
    space = ParameterSpace.default().fix(drho=1.25)
    ds = worst_case(tiny, space, sizes=WorstCaseSizes({6: 4}, 2, 3), seed=3, progress=False)
    one = worst_case(tiny, space, sizes=WorstCaseSizes({6: 4}, 2, 1), seed=4, progress=False)
    assert ds.sizes["restart"] == 3
    assert float(ds["psi_worst"]) == float(ds["restart_psi_worst"].max())
    assert float(ds["restart_psi_worst"][1]) == float(one["psi_worst"])  # seed + 1
    with pytest.raises(ValueError, match="restarts"):
        worst_case(tiny, space, sizes=WorstCaseSizes({6: 4}, 2, 0), seed=3, progress=False)


def test_worst_case_sizes_come_from_the_profile(tiny):
    sizes = aocs_lib.profile("quick").worst_case
    quick = worst_case(tiny, profile="quick", seed=1, progress=False)
    assert str(quick["method"].values) == sizes.method
    assert int(quick["n_evaluations"]) == sizes.budget
    swarm = worst_case(tiny, profile=p1.profile("quick"), seed=1, progress=False)  # P1's
    assert int(swarm["n_particles"]) == 8 and int(swarm["max_iter"]) == sizes.max_iter
    with pytest.raises(ValueError, match="profile = 'quik'"):
        worst_case(tiny, profile="quik", progress=False)


def test_combined_cases_keep_a_top_level_created_stamp():
    a = xr.Dataset({"x": ("i", [1.0])}, attrs={"created": "2026-01-01T00:00:00+00:00", "k": 1})
    b = xr.Dataset({"x": ("i", [2.0])}, attrs={"created": "2026-01-01T00:00:07+00:00", "k": 1})
    out = combine_cases({"six": a, "seven": b})
    assert out.attrs["created"] == "2026-01-01T00:00:07+00:00"
    assert out.attrs["k"] == 1 and out.attrs["six:created"] == "2026-01-01T00:00:00+00:00"


def test_nominal_dataset_has_no_stray_scalar_coordinate_and_labelled_coordinates(tiny):
    from aocs_lib.studies.nominal import nominal_dataset

    ds = nominal_dataset(tiny, timeseries_s=60.0)
    assert not [c for c in ds.coords if ds[c].ndim == 0]  # no scalar `member` in every plot
    for c in ("case", "time", "u_time"):
        assert {"units", "long_name"} <= set(ds[c].attrs), c
