"""The nominal study: reference motion, unperturbed relative motion, ideal vs magnetic
torque (P1 figs. 3-5)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.floquet import MULTIPLIER_ATTRS
from aocs_lib.sim.reference_torque import reference_objective
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.studies.common import STEP_ATTRS, step_check
from aocs_lib.studies.design import nominal_scenario

NOMINAL_CASES = {
    "unperturbed": "design field = truth (tilted dipole), no random torque or residual dipole "
    "(only the magnetic implementation error)",
    "dipole": "tilted-dipole truth, all disturbances",
    "igrf": "IGRF truth, all disturbances (the scenario as loaded)",
}

#: a figure title per case (the descriptions above are for tables)
NOMINAL_TITLES = {
    "unperturbed": "unperturbed",
    "dipole": "all disturbances, dipole truth",
    "igrf": "all disturbances, IGRF truth",
}


def nominal_dataset(
    scenario: Scenario,
    *,
    timeseries_s: float = 20.0,
    n_reference: int = 361,
    cases=tuple(NOMINAL_CASES),
    design_ds: xr.Dataset | None = None,
) -> xr.Dataset:
    """The nominal study (docs/conventions.md §3 item 1): P1 figs. 3-5 and psi, as one Dataset.

    Parameters
    ----------
    scenario : Scenario
        The designed scenario (``load_scenario("drobysheva2025")``).
    timeseries_s : float
        Sampling of the stored time series [s].
    n_reference : int
        Points of the reference angles over one orbit (fig. 3).
    cases : sequence of str
        Keys of :data:`NOMINAL_CASES` to simulate.
    design_ds : Dataset, optional
        The design file's Dataset; its Phi and multipliers are copied in.

    Returns
    -------
    xarray.Dataset
        ``reference_angles`` (u_time, angle) [deg]; ``angles`` (case, time, angle) [deg];
        ``torque_ideal``, ``torque_magnetic``, ``torque_difference`` (case, time, axis)
        [N m]; ``psi`` (case) [deg] with its estimated step error ``psi_step_error_deg``
        (case) [deg] (:func:`~aocs_lib.studies.common.step_check`); ``phi``, ``phi_zero``
        [N m]; P1's psi as attr.
    """
    from aocs_lib.physics.control import reference_angles

    scenario = resolve_step(scenario)
    n = scenario.orbital_rate
    t_ref = np.linspace(0.0, scenario.orbital_period_s, int(n_reference))
    ang, _, _ = reference_angles(scenario.reference_coeffs, n * t_ref, n)
    build = {
        "unperturbed": nominal_scenario,
        "dipole": lambda s: s.replace(truth_field="dipole"),
        "igrf": lambda s: s.replace(truth_field="igrf"),
    }
    runs = [
        simulate(build[c](scenario), timeseries=timeseries_s).isel(member=0, drop=True)
        for c in cases
    ]
    checks = [
        step_check(build[c](scenario), None, what=f"nominal case {c!r} of {scenario.name!r}")
        .isel(checked=0, drop=True)
        for c in cases
    ]
    chk = xr.concat(checks, dim="case", combine_attrs="override")
    step_attrs = {
        "psi_tolerance_deg": checks[0].attrs["psi_tolerance_deg"],
        "step_error_max_deg": float(chk["psi_step_error_deg"].max()),
        "step_for_tolerance_s": min(c.attrs["step_for_tolerance_s"] for c in checks),
        "step_error_method": checks[0].attrs["step_error_method"],
    }
    sim = xr.concat(runs, dim="case", coords="minimal", compat="override", join="override")
    sim = sim.assign_coords(
        case=("case", list(cases), {"units": "1", "long_name": "simulated case"})
    )
    ds = xr.Dataset(
        coords={
            "u_time": ("u_time", t_ref, {"units": "s", "long_name": "time over one orbit"}),
            "angle": sim["angle"],
            "time": sim["time"],
            "axis": sim["axis"],
            "case": sim["case"],
        }
    )
    ds["reference_angles"] = (
        ("u_time", "angle"),
        np.degrees(ang),
        {"units": "deg", "long_name": "2-3-1 angles of R relative to O1 (P1 eq. 15)"},
    )
    ds["angles"] = sim["angles"].assign_attrs(
        units="deg", long_name="2-3-1 angles of B relative to R"
    )
    ds["torque_ideal"] = sim["torque_ideal"].assign_attrs(
        units="N m", long_name="wanted control torque, body axes"
    )
    ds["torque_magnetic"] = sim["torque_magnetic"].assign_attrs(
        units="N m", long_name="torque produced by the magnetorquers, body axes"
    )
    ds["torque_difference"] = (ds["torque_ideal"] - ds["torque_magnetic"]).assign_attrs(
        units="N m", long_name="ideal minus magnetic torque (the part along B)"
    )
    ds["psi"] = sim["psi"].assign_attrs(units="deg", long_name="worst relative angle psi")
    ds["status"] = sim["status"].assign_attrs(units="1", long_name="0 ok, 1 diverged")
    for k in ("psi_step_error_deg", "step_error_order", "step_check_psi", "step_check_status"):
        ds[k] = chk[k]
    ds = ds.assign_coords(step_check=chk["step_check"])
    ds["case_description"] = (
        "case",
        [NOMINAL_CASES[c] for c in cases],
        {"units": "1", "long_name": "what each case simulates"},
    )
    phi = reference_objective(
        np.vstack([np.array(scenario.reference_coeffs_deg), np.zeros(12)]),
        scenario,
        n_grid=int(round(720 * scenario.duration_orbits)) + 1,
        n_orbits=scenario.duration_orbits,
    )
    ds["phi"] = ((), phi[0], {"units": "N m", "long_name": "P1 eq. (16) Phi of the reference"})
    ds["phi_zero"] = ((), phi[1], {"units": "N m", "long_name": "Phi of the zero reference"})
    extra = {}
    if design_ds is not None:
        for v in ("multiplier_abs", "tuned_multiplier_abs"):
            if v in design_ds:
                ds[f"design_{v}"] = design_ds[v].assign_attrs(design_ds[v].attrs)
        if "multiplier" in ds.coords:  # a design file written before the attrs were set
            ds["multiplier"].attrs.update(MULTIPLIER_ATTRS)
        extra["design_gain_choice"] = design_ds.attrs.get("gain_choice", "unknown")
    ds.attrs = provenance(
        scenario,
        title="P1 nominal case: reference motion, relative motion, ideal vs magnetic torque",
        phi_grid="whole run, 720 points per orbit",
        timeseries_s=float(timeseries_s),
        step_s=float(scenario.step_s),
        **{k: step_attrs[k] for k in STEP_ATTRS},
        **extra,
    )
    return ds
