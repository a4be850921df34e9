"""Statistical ensembles, chunked, streamed to zarr, resumable, optionally on a dask cluster.

:func:`run` draws the whole sample up front (seeded), simulates it chunk by chunk with
:func:`aocs_lib.simulate.simulate` and appends each finished chunk to a zarr store
along ``member``. Because the sample is fixed before the first chunk and members are
independent, neither the chunk size, nor an interruption and resume, nor running the
chunks on dask workers changes a single bit of the result (docs/conventions.md §2.4, §5).

Store layout (zarr format 3, written through xarray)
----------------------------------------------------
- every variable of :func:`~aocs_lib.simulate.simulate` with dimension ``member``;
  ``noise_member`` too when the scenario draws noise per member;
- group attrs: provenance (:func:`aocs_lib.io.provenance`), and the identity of
  the run: ``scenario_digest``, ``seed``, ``n``, ``sampler``, ``space`` (JSON),
  ``timeseries_s``; plus ``members_done``, the commit marker, written *after* each
  chunk's data.

On resume the identity must match exactly (a store of another scenario, seed, size,
sampler, space or time-series setting is refused with ``ValueError``); arrays longer
than ``members_done`` (a chunk interrupted half-written) are cut back before
appending.

Diverged members are kept with ``status = 1`` and never dropped (STYLE: Monte Carlo
lessons). With ``noise = "per_member"`` each member gets realisation
``noise_member`` = its global index, so it reruns alone from its stored row.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
import zarr

from aocs_lib.io import provenance
from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.progress import tqdm
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate

__all__ = ["run", "space_json", "store_identity"]

#: attrs that must agree between a store and the run that wants to resume it
IDENTITY_KEYS = ("scenario_digest", "seed", "n", "sampler", "space", "timeseries_s")


def space_json(space: ParameterSpace) -> str:
    """Canonical JSON of a parameter space (names, bounds, units, fixed values)."""
    return json.dumps(
        {
            "names": list(space.names),
            "bounds": [list(b) for b in space.bounds],
            "units": list(space.units),
            "fixed": {k: v for k, v in space.fixed},
        },
        sort_keys=True,
    )


def store_identity(
    scenario: Scenario, space: ParameterSpace, n: int, seed: int, method: str, timeseries
) -> dict:
    """The attrs that identify an ensemble run (see :data:`IDENTITY_KEYS`)."""
    return {
        "scenario_digest": scenario.digest(),
        "seed": int(seed),
        "n": int(n),
        "sampler": str(method),
        "space": space_json(space),
        # NaN is not JSON; "none" says "no time series"
        "timeseries_s": "none" if timeseries is None else float(timeseries),
    }


def _simulate_chunk(scenario: Scenario, params: pd.DataFrame, timeseries, start: int):
    """Simulate one chunk; the ``member`` coordinate is the global member index."""
    ds = simulate(scenario, params.reset_index(drop=True), timeseries=timeseries)
    ds = ds.assign_coords(member=np.arange(start, start + len(params), dtype=np.int64))
    ds["member"].attrs.update(units="1", long_name="member index (global, row of the sample)")
    if "noise_member" in params:
        ds["noise_member"] = (
            "member",
            params["noise_member"].to_numpy(np.int64),
            {"units": "1", "long_name": "noise realisation of the member (per-member noise)"},
        )
    # variable-length strings have a zarr 3 spec; fixed-width numpy strings do not
    text = [c for c in ds.coords if ds[c].dtype.kind == "U"]
    ds = ds.assign_coords({c: ds[c].astype(object) for c in text})
    ds.attrs = {}
    return ds


def _check_args(n, chunk, timeseries):
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n = {n} must be an integer >= 1 (number of members)")
    if isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1:
        raise ValueError(f"chunk = {chunk} must be an integer >= 1 (members per chunk)")
    if timeseries is not None and not (np.isfinite(timeseries) and timeseries > 0):
        raise ValueError(f"timeseries = {timeseries} must be None or a positive interval [s]")


def _open_existing(store: Path, identity: dict) -> int:
    """Check a store's identity; cut back a half-written chunk; return members done."""
    try:
        group = zarr.open_group(str(store), mode="r+")
    except Exception as exc:  # noqa: BLE001 - any unreadable store is refused the same way
        raise ValueError(f"{store} exists but is not a zarr ensemble store ({exc})") from exc
    attrs = dict(group.attrs)
    wrong = {
        k: (attrs.get(k, "<missing>"), identity[k])
        for k in IDENTITY_KEYS
        if attrs.get(k, "<missing>") != identity[k]
    }
    if wrong:
        lines = "; ".join(f"{k}: store has {a!r}, this run {b!r}" for k, (a, b) in wrong.items())
        raise ValueError(
            f"store {store} belongs to another ensemble ({lines}); refusing to mix results. "
            "Use another store path or delete this one."
        )
    done = int(attrs.get("members_done", 0))
    for _, arr in group.arrays():
        dims = arr.metadata.dimension_names or ()
        if "member" in dims:
            axis = dims.index("member")
            if arr.shape[axis] > done:
                shape = list(arr.shape)
                shape[axis] = done
                arr.resize(tuple(shape))
    return done


def _mark_done(store: Path, done: int) -> None:
    zarr.open_group(str(store), mode="r+").attrs["members_done"] = int(done)


