"""Study tables and case bookkeeping shared by the studies.

A table is stored in a study Dataset as three variables ``tableN_ours``,
``tableN_paper``, ``tableN_abs_diff`` over a dimension ``tableN_row``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib import io
from aocs_lib.methods import ensemble
from aocs_lib.methods import statistics as analysis
from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.papers import p1

CASES = ("six_params", "seven_params")

_TABLE_UNITS = "per row: psi_deg, dphi*_deg in deg; J_pert[i,j] in kg m^2; others 1"


def paper_reference() -> dict:
    """P1's printed values (``data/reference_values.json``, section ``P1``)."""
    return p1.reference()


def paper_space(angle_bound_deg: float = 5.0, drho: float | None = None) -> ParameterSpace:
    """P1 eq. (20) space, optionally with other angle bounds or δρ fixed.

    Parameters
    ----------
    angle_bound_deg : float
        Half-range of ``dphi1_deg..dphi3_deg`` [deg] (P1: 5). ``0.0873`` is what P1's
        table 3 J̃ implies (5° converted to radians twice, ``5·π/180`` read as degrees).
    drho : float, optional
        Fix δρ at this value (P1's six-parameter cases: 1.25).
    """
    if not (np.isfinite(angle_bound_deg) and angle_bound_deg > 0):
        raise ValueError(f"angle_bound_deg = {angle_bound_deg} must be > 0 [deg]")
    base = ParameterSpace.default()
    a = float(angle_bound_deg)
    bounds = tuple(
        (-a, a) if name.startswith("dphi") else b
        for name, b in zip(base.names, base.bounds, strict=True)
    )
    space = ParameterSpace(base.names, bounds, base.units, {}, base.long_names, base.nominal_values)
    return space if drho is None else space.fix(drho=drho)


def case_of(space: ParameterSpace) -> str:
    """``"six_params"`` when δρ is fixed, else ``"seven_params"`` (P1's two cases)."""
    return "six_params" if "drho" in space.fixed_values else "seven_params"


# ---------------------------------------------------------------------------- tables
def table_frame(ds: xr.Dataset, table: str) -> pd.DataFrame:
    """A table stored by a study as a DataFrame ``quantity, ours, paper, abs_diff``."""
    row = f"{table}_row"
    return pd.DataFrame(
        {
            "quantity": ds[row].values.astype(str),
            "ours": ds[f"{table}_ours"].values,
            "paper": ds[f"{table}_paper"].values,
            "abs_diff": ds[f"{table}_abs_diff"].values,
        }
    )


def _table_vars(table: str, comp: pd.DataFrame, what: str) -> xr.Dataset:
    """``compare_with_paper`` output → three variables over ``{table}_row``."""
    row = f"{table}_row"
    num = lambda s: pd.to_numeric(s, errors="coerce").to_numpy(float)  # noqa: E731
    ds = xr.Dataset(
        {
            f"{table}_ours": (row, num(comp["ours"])),
            f"{table}_paper": (row, num(comp["paper"])),
            f"{table}_abs_diff": (row, num(comp["abs_diff"])),
        },
        coords={row: comp["quantity"].astype(str).to_numpy().astype(object)},
    )
    ds[f"{table}_ours"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: ours")
    ds[f"{table}_paper"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: P1 printed")
    ds[f"{table}_abs_diff"].attrs.update(units=_TABLE_UNITS, long_name=f"{what}: ours - P1")
    ds[row].attrs.update(units="1", long_name=f"row of {table}")
    return ds


def _worst_table(ds, scenario, table, paper_entry, what):
    """Worst member beside P1's; all NaN (``member = -1``) when no member converged."""
    paper = analysis.paper_worst_values(paper_entry)
    try:
        ours = analysis.worst_member_table(ds, scenario.inertia)
    except ValueError:
        if "psi" in ds and np.isfinite(np.where(ds["status"].values == 0, 1, np.nan)).any():
            raise
        n = int(ds["psi"].size)
        ours = pd.Series(
            {k: np.nan for k in paper} | {"member": -1, "n_members": n, "n_diverged": n}
        )
    comp = analysis.compare_with_paper(ours.to_dict(), paper)
    return _table_vars(table, comp, what), ours


def _ref_attrs(prefix: str, entry: Mapping) -> dict:
    out = {f"{prefix}": json.dumps(entry)}
    if "psi_deg" in entry:
        out[f"{prefix}_psi_deg"] = float(entry["psi_deg"])
    return out


def _params_frame(space: ParameterSpace, x: np.ndarray, index: str = "member") -> pd.DataFrame:
    """Rows of the free parameters ``x`` (m, dim) → full parameter DataFrame."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    fixed = space.fixed_values
    free = list(space.free_names)
    cols = {
        name: (np.full(len(x), fixed[name]) if name in fixed else x[:, free.index(name)])
        for name in space.names
    }
    return pd.DataFrame(cols, index=pd.RangeIndex(len(x), name=index))


def _space_attrs(space: ParameterSpace) -> dict:
    return {
        "space": ensemble.space_json(space),
        "free_parameters": ",".join(space.free_names),
        "n_free": space.dim,
    }


# ---------------------------------------------------------------------------- output
def combine_cases(datasets: Mapping[str, xr.Dataset], dim: str = "case") -> xr.Dataset:
    """Stack study Datasets of several cases along ``dim`` (outer join, NaN padded).

    Attrs that agree are kept; the rest are kept per case as ``<case>:<attr>``;
    ``created`` is always set at the top (the latest of the cases).
    """
    labels = list(datasets)
    dss = list(datasets.values())
    out = xr.concat(
        dss,
        dim=dim,
        join="outer",
        combine_attrs="override",
        coords="minimal",
        compat="override",
        data_vars="all",
    )
    out[dim] = np.array(labels, dtype=object)
    out[dim].attrs.update(units="1", long_name="study case")
    common = dict(dss[0].attrs)
    for ds in dss[1:]:
        common = {k: v for k, v in common.items() if k in ds.attrs and ds.attrs[k] == v}
    attrs = dict(common)
    for label, ds in zip(labels, dss, strict=True):
        attrs.update({f"{label}:{k}": v for k, v in ds.attrs.items() if k not in common})
    created = [str(ds.attrs["created"]) for ds in dss if "created" in ds.attrs]
    if created:  # cases finished in different seconds: the whole Dataset is as new as the last
        attrs["created"] = max(created)
    out.attrs = attrs
    return out


def label_tables(ds: xr.Dataset) -> xr.Dataset:
    """Mark each ``tableN_ours`` with ``paper_label`` / ``paper_value`` (for the report)."""
    for name in list(ds.data_vars):
        if name.startswith("table") and name.endswith("_ours"):
            table = name[: -len("_ours")]
            ds[name].attrs["paper_label"] = f"P1 table {table[len('table') :]}"
            ds[name].attrs["paper_value"] = np.ravel(ds[f"{table}_paper"].values).astype(float)
    return ds


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write a study Dataset (tables labelled for the report) as netCDF-4 (SPEC §7)."""
    return io.write_netcdf(label_tables(ds.copy()), path)

