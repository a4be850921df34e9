"""netCDF writing with provenance (SPEC §7)."""

from __future__ import annotations

import datetime as _dt
import subprocess
import warnings
from pathlib import Path

__all__ = ["write_netcdf", "provenance", "git_revision"]


def git_revision() -> str:
    """Current git commit of the working tree (``unknown`` outside a checkout)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(seed=None, data_source="unknown", **extra):
    """Dataset attrs: package version, git revision, seed, created (UTC), data source."""
    from .. import __version__

    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "package": "aocs-workbench",
        "package_version": __version__,
        "git_revision": git_revision(),
        "created": now,
        "created_utc": now,
        "data_source": data_source,
    }
    if seed is not None:
        attrs["seed"] = int(seed)
    attrs.update({k: v for k, v in extra.items() if v is not None})
    return attrs


def write_netcdf(ds, path):
    """Write with engine="h5netcdf"; without h5py fall back to netCDF3 (scipy) and warn.

    The lock pins h5netcdf but not h5py, its HDF5 backend; until it does, the
    scipy writer keeps studies running (same variables and attrs, netCDF3 file).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        ds.to_netcdf(path, engine="h5netcdf")
        return "h5netcdf"
    except ImportError as exc:
        warnings.warn(
            f"h5netcdf cannot write ({exc}); writing {path.name} as netCDF3 with scipy",
            RuntimeWarning,
            stacklevel=2,
        )
        if path.exists():
            path.unlink()
        ds3, enc = _netcdf3(ds)
        ds3.to_netcdf(path, engine="scipy", encoding=enc)
        return "scipy"


def _netcdf3(ds):
    """A copy that netCDF3 can hold: times as float seconds, int64 as int32 or float."""
    import numpy as np

    out = ds.copy()
    enc = {}
    for name, var in list(out.variables.items()):
        if np.issubdtype(var.dtype, np.datetime64):
            enc[name] = {"units": "seconds since 1970-01-01", "dtype": "float64"}
        elif var.dtype == np.int64:
            v = var.values
            small = v.size == 0 or (v.min() >= -(2**31) and v.max() < 2**31)
            out[name] = var.astype(np.int32 if small else np.float64)
    return out, enc