def run(
    scenario: Scenario,
    space: ParameterSpace,
    n: int,
    seed: int,
    *,
    store=None,
    chunk: int = 2048,
    client=None,
    method: str = "uniform",
    timeseries: float | None = None,
    progress: bool = True,
) -> xr.Dataset:
    """Run a seeded ensemble of ``n`` members over ``space``, chunk by chunk.

    Parameters
    ----------
    scenario : Scenario
        Simulation inputs (its ``seed`` and ``noise`` set the disturbance noise).
    space : ParameterSpace
        Uncertain parameters; fixed ones are repeated in every row.
    n : int
        Number of members, >= 1 (P1: ``hoeffding_sample_size(0.01, 0.01)`` = 26 492).
    seed : int
        Seed of the parameter sample (``space.sample(n, seed, method)``), drawn whole
        before the first chunk, so the chunk size cannot change it.
    store : str or Path, optional
        zarr store (directory). A new store is created; an existing one of the same
        run (see :data:`IDENTITY_KEYS`) is resumed after its last complete chunk; one
        of another run is refused (``ValueError``). ``None``: keep everything in memory.
    chunk : int
        Members per :func:`~aocs_lib.simulate.simulate` call and per zarr chunk.
    client : dask.distributed.Client, optional
        Submit the chunks to its workers (each worker builds the scenario's shared
        track once and keeps it); results are appended in member order. ``None``:
        run here, the kernel's numba threads parallel over members.
    method : {"uniform", "sobol", "lhs"}
        Sampler; ``"uniform"`` (independent draws) is what Hoeffding/DKW assume.
    timeseries : float, optional
        Also store per-member time series decimated to this interval [s] (angles,
        torques, relative rate); size ``n * duration / timeseries * 12`` doubles.
    progress : bool
        Show a ``tqdm.auto`` bar (members).

    Returns
    -------
    xarray.Dataset
        Dimension ``member`` (0..n-1): the seven parameters, ``k_omega``, ``k_d``,
        ``psi`` [deg], ``psi_alpha/beta/gamma``, ``status`` (0 ok, 1 diverged; diverged
        members are kept), optionally the time series. Attrs: provenance and the run
        identity. With a ``store`` the Dataset is opened from it lazily (no dask).

    Raises
    ------
    ValueError
        ``n < 1``, ``chunk < 1``, an unknown sampler, or a store of another run.
    """
    _check_args(n, chunk, timeseries)
    n, chunk = int(n), int(chunk)
    params = space.sample(n, seed, method=method)
    if scenario.noise == "per_member":
        params["noise_member"] = np.arange(n, dtype=np.int64)
    identity = store_identity(scenario, space, n, seed, method, timeseries)
    attrs = provenance(
        scenario,
        **identity,
        noise=scenario.noise,
        chunk=chunk,
        n_free=space.dim,
        free_parameters=",".join(space.free_names),
    )

    done = 0
    if store is not None:
        store = Path(store)
        if store.exists() and any(store.iterdir()):
            done = _open_existing(store, identity)
            attrs = dict(zarr.open_group(str(store), mode="r").attrs)

    starts = list(range(done, n, chunk))
    bar = tqdm(total=n, initial=done, unit="member", disable=not progress, desc="ensemble")
    pieces = []
    try:
        for start, ds in _chunks(scenario, params, timeseries, starts, chunk, client):
            if store is None:
                pieces.append(ds)
            else:
                _append(store, ds, {**attrs, "members_done": start}, chunk, first=(start == 0))
                _mark_done(store, start + ds.sizes["member"])
            bar.update(ds.sizes["member"])
    finally:
        bar.close()

    if store is None:
        out = xr.concat(pieces, dim="member") if len(pieces) > 1 else pieces[0]
        out.attrs = attrs
        out.attrs["members_done"] = n
        return out
    return xr.open_zarr(str(store), chunks=None, consolidated=False)


def _chunks(scenario, params, timeseries, starts, chunk, client):
    """Yield ``(start, Dataset)`` in member order, computed here or on dask workers."""
    if client is None:
        for start in starts:
            sub = params.iloc[start : start + chunk]
            yield start, _simulate_chunk(scenario, sub, timeseries, start)
        return
    # scatter the scenario once; each task gets only its rows
    scn_future = client.scatter(scenario, broadcast=True)
    futures = [
        client.submit(
            _simulate_chunk,
            scn_future,
            params.iloc[start : start + chunk],
            timeseries,
            start,
            pure=False,
        )
        for start in starts
    ]
    try:
        for start, fut in zip(starts, futures, strict=True):
            yield start, fut.result()
            fut.release()
    finally:
        for fut in futures:
            fut.cancel()


def _append(store: Path, ds: xr.Dataset, attrs: dict, chunk: int, first: bool) -> None:
    # group attrs are rewritten by every xarray write, so every write carries them all
    ds = ds.copy()
    ds.attrs = dict(attrs)  # members_done still the old value: the data is not committed yet
    if first:
        encoding = {
            name: {"chunks": tuple(chunk if d == "member" else ds.sizes[d] for d in var.dims)}
            for name, var in ds.variables.items()
            if "member" in var.dims
        }
        ds.to_zarr(str(store), mode="w", encoding=encoding, consolidated=False)
    else:
        ds.to_zarr(str(store), append_dim="member", consolidated=False)
