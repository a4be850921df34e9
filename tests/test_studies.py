"""The P1 studies on a tiny scenario: shapes, tables beside P1's, factorial effects, the
ensemble summary (box, DKW histogram, Wilks, ECSS, Sobol'), the batched swarm, and bad
input (sample size, eps/p, foreign stores, diverged members)."""

import warnings

import numpy as np
import pytest
import xarray as xr

from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.studies import tables, worst_case
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.ensembles import ensembles as run_ensembles


@pytest.fixture(scope="module")
def corners(tiny):
    return corner_sweep(tiny)


@pytest.fixture(scope="module")
def ens(tiny):
    return run_ensembles(tiny, n=24, seed=3, n_timeseries=8, sobol_n=4, progress=False)


def _check_schema(ds):
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    for key in ("git_revision", "created", "scenario", "seed", "sampler"):
        assert key in ds.attrs, key


def test_corner_sweep_has_all_128_corners_and_p1_table3_beside_ours(corners):
    ds = corners
    assert ds.sizes["corner"] == 128
    tab = tables.table_frame(ds, "table3").set_index("quantity")
    i = int(ds["worst_corner"])
    assert tab.loc["psi_deg", "ours"] == pytest.approx(float(ds["psi"].max()))
    assert float(ds["psi"][i]) == float(ds["psi"].max())
    assert tab.loc["psi_deg", "paper"] == 41.26 and ds.attrs["P1_table3_psi_deg"] == 41.26
    for name in ("dJ11", "dphi2_deg", "drho"):
        assert tab.loc[name, "ours"] == float(ds[name][i])
    # every corner sits on the bounds
    assert set(np.unique(ds["dphi1_deg"].values)) == {-5.0, 5.0}
    assert "J_pert[3,3]" in tab.index and "psi_nominal" in ds
    _check_schema(ds)


def test_corner_sweep_factorial_effects_are_those_of_the_corner_psi(corners):
    ds = corners
    assert list(ds["parameter"].values) == list(ParameterSpace.default().names)
    up = ds["drho"].values == 1.25
    expected = ds["psi"].values[up].mean() - ds["psi"].values[~up].mean()
    assert float(ds["main_effect"].sel(parameter="drho")) == pytest.approx(expected)
    inter = ds["interaction"].values
    np.testing.assert_allclose(inter, inter.T, equal_nan=True)
    assert float(ds["psi_corner_mean"]) == pytest.approx(float(ds["psi"].mean()))


def test_corner_sweep_with_p1_double_radian_angles(tiny):
    space = tables.paper_space(angle_bound_deg=0.0873)
    ds = corner_sweep(tiny, space)
    assert set(np.unique(ds["dphi3_deg"].values)) == {-0.0873, 0.0873}
    tab = tables.table_frame(ds, "table3").set_index("quantity")
    # the J_pert off-diagonals are then of P1's size (1e-4), not 1e-3
    assert abs(tab.loc["J_pert[1,3]", "ours"]) < 2e-4
    assert ds.attrs["angle_bound_deg"] == 0.0873


def test_paper_space_rejects_bad_angle_bound():
    with pytest.raises(ValueError, match="angle_bound_deg"):
        tables.paper_space(angle_bound_deg=0.0)


def test_ensembles_summary_tables_box_histogram_wilks(ens):
    summary, members = ens
    assert list(summary["case"].values) == ["six_params", "seven_params"]
    assert (members["six_params"]["drho"].values == 1.25).all()
    assert members["seven_params"]["drho"].std() > 0
    for case in tables.CASES:
        psi = members[case]["psi"].values
        s = summary.sel(case=case)
        assert float(s["psi_max"]) == pytest.approx(psi.max())
        assert float(s["psi_median"]) == pytest.approx(np.median(psi))
        assert int(s["count"].sum()) == psi.size
        assert float(s["ecdf"][-1]) == pytest.approx(1.0)
        tab = tables.table_frame(s, "table4").set_index("quantity")
        assert tab.loc["psi_deg", "ours"] == pytest.approx(psi.max())
    assert float(summary["table4_paper"].sel(case="six_params", table4_row="psi_deg")) == 45.70
    assert float(summary["table4_paper"].sel(case="seven_params", table4_row="psi_deg")) == 43.54
    assert 0 < float(summary["wilks_quantile"][0]) < 1
    assert "Wilks" in summary.attrs["wilks_text_six_params"]
    assert summary.attrs["n_hoeffding"] == 26492
    _check_schema(summary)


