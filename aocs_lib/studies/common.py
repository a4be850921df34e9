"""Small pieces every study shares: the space and the provenance as attrs, the ψ of
converged members, the step error of the ψ a study reports, stacking the Datasets
of several cases, and what a study's Dataset says of its runs (orbits, how many)."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import ensemble
from aocs_lib.sim.convergence import step_error, warn_if_above
from aocs_lib.sim.simulate import psi_or_nan  # the one rule, for the studies
from aocs_lib.space import ParameterSpace

__all__ = [
    "STEP_ATTRS",
    "combine_cases",
    "psi_or_nan",
    "run_facts",
    "run_orbits",
    "space_attrs",
    "step_check",
    "study_provenance",
]

#: the attrs of :func:`aocs_lib.sim.convergence.step_error` a study carries
STEP_ATTRS = ("psi_tolerance_deg", "step_error_max_deg", "step_for_tolerance_s",
              "step_error_method")


def space_attrs(space: ParameterSpace) -> dict:
    """The parameter space as provenance attrs (JSON, free names, dimension)."""
    return {
        "space": ensemble.space_json(space),
        "free_parameters": ",".join(space.free_names),
        "n_free": space.dim,
    }


def study_provenance(scenario, study: str, *, seed, sampler: str, **extra) -> dict:
    """Provenance attrs of a sampled study's Dataset (:func:`aocs_lib.io.provenance`):
    the study, its seed, the scenario's noise and the sampler, then ``extra``."""
    return provenance(
        scenario, study=study, seed=int(seed), noise=scenario.noise, sampler=sampler, **extra
    )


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


def step_check(scenario, params, *, what: str, dim: str = "checked") -> xr.Dataset:
    """The RK4 step error of ψ for the members that make a study's headline.

    Reruns ``params`` at half and a quarter of the scenario's step over the same run
    (:func:`aocs_lib.sim.convergence.step_error`) and warns
    (:class:`~aocs_lib.sim.convergence.StepErrorWarning`, naming ``what`` and a step
    that meets it) when the estimate exceeds ``scenario.psi_tolerance_deg``.

    Returns
    -------
    Dataset
        Over ``dim``: ``psi_step_error_deg`` [deg], ``step_error_order``, and over
        (``dim``, ``step_check``): ``step_check_psi`` [deg], ``step_check_status``; attrs
        :data:`STEP_ATTRS`.
    """
    chk = step_error(scenario, params, label=dim)
    warn_if_above(chk, what)
    chk = chk.rename(step="step_check", psi_step="step_check_psi",
                     status_step="step_check_status")
    chk.attrs = {k: chk.attrs[k] for k in STEP_ATTRS}
    return chk



def run_orbits(attrs) -> float | None:
    """The run length [orbital periods] a study's Dataset records: the ``duration_orbits``
    of its ``scenario`` attr (None when it has none)."""
    try:
        value = json.loads(attrs["scenario"])["duration_orbits"]
    except (KeyError, TypeError, ValueError):
        return None
    return float(value) if isinstance(value, int | float) else None


def _count(values) -> str:
    """``"256"``, ``"26 492"``, ``"912 or 945"``: the distinct counts, grouped by spaces."""
    n = sorted({int(v) for v in np.ravel(values)})
    return " or ".join(f"{v:,}".replace(",", " ") for v in n)


def run_facts(ds: xr.Dataset) -> str:
    """What the runs of a study's Dataset were, from the Dataset alone (never typed): the
    run length (:func:`run_orbits`) and how many runs -- the simulations of a search or
    a benchmark, the corners of a sweep, the members of an ensemble -- e.g.
    ``"1 orbit per run, 256 members per case"``; ``""`` when it records neither. A
    Dataset over variants of the scenario (dimension ``variant``) has no one run length:
    it states its variants only."""
    if "variant" in ds.dims:
        return f"{ds.sizes['variant']} variants of the scenario"
    out = []
    orbits = run_orbits(ds.attrs)
    if orbits is not None:
        out.append(f"{orbits:.4g} orbit{'' if orbits == 1 else 's'} per run")
    if {"optimizer", "seed"} <= set(ds.dims):
        most = ds["n_simulations"].max().values if "n_simulations" in ds else ds.sizes.get(
            "simulation", 0
        )
        out.append(
            f"{ds.sizes['optimizer']} optimisers × {ds.sizes['seed']} seeds, up to "
            f"{_count(most)} simulations each"
        )
    elif "n_evaluations" in ds:
        out.append(f"{_count(ds['n_evaluations'].values)} simulations per case")
    elif "simulation" in ds.dims:
        n = ds["n_simulations"].values if "n_simulations" in ds else ds.sizes["simulation"]
        out.append(f"{_count(n)} simulations per case")
    elif "corner" in ds.dims:
        out.append(f"{_count(ds.sizes['corner'])} corners per case")
    elif "n_members" in ds:
        out.append(f"{_count(ds['n_members'].values)} members per case")
    return ", ".join(out)
