"""Results as data (docs/conventions.md §5): provenance attrs and netCDF writing, for every study.

Every Dataset the workbench writes goes through :func:`write_netcdf` (netCDF-4 via
h5netcdf, whose HDF5 backend h5py is pinned in the lock) and carries the attrs of
:func:`provenance`. Files shipped with the package (scenarios, designs, the papers'
printed values, the BugSat-1 set) are found by :func:`data_path`, through
``importlib.resources``, so an installed wheel finds them as a checkout does.
"""

from __future__ import annotations

import datetime as _dt
import functools
import importlib.resources
import subprocess
from pathlib import Path

import xarray as xr

__all__ = ["data_path", "git_revision", "open_netcdf", "provenance", "write_netcdf"]


def data_path(*parts: str) -> Path:
    """Path of a file shipped in the package's ``data/`` folder (``importlib.resources``).

    ``data_path("scenarios", "drobysheva2025.toml")``. The package is installed as
    plain files (no zip), so the resource is a real path that numpy, h5netcdf and
    skyfield can open.
    """
    return Path(str(importlib.resources.files("aocs_lib").joinpath("data", *parts)))


@functools.lru_cache(maxsize=1)
def git_revision() -> str:
    """Short git revision of the checkout (``"unknown"`` outside git).

    Cached: a swarm calls the simulator hundreds of times and each call records it.
    """
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def provenance(scenario=None, **extra) -> dict:
    """Provenance attrs of docs/conventions.md §5: package version, git revision, created (UTC), and
    the scenario (JSON and digest) when given a :class:`~aocs_lib.scenario.Scenario`
    (any other value, e.g. a JSON string, is stored as it is); ``extra`` (seed,
    sampler, ...) is added with non-numeric values as strings, ``None`` values left out.
    """
    from aocs_lib import __version__

    attrs = {
        "package": "aocs-workbench",
        "package_version": __version__,
        "git_revision": git_revision(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    if hasattr(scenario, "to_json"):
        attrs["scenario"] = scenario.to_json()
        attrs["scenario_digest"] = scenario.digest()
    elif scenario is not None:
        attrs["scenario"] = str(scenario)
    attrs.update(
        {
            k: (v if isinstance(v, (int, float, str)) else str(v))
            for k, v in extra.items()
            if v is not None
        }
    )
    return attrs


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` as netCDF-4 with h5netcdf (object and unicode arrays as strings)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = ds.copy()
    for name, var in out.variables.items():
        if var.dtype.kind in "OU":
            out[name] = var.astype(str)
    out.to_netcdf(path, engine="h5netcdf", invalid_netcdf=False)
    return path


def open_netcdf(path) -> xr.Dataset:
    """Open a file written by :func:`write_netcdf`."""
    return xr.open_dataset(path, engine="h5netcdf")
