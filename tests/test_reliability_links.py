"""Nobody let in, round 3 (issue 20): links. Someone who can write into a shared results
folder plants symbolic links where the workbench writes: the lock file of a store, the
store itself, a folder above it. No file a link points to is ever written through, two
writers never get in through two names of one store, and a link where a store should be
is refused with a message naming it and its target (before any member is computed)."""

import os

import pytest

from aocs_lib.io import LockHeldError, UnsafePathError, exclusive_lock, write_netcdf
from aocs_lib.methods import ensemble
from aocs_lib.space import ParameterSpace

N, CHUNK, SEED = 4, 4, 3


def _run(tiny, store, **kw):
    return ensemble.run(
        tiny, ParameterSpace.default(), N, seed=SEED, chunk=CHUNK, store=store, progress=False,
        **kw,
    )


@pytest.fixture()
def no_members(monkeypatch):
    """Computing a member before the store path was checked fails the test."""

    def refuse(*a, **k):
        raise AssertionError("a chunk was computed before the store path was checked")

    monkeypatch.setattr(ensemble, "_simulate_chunk", refuse)


def test_a_lock_file_planted_as_a_link_never_replaces_the_file_it_names(tmp_path, tiny):
    mine = tmp_path / "thesis.tex"
    mine.write_text("my thesis\n")
    shared = tmp_path / "shared"
    shared.mkdir()
    os.symlink(mine, shared / "e.zarr.lock")
    with pytest.raises(UnsafePathError, match=r"e.zarr.lock is a symbolic link .*thesis.tex"):
        _run(tiny, shared / "e.zarr")
    assert mine.read_text() == "my thesis\n"
    with pytest.raises(UnsafePathError, match="symbolic link"):
        with exclusive_lock(shared / "e.zarr"):
            pass
    assert mine.read_text() == "my thesis\n"


@pytest.mark.parametrize("target", ["real.zarr", "nowhere.zarr"], ids=["to-a-folder", "dangling"])
def test_a_store_that_is_a_link_is_refused_naming_its_target(tmp_path, tiny, no_members, target):
    if target == "real.zarr":
        (tmp_path / target).mkdir()
    link = tmp_path / "e.zarr"
    os.symlink(tmp_path / target, link)
    with pytest.raises(UnsafePathError, match=rf"e.zarr is a symbolic link \(to .*{target}"):
        _run(tiny, link)
    assert not (tmp_path / "nowhere.zarr").exists()


def test_two_names_of_one_store_share_one_lock(tmp_path):
    real = tmp_path / "results"
    real.mkdir()
    alias = tmp_path / "alias"
    os.symlink(real, alias)
    with exclusive_lock(alias / "e.zarr") as lock:
        assert lock == real.resolve() / "e.zarr.lock"  # named after the resolved store
        with pytest.raises(LockHeldError, match="is in use by PID"):
            with exclusive_lock(real / "e.zarr"):
                pass


def test_a_run_through_a_linked_folder_writes_the_store_once(tmp_path, tiny):
    real = tmp_path / "results"
    real.mkdir()
    os.symlink(real, tmp_path / "alias")
    ds = _run(tiny, tmp_path / "alias" / "e.zarr")
    assert ds.sizes["member"] == N and (real / "e.zarr" / "zarr.json").is_file()
    assert not list(real.glob("*.lock"))


def test_an_output_that_is_a_link_is_replaced_not_written_through(tmp_path, tiny):
    """(passes on main too) the atomic rename replaces the link itself"""
    import xarray as xr

    mine = tmp_path / "mine.nc"
    mine.write_bytes(b"my data")
    os.symlink(mine, tmp_path / "out.nc")
    write_netcdf(xr.Dataset({"x": ("a", [1.0, 2.0])}), tmp_path / "out.nc")
    assert mine.read_bytes() == b"my data"
    assert not (tmp_path / "out.nc").is_symlink()


def test_a_partial_folder_planted_as_a_link_is_refused(tmp_path):
    from aocs_lib.report.runner import PARTIAL_DIR, run_notebook

    nb = tmp_path / "nb.ipynb"
    nb.write_text('{"cells": [], "metadata": {}, "nbformat": 4, "nbformat_minor": 5}')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "reports").mkdir()
    os.symlink(elsewhere, tmp_path / "reports" / PARTIAL_DIR)
    with pytest.raises(UnsafePathError, match=r"\.partial is a symbolic link"):
        run_notebook(nb, tmp_path / "reports" / "nb.ipynb", profile="quick",
                     results_dir=tmp_path / "results", figures_dir=tmp_path / "figures")
    assert not list(elsewhere.iterdir())


def test_a_store_holding_a_link_is_refused_and_never_rewritten(tmp_path, tiny):
    store = tmp_path / "e.zarr"
    _run(tiny, store)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("mine")
    status = store / "status"
    os.rename(status, tmp_path / "status-moved")
    os.symlink(victim, status)
    check = ensemble.verify_store(store)
    assert not check.ok and not check.repairable
    assert any("status is a symbolic link" in p for p in check.problems)
    for kw in ({}, {"repair": True}):
        with pytest.raises(ensemble.StoreDamagedError, match="it holds links, so it is never"):
            _run(tiny, store, **kw)
    with pytest.raises(ensemble.StoreDamagedError):
        ensemble.repair_store(store)
    assert sorted(p.name for p in victim.iterdir()) == ["keep.txt"]