def test_ensembles_ecss_from_timeseries_and_sobol(ens):
    summary, members = ens
    # the time-series ensemble is the first members of the 7-parameter ensemble
    assert summary.attrs["timeseries_psi_matches_ensemble"] == 1
    assert members["timeseries"]["angles"].dims == ("member", "time", "angle")
    e, m = summary["ecss_ensemble"].values, summary["ecss_mixed"].values
    assert np.all(e <= m + 1e-12) and np.all(np.diff(e) >= 0)
    assert summary.sizes["parameter"] == 7
    assert summary.attrs["sobol_n_evaluations"] == 4 * 9
    assert np.isfinite(summary["sobol_total_order"]).all()


@pytest.mark.parametrize("kw", [{"eps": 0.0}, {"eps": 1.5}, {"p": 0.0}, {"p": 1.0}])
def test_ensembles_pass_eps_and_p_checks_through(tiny, kw):
    with pytest.raises(ValueError, match="open interval"):
        run_ensembles(tiny, n=4, n_timeseries=0, sobol_n=0, progress=False, **kw)


@pytest.mark.parametrize("n", [0, -1])
def test_ensembles_refuse_sample_size_below_one(tiny, n):
    with pytest.raises(ValueError, match="n = "):
        run_ensembles(tiny, n=n, n_timeseries=0, sobol_n=0, progress=False)


def test_ensembles_refuse_a_store_of_another_seed(tiny, tmp_path):
    kw = dict(n=4, n_timeseries=0, sobol_n=0, progress=False, store_dir=tmp_path)
    run_ensembles(tiny, seed=1, **kw)
    assert (tmp_path / "ensembles_6.zarr").is_dir() and (tmp_path / "ensembles_7.zarr").is_dir()
    run_ensembles(tiny, seed=1, **kw)  # the same run resumes (nothing left to do)
    with pytest.raises(ValueError, match="belongs to another ensemble"):
        run_ensembles(tiny, seed=2, **kw)
    with pytest.raises(ValueError, match="belongs to another ensemble"):
        run_ensembles(tiny.replace(duration_orbits=0.04), seed=1, **kw)


def test_diverged_members_are_flagged_counted_and_shown(tiny):
    # absurd density (1e-4 kg/m^3) with drho in [0, 1.25]: drho = 0 corners stay
    # controlled, drho = 1.25 corners are spun up beyond 1 rad/s
    wild = tiny.replace(density_kg_m3=1e-4)
    base = ParameterSpace.default()
    space = ParameterSpace(
        base.names,
        base.bounds[:6] + ((0.0, 1.25),),
        base.units,
        {},
        base.long_names,
        base.nominal_values,
    )
    ds = corner_sweep(wild, space)
    status = ds["status"].values
    assert ds.sizes["corner"] == 128
    assert (status[ds["drho"].values == 1.25] == 1).all()
    assert (status[ds["drho"].values == 0.0] == 0).all()
    tab = tables.table_frame(ds, "table3").set_index("quantity")
    assert tab.loc["n_diverged", "ours"] == 64
    assert tab.loc["drho", "ours"] == 0.0  # the worst is taken among converged corners
    assert "diverged" in ds.attrs["factorial_note"] and "main_effect" not in ds
    summary, members = run_ensembles(
        wild.replace(density_kg_m3=1e-3), n=6, n_timeseries=0, sobol_n=0, progress=False
    )
    assert members["seven_params"].sizes["member"] == 6
    assert (summary["n_diverged"].values == 6).all()
    assert (members["six_params"]["status"].values == 1).all()


