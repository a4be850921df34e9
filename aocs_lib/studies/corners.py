"""Nodal boundary sweep: every corner of the parameter box (P1 §8, table 3)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import statistics as analysis
from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.studies.tables import (
    _ref_attrs,
    _space_attrs,
    _worst_table,
    paper_reference,
    paper_space,
)


def corner_sweep(scenario: Scenario, space: ParameterSpace | None = None) -> xr.Dataset:
    """All ``2**dim`` nodal points of the parameter box (P1 §8, table 3).

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace, optional
        Default :func:`paper_space` (7 free parameters → 128 corners).

    Returns
    -------
    Dataset
        Dimension ``corner``: the parameters, ``psi`` [deg] and its per-axis parts,
        ``status``; ``psi_nominal`` (the unperturbed spacecraft, SPEC: well below the
        worst corner); table 3 (``table3_ours/paper/abs_diff`` over ``table3_row``:
        worst ψ, its parameters, δJ and J̃; ``worst_corner``); the factorial effects
        ``main_effect`` (parameter) and ``interaction`` (parameter, parameter_2) of ψ
        [deg] and ``psi_corner_mean`` — absent, with attr ``factorial_note``, if a
        corner diverged (an incomplete factorial has no effects).

    Notes
    -----
    P1 table 3's J̃ is reproduced only with axis misalignments of ≈0.087° (5° converted
    to radians twice), i.e. P1's corner sweep effectively had no misalignment; run
    this also with ``paper_space(angle_bound_deg=0.0873)`` to compare like for like.

    References
    ----------
    P1 §8 and table 3; Box, Hunter & Hunter (2005) ch. 5 (factorial effects).
    """
    space = paper_space() if space is None else space
    corners = space.corners()
    sim = simulate(scenario, corners).rename(member="corner")
    sim = sim.assign_coords(corner=np.arange(len(corners)))
    sim["corner"].attrs.update(
        units="1", long_name="corner index (binary: bit set = upper bound, first free slowest)"
    )
    ref = paper_reference()
    tab, ours = _worst_table(sim, scenario, "table3", ref["table3"], "P1 table 3 (worst corner)")
    nominal = simulate(scenario, space.nominal())
    out = xr.merge([sim, tab], combine_attrs="override")
    out["psi_nominal"] = (
        (),
        float(nominal["psi"][0]),
        {"units": "deg", "long_name": "psi of the unperturbed spacecraft (dJ = 0, drho = 1)"},
    )
    out["worst_corner"] = ((), int(ours["member"]), {"units": "1", "long_name": "worst corner"})
    attrs = provenance(
        scenario,
        study="nodal boundary sweep (P1 §8, table 3)",
        seed=scenario.seed,
        noise=scenario.noise,
        sampler="corners",
        n_corners=len(corners),
        angle_bound_deg=float(space.bounds_of("dphi1_deg")[1]),
        **_space_attrs(space),
        **_ref_attrs("P1_table3", ref["table3"]),
        P1_note=(
            "P1 table 3 J_pert is reproduced only with 5 deg converted to radians twice "
            "(~0.087 deg): P1's corner sweep effectively had almost no axis misalignment"
        ),
    )
    try:
        fe = analysis.factorial_effects(sim, response="psi")
    except ValueError as exc:  # a diverged corner: keep the sweep, say why effects are absent
        attrs["factorial_note"] = str(exc)
    else:
        fe = fe.rename({"mean": "psi_corner_mean"})
        for c in ("parameter", "parameter_2"):
            fe[c] = fe[c].astype(object)
            fe[c].attrs.update(units="1", long_name="parameter name")
        out = xr.merge([out, fe], combine_attrs="override")
    out.attrs = attrs
    return out


