"""Nodal boundary sweep: ψ at every corner of the parameter box, the worst corner, and
the two-level factorial effects the corners give for free."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import requirements, statistics
from aocs_lib.methods.ensemble import HISTOGRAM_DEG
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import converged, simulate
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import STEP_ATTRS, space_attrs, step_check

#: corners besides the nominal whose ψ is rerun at finer steps (the step error of the sweep)
CHECKED_CORNERS = 3

__all__ = ["corner_sweep"]


def corner_sweep(scenario: Scenario, space: ParameterSpace | None = None) -> xr.Dataset:
    """All ``2**dim`` nodal points of the parameter box (P1 §8, table 3).

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace, optional
        Default :meth:`ParameterSpace.default` (7 free parameters → 128 corners).

    Returns
    -------
    Dataset
        Dimension ``corner``: the parameters, ``psi`` [deg] and its per-axis parts,
        ``status``; ``psi_nominal`` (the unperturbed spacecraft); the worst corner
        (``worst_corner`` and the ``worst_*`` variables of
        :func:`aocs_lib.methods.statistics.worst_member`: ψ, parameters, δJ, J̃); the
        factorial effects ``main_effect`` (parameter) and ``interaction`` (parameter,
        parameter_2) of ψ [deg] and ``psi_corner_mean`` — absent, with attr
        ``factorial_note``, if a corner diverged (an incomplete factorial has no
        effects); the step error of the sweep's ψ (:func:`~aocs_lib.studies.common.
        step_check`) over ``checked``: the nominal member and the
        :data:`CHECKED_CORNERS` worst corners (``checked_corner``, -1 for the nominal),
        ``psi_step_error_deg`` [deg], ``psi_nominal_step_error_deg`` and
        ``worst_psi_step_error_deg``, the worst corner's. With requirements in the
        scenario, the corners that violate each and the main effects on its response
        (:func:`aocs_lib.methods.requirements.corner_answers`: ``requirement_*``; each
        corner's ``angle_histogram`` too when one is temporal or mixed).

    References
    ----------
    P1 §8 and table 3; Box, Hunter & Hunter (2005) ch. 5 (factorial effects).
    """
    space = ParameterSpace.default() if space is None else space
    scenario = resolve_step(scenario)
    corners = space.corners()
    reqs = scenario.requirements
    hist = HISTOGRAM_DEG if requirements.needs_histograms(reqs) else None
    sim = simulate(scenario, corners, angle_histogram_deg=hist).rename(member="corner")
    sim = sim.assign_coords(corner=np.arange(len(corners)))
    sim["corner"].attrs.update(
        units="1", long_name="corner index (binary: bit set = upper bound, first free slowest)"
    )
    worst = statistics.worst_member(sim, scenario.inertia)
    worst = worst.rename(worst_member="worst_corner")
    worst["worst_corner"].attrs["long_name"] = "index of the worst converged corner (-1: none)"
    nominal = simulate(scenario, space.nominal())
    out = xr.merge([sim, worst], combine_attrs="override")
    out["psi_nominal"] = (
        (),
        float(nominal["psi"][0]),
        {"units": "deg", "long_name": "psi of the unperturbed spacecraft (dJ = 0, drho = 1)"},
    )
    attrs = provenance(
        scenario,
        study="nodal boundary sweep: every corner of the parameter box",
        seed=scenario.seed,
        noise=scenario.noise,
        sampler="corners",
        n_corners=len(corners),
        **space_attrs(space),
    )
    psi = np.where(converged(sim), sim["psi"].values, -np.inf)
    top = np.argsort(-psi, kind="stable")[:CHECKED_CORNERS]
    top = top[np.isfinite(psi[top])]
    checked = pd.concat([space.nominal(), corners.iloc[top]], ignore_index=True)
    chk = step_check(scenario, checked, what=f"corner sweep of {scenario.name!r}")
    chk = chk.assign_coords(checked_corner=("checked", np.concatenate([[-1], top]),
                                            {"units": "1", "long_name": "corner (-1: nominal)"}))
    out = xr.merge([out, chk], combine_attrs="override")
    out["psi_nominal_step_error_deg"] = (
        (),
        float(chk["psi_step_error_deg"].values[0]),
        {"units": "deg", "long_name": "estimated RK4 step error of psi_nominal"},
    )
    out["worst_psi_step_error_deg"] = (
        (),
        float(chk["psi_step_error_deg"].values[1]) if top.size else np.nan,
        {"units": "deg", "long_name": "estimated RK4 step error of the worst corner's psi"},
    )
    attrs.update({k: chk.attrs[k] for k in STEP_ATTRS}, step_s=float(scenario.step_s))
    try:
        fe = statistics.factorial_effects(sim, response="psi")
    except ValueError as exc:  # a diverged corner: keep the sweep, say why effects are absent
        attrs["factorial_note"] = str(exc)
    else:
        fe = fe.rename({"mean": "psi_corner_mean"})
        for c in ("parameter", "parameter_2"):
            fe[c] = fe[c].astype(object)
            fe[c].attrs.update(units="1", long_name="parameter name")
        out = xr.merge([out, fe], combine_attrs="override")
    if reqs:
        out = xr.merge([out, requirements.corner_answers(reqs, sim)],
                       combine_attrs="override")
    out.attrs = attrs
    return out
