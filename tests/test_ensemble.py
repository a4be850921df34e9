"""Chunked, resumable, zarr-streamed ensembles: determinism, resume after an interruption,
refusal of a foreign store, dask workers against the threaded path, diverged members kept."""


import numpy as np
import pytest
import xarray as xr

from aocs_lib.methods import ensemble
from aocs_lib.space import ParameterSpace


@pytest.fixture(scope="module")
def space():
    return ParameterSpace.default()


def _data(ds):
    """Dataset without attrs (creation time differs between runs), loaded."""
    out = ds.load().copy()
    out.attrs = {}
    return out


def test_same_seed_gives_identical_results_and_chunking_does_not_matter(tiny, space):
    a = ensemble.run(tiny, space, 10, seed=3, chunk=4, progress=False)
    b = ensemble.run(tiny, space, 10, seed=3, chunk=10, progress=False)
    c = ensemble.run(tiny, space, 10, seed=4, chunk=4, progress=False)
    xr.testing.assert_identical(_data(a), _data(b))
    assert not np.array_equal(a["psi"].values, c["psi"].values)
    np.testing.assert_array_equal(a["member"].values, np.arange(10))
    assert a.attrs["n"] == 10 and a.attrs["seed"] == 3 and a.attrs["sampler"] == "uniform"
    assert a.attrs["scenario_digest"] == tiny.digest()


def test_store_streams_and_matches_in_memory_run(tiny, space, tmp_path):
    mem = ensemble.run(tiny, space, 9, seed=5, chunk=4, progress=False)
    ds = ensemble.run(tiny, space, 9, seed=5, chunk=4, store=tmp_path / "e.zarr", progress=False)
    xr.testing.assert_identical(_data(ds), _data(mem))
    assert ds.attrs["members_done"] == 9
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name