def test_pso_batches_the_swarm_and_reports_tables_5_and_6(tiny, monkeypatch):
    calls = []
    real = worst_case.simulate

    def counting(scenario, params, **kw):
        calls.append(len(params))
        return real(scenario, params, **kw)

    monkeypatch.setattr(worst_case, "simulate", counting)
    space = tables.paper_space(drho=1.25)
    ds = worst_case.pso_worst_case(tiny, space, n_particles=5, max_iter=3, seed=1, progress=False)
    nit = int(ds["n_iterations"])
    assert calls[: nit + 1] == [5] * (nit + 1)  # one batch per iteration, whole swarm
    assert int(ds["n_evaluations"]) == 5 * (nit + 1)
    assert float(ds["psi_worst"]) == pytest.approx(np.nanmax(ds["value"].values))
    assert list(ds["parameter"].values) == list(space.free_names)
    lo, hi = ds["lower"].values, ds["upper"].values
    assert np.all((ds["x_worst"].values >= lo) & (ds["x_worst"].values <= hi))
    t5 = tables.table_frame(ds, "table5").set_index("quantity")
    assert t5.loc["evaluations", "paper"] == 3144 and t5.loc["n_particles", "ours"] == 5
    t6 = tables.table_frame(ds, "table6").set_index("quantity")
    assert t6.loc["psi_deg", "ours"] == pytest.approx(float(ds["psi_worst"]))
    assert t6.loc["drho", "ours"] == 1.25 and t6.loc["psi_deg", "paper"] == 49.13
    _check_schema(ds)


def test_same_seed_same_swarm(tiny):
    space = tables.paper_space()
    a = worst_case.pso_worst_case(tiny, space, 4, 2, seed=5, progress=False)
    b = worst_case.pso_worst_case(tiny, space, 4, 2, seed=5, progress=False)
    xr.testing.assert_equal(a.drop_attrs(), b.drop_attrs())
    assert float(a["table6_paper"].sel(table6_row="psi_deg")) == 49.18


def test_results_written_with_units_and_paper_labels(corners, tiny, tmp_path):
    p6 = worst_case.pso_worst_case(tiny, tables.paper_space(drho=1.25), 3, 1, 1, progress=False)
    p7 = worst_case.pso_worst_case(tiny, tables.paper_space(), 3, 1, 1, progress=False)
    both = tables.combine_cases({"six_params": p6, "seven_params": p7})
    assert both.sizes["case"] == 2 and both.sizes["parameter"] == 7
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, ds in (("corners.nc", corners), ("pso.nc", both)):
            path = tables.write_netcdf(ds, tmp_path / name)
            with xr.open_dataset(path) as back:
                for var in back.data_vars.values():
                    assert "units" in var.attrs and "long_name" in var.attrs, var.name
                assert (
                    back["table3_ours" if name == "corners.nc" else "table6_ours"]
                    .attrs["paper_label"]
                    .startswith("P1 table")
                )


def test_pso_restarts_keep_the_best_swarm(tiny):
    space = tables.paper_space(drho=1.25)
    ds = worst_case.pso_worst_case(tiny, space, 4, 2, seed=3, restarts=3, progress=False)
    one = worst_case.pso_worst_case(tiny, space, 4, 2, seed=4, progress=False)
    assert ds.sizes["restart"] == 3
    assert float(ds["psi_worst"]) == float(ds["restart_psi_worst"].max())
    assert float(ds["restart_psi_worst"][1]) == float(one["psi_worst"])  # seed + 1
    with pytest.raises(ValueError, match="restarts"):
        worst_case.pso_worst_case(tiny, space, 4, 2, seed=3, restarts=0, progress=False)


def test_combined_cases_keep_a_top_level_created_stamp():
    import xarray as xr

    from aocs_lib.studies.tables import combine_cases

    a = xr.Dataset({"x": ("i", [1.0])}, attrs={"created": "2026-01-01T00:00:00+00:00", "k": 1})
    b = xr.Dataset({"x": ("i", [2.0])}, attrs={"created": "2026-01-01T00:00:07+00:00", "k": 1})
    out = combine_cases({"six": a, "seven": b})
    assert out.attrs["created"] == "2026-01-01T00:00:07+00:00"
    assert out.attrs["k"] == 1 and out.attrs["six:created"] == "2026-01-01T00:00:00+00:00"