def test_interrupted_run_resumes_to_the_same_dataset(tiny, space, tmp_path, monkeypatch):
    full = ensemble.run(
        tiny, space, 10, seed=7, chunk=3, store=tmp_path / "full.zarr", progress=False
    )
    real = ensemble._simulate_chunk
    calls = []

    def flaky(scenario, params, timeseries, start):
        if calls:
            raise KeyboardInterrupt("simulated interruption after the first chunk")
        calls.append(start)
        return real(scenario, params, timeseries, start)

    store = tmp_path / "part.zarr"
    monkeypatch.setattr(ensemble, "_simulate_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        ensemble.run(tiny, space, 10, seed=7, chunk=3, store=store, progress=False)
    monkeypatch.setattr(ensemble, "_simulate_chunk", real)
    part = xr.open_zarr(store, chunks=None, consolidated=False)
    assert part.attrs["members_done"] == 3 and part.sizes["member"] == 3

    seen = []

    def counting(scenario, params, timeseries, start):
        seen.append(start)
        return real(scenario, params, timeseries, start)

    monkeypatch.setattr(ensemble, "_simulate_chunk", counting)
    resumed = ensemble.run(tiny, space, 10, seed=7, chunk=3, store=store, progress=False)
    assert seen == [3, 6, 9]  # the first chunk is not recomputed
    xr.testing.assert_identical(_data(resumed), _data(full))


def test_half_written_chunk_is_cut_back_on_resume(tiny, space, tmp_path):
    import zarr

    store = tmp_path / "e.zarr"
    full = ensemble.run(tiny, space, 8, seed=1, chunk=4, store=store, progress=False)
    ref = _data(full)
    # pretend the second chunk's data landed but its commit (marker and checksum, one
    # attribute write) did not
    group = zarr.open_group(str(store), mode="r+", use_consolidated=False)
    group.attrs.update(
        {"members_done": 4, "chunk_digests": group.attrs["chunk_digests"][:1]}
    )
    again = ensemble.run(tiny, space, 8, seed=1, chunk=4, store=store, progress=False)
    xr.testing.assert_identical(_data(again), ref)


@pytest.mark.parametrize(
    "change",
    [
        {"seed": 8},
        {"n": 7},
        {"scenario": {"duration_orbits": 0.04}},
        {"space": "fix"},
        {"method": "lhs"},
    ],
)
def test_store_of_another_run_is_refused(tiny, space, tmp_path, change):
    store = tmp_path / "e.zarr"
    ensemble.run(tiny, space, 6, seed=7, chunk=3, store=store, progress=False)
    kw = {"seed": 7, "n": 6, "method": "uniform"}
    scn, sp = tiny, space
    if "scenario" in change:
        scn = tiny.replace(**change["scenario"])
    elif "space" in change:
        sp = space.fix(drho=1.25)
    else:
        kw.update(change)
    with pytest.raises(ValueError, match="belongs to another ensemble"):
        ensemble.run(scn, sp, kw.pop("n"), store=store, chunk=3, progress=False, **kw)


def test_non_store_directory_is_refused(tiny, space, tmp_path):
    d = tmp_path / "junk"
    d.mkdir()
    (d / "file.txt").write_text("not zarr")
    with pytest.raises(ValueError, match="not a zarr ensemble store|another ensemble"):
        ensemble.run(tiny, space, 2, seed=1, store=d, progress=False)


@pytest.mark.parametrize("n", [0, -3, 2.5])
def test_bad_sample_size_is_refused(tiny, space, n):
    with pytest.raises(ValueError, match="n = "):
        ensemble.run(tiny, space, n, seed=1, progress=False)


def test_bad_chunk_is_refused(tiny, space):
    with pytest.raises(ValueError, match="chunk = 0"):
        ensemble.run(tiny, space, 2, seed=1, chunk=0, progress=False)


def test_per_member_noise_does_not_depend_on_chunking(tiny, space):
    scn = tiny.replace(noise="per_member")
    a = ensemble.run(scn, space, 6, seed=2, chunk=2, progress=False)
    b = ensemble.run(scn, space, 6, seed=2, chunk=6, progress=False)
    xr.testing.assert_allclose(_data(a), _data(b), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a["noise_member"].values, np.arange(6))
    # members with the same parameters but their own noise differ
    c = ensemble.run(tiny, space, 6, seed=2, chunk=6, progress=False)
    assert not np.array_equal(a["psi"].values, c["psi"].values)


def test_timeseries_are_appended_along_member(tiny, space, tmp_path):
    ds = ensemble.run(
        tiny, space, 5, seed=2, chunk=2, timeseries=20.0, store=tmp_path / "ts.zarr", progress=False
    )
    mem = ensemble.run(tiny, space, 5, seed=2, chunk=5, timeseries=20.0, progress=False)
    assert ds["angles"].dims == ("member", "time", "angle")
    xr.testing.assert_allclose(_data(ds), _data(mem), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("variant", ["per_member", "timeseries"])
def test_chunking_is_bit_identical_with_noise_per_member_and_time_series(tiny, space, variant):
    scn = tiny.replace(noise="per_member") if variant == "per_member" else tiny
    ts = 20.0 if variant == "timeseries" else None
    a = ensemble.run(scn, space, 6, seed=2, chunk=2, timeseries=ts, progress=False)
    b = ensemble.run(scn, space, 6, seed=2, chunk=6, timeseries=ts, progress=False)
    xr.testing.assert_identical(_data(a), _data(b))


def test_diverged_member_is_kept_and_flagged(tiny, space):
    # an absurd residual dipole (1e4 A m^2) spins the body beyond 1 rad/s within seconds
    wild = tiny.replace(residual_dipole_A_m2=1e4)
    ds = ensemble.run(wild, space, 4, seed=1, chunk=2, progress=False)
    assert ds.sizes["member"] == 4
    assert (ds["status"].values == 1).all()


def test_dask_workers_give_the_threaded_result(tiny, space, tmp_path):
    distributed = pytest.importorskip("distributed")
    threaded = ensemble.run(tiny, space, 8, seed=11, chunk=3, progress=False)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_dask = ensemble.run(
            tiny,
            space,
            8,
            seed=11,
            chunk=3,
            client=client,
            store=tmp_path / "d.zarr",
            progress=False,
        )
        xr.testing.assert_identical(_data(on_dask), _data(threaded))
