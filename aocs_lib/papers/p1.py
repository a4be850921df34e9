"""P1 — A. S. Drobysheva, S. S. Tkachev, *Parametric analysis and estimation of the
worst attitude accuracy of a spacecraft*, Cosmic Research 2025
(DOI 10.31857/S0023420625040066).

Everything of this paper the workbench compares with lives here and only here:

- its printed values (:func:`reference`, from ``data/reference_values.json``);
- the scenario that reproduces it (:data:`SCENARIO`) and its parameter box and cases
  (:func:`space`, :func:`cases`: δρ fixed at its upper bound, or free);
- the sizes it ran with (:func:`profile`: table 5's swarms);
- its tables as P1 prints them, ours beside its (:func:`table3` ... :func:`table6`,
  :func:`add_tables`), and the labels the report expects (:data:`TABLES`,
  :data:`FIGURES`).
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.methods.statistics import matrix_items
from aocs_lib.papers import compare_with_paper, label_tables, printed_values, table_variables
from aocs_lib.parameters import INERTIA_ERRORS, MISALIGNMENTS
from aocs_lib.profiles import RESTARTED_SWARM, Profile
from aocs_lib.profiles import profile as library_profile
from aocs_lib.space import ParameterSpace

__all__ = [
    "CASES",
    "FIGURES",
    "LABELS",
    "SCENARIO",
    "TABLE3_ANGLE_BOUND_DEG",
    "TABLES",
    "VARIANTS",
    "VARIANT_LABELS",
    "add_tables",
    "cases",
    "corner_cases",
    "ensemble_max_deg",
    "nominal_psi_deg",
    "profile",
    "reference",
    "space",
    "table1",
    "table3",
    "table4",
    "table5",
    "table6",
    "worst_case_found",
    "worst_values",
]

#: the shipped scenario that reproduces P1 (``data/scenarios/<name>.toml``)
SCENARIO = "drobysheva2025"

#: P1's two cases, in its order: δρ fixed at its upper bound (6 free), all 7 free
CASES = ("six_params", "seven_params")

#: the two computations shown side by side: P1 by P1's own methods (the scenario as
#: loaded) and our improvements (its variant ``beyond_p1``)
VARIANTS = {"p1_methods": None, "beyond_p1": "beyond_p1"}
VARIANT_LABELS = {"p1_methods": "ours, P1 methods", "beyond_p1": "ours, beyond P1"}

#: the misalignment P1's table 3 J~ implies: its ±5° converted to radians twice
#: (5·π/180 = 0.0873, then read as degrees)
TABLE3_ANGLE_BOUND_DEG = 0.0873

#: the report's expected P1 items
TABLES = tuple(f"P1 table {i}" for i in (1, 2, 3, 4, 5, 6))
FIGURES = tuple(f"P1 fig. {i}" for i in (3, 4, 5, 6, 7))

_TABLE_UNITS = (
    "per row: psi_deg, psi_step_error_deg, dphi*_deg in deg; J_pert[i,j] in kg m^2; others 1"
)


def reference() -> dict:
    """P1's printed values (tables 1-6, the nominal ψ of fig. 4, the Hoeffding size)."""
    return printed_values("P1")


def nominal_psi_deg() -> float:
    """ψ of the unperturbed case P1 reports (fig. 4, about 8°)."""
    return float(reference()["nominal"]["psi_deg"])


# ---------------------------------------------------------------------------- spaces
def space(angle_bound_deg: float | None = None) -> ParameterSpace:
    """P1's parameter box (eq. 20, the ranges of its table 2), optionally with other
    misalignment bounds ``±angle_bound_deg`` [deg] (e.g. :data:`TABLE3_ANGLE_BOUND_DEG`)."""
    t2 = reference()["table2"]
    a = t2["dphi_deg"] if angle_bound_deg is None else (-angle_bound_deg, angle_bound_deg)
    if not (np.isfinite(a[1]) and a[1] > 0):
        raise ValueError(f"angle_bound_deg = {angle_bound_deg} must be > 0 [deg]")
    bounds = {n: tuple(t2["dJ_ii"]) for n in INERTIA_ERRORS}
    bounds |= {n: (float(a[0]), float(a[1])) for n in MISALIGNMENTS}
    bounds["drho"] = tuple(t2["drho"])
    return ParameterSpace.default(**bounds)


def cases(angle_bound_deg: float | None = None) -> dict[str, ParameterSpace]:
    """P1's two cases: ``six_params`` (δρ fixed at its upper bound) and ``seven_params``."""
    s = space(angle_bound_deg)
    return {"six_params": s.fix(drho=s.bounds_of("drho")[1]), "seven_params": s}


def corner_cases() -> dict[str, ParameterSpace]:
    """The two corner sweeps: P1's box as printed (``paper_bounds``) and with the
    misalignment its table 3 actually used (:data:`TABLE3_ANGLE_BOUND_DEG`)."""
    return {"paper_bounds": space(), "p1_effective_0.0873deg": space(TABLE3_ANGLE_BOUND_DEG)}


def _labels() -> MappingProxyType:
    """:data:`LABELS`, each read from what it names (the case's space, the sweep's bound)."""
    box = reference()["table2"]["dphi_deg"]
    sweeps = {
        "paper_bounds": f"box as printed (±{float(box[1]):g}°)",
        "p1_effective_0.0873deg": f"±{TABLE3_ANGLE_BOUND_DEG:g}°",
    }
    if set(sweeps) != set(corner_cases()):
        raise ValueError(
            f"LABELS names sweeps {sorted(sweeps)}, corner_cases {sorted(corner_cases())}"
        )
    return MappingProxyType(
        {**{c: s.title for c, s in cases().items()}, **sweeps, **VARIANT_LABELS}
    )


#: the reader's name of each key of P1's runs -- its cases ("6 parameters, δρ = 1.25"),
#: its corner sweeps ("box as printed (±5°)", "±0.0873°") and our two runs ("ours, P1
#: methods"): the one mapping every table, caption and legend of P1 reads
LABELS = _labels()


def ensemble_max_deg() -> dict[str, float]:
    """P1 table 4: the largest ψ of each case's ensemble [deg], by case."""
    return {c: float(reference()["table4"][c]["psi_deg"]) for c in CASES}


def worst_case_found() -> dict[str, tuple[int, float]]:
    """P1 tables 5–6: (simulations of its swarm, worst ψ found [deg]), by case."""
    r = reference()
    return {c: (int(r["table5"][c]["evaluations"]), float(r["table6"][c]["psi_deg"]))
            for c in CASES}


def case_of(space_: ParameterSpace) -> str:
    """``"six_params"`` when δρ is fixed, else ``"seven_params"``."""
    return "six_params" if "drho" in space_.fixed_values else "seven_params"


def profile(name, variant: str | None = None) -> Profile:
    """The library's profile refined for P1's scenario.

    P1's methods (``variant=None``) search the worst case with one particle swarm, as
    P1 did, at full size with P1's swarm sizes (table 5: particles per number of free
    parameters and the iteration cap). ``beyond_p1`` keeps the library's search (the
    optimiser the benchmark of ``docs/worst_case.md`` supports, under its budget).
    """
    base = library_profile(name)
    if variant is not None:
        return base
    wc = dataclasses.replace(base.worst_case, method=RESTARTED_SWARM, restarts=1)
    if base.name == "paper":
        t5 = reference()["table5"]
        dims = {"six_params": 6, "seven_params": 7}
        wc = dataclasses.replace(
            wc,
            n_particles=MappingProxyType({dims[c]: int(t5[c]["n_particles"]) for c in CASES}),
            max_iter=int(t5["seven_params"]["max_iter"]),
        )
    return dataclasses.replace(base, worst_case=wc)


# ---------------------------------------------------------------------------- tables
def table1(scenario) -> pd.DataFrame:
    """P1 table 1 (the scenario) beside a scenario's values, as strings (no rounding).

    The gains and the epoch are ours: P1 prints neither.
    """
    t1 = reference()["table1"]
    s = scenario
    rows = [
        ("altitude [km]", t1["altitude_km"], s.altitude_km),
        ("inclination [deg]", t1["inclination_deg"], s.inclination_deg),
        ("RAAN [deg]", t1["raan_deg"], s.raan_deg),
        ("duration", t1["duration"], f"{s.duration_orbits:g} T_orb = {s.duration_s / 3600:.2f} h"),
        ("shape", t1["shape"], f"box {' x '.join(f'{100 * x:g}' for x in s.size_m)} cm"),
        ("inertia [kg m^2]", t1["inertia_kg_m2"], [float(x) for x in np.diag(s.inertia)]),
        ("CoM offset [m]", t1["com_offset_m"], list(s.com_offset_m)),
        ("density [kg/m^3]", t1["density_kg_m3"], s.density_kg_m3),
        ("dipole limit [A m^2]", t1["dipole_limit_A_m2"], s.dipole_limit_A_m2),
        ("design field", t1["design_field"], "tilted dipole (IGRF-14 degree 1, rotating)"),
        ("gravity", t1["gravity"], "central (+ J2 in the orbit)"),
        ("k_omega [N m s]", "not printed", f"{s.k_omega_N_m_s:.3e}"),
        ("k_d [N m]", "not printed", f"{s.k_d_N_m:.3e}"),
    ]
    rows = [(item, str(paper), str(ours)) for item, paper, ours in rows]
    return pd.DataFrame(rows, columns=["item", "P1", "ours"]).set_index("item")


def paper_worst_values(entry) -> dict[str, float]:
    """A P1 table entry (``reference()["table4"]["six_params"]`` ...) as the quantities of
    :func:`worst_values`."""
    out = {"psi_deg": float(entry["psi_deg"]), "drho": float(entry["drho"])}
    out.update({n: float(v) for n, v in zip(MISALIGNMENTS, entry["dphi_deg"], strict=True)})
    out.update({n: float(v) for n, v in zip(INERTIA_ERRORS, entry["dJ_ii"], strict=True)})
    for key in ("dJ", "J_pert"):
        if key in entry:
            out.update(matrix_items(key, entry[key]))
    if "n" in entry:
        out["n_members"] = int(entry["n"])
    return out


def worst_values(ds: xr.Dataset, index: str | None = "worst_member") -> dict:
    """The ``worst_*`` variables of a study as the rows of P1's tables 3, 4 and 6
    (``index``: the variable holding the worst member's index, None for a single point)."""
    out = {"member": int(ds[index])} if index is not None else {}
    out |= {"psi_deg": float(ds["worst_psi"]), "drho": float(ds["worst_drho"])}
    out.update({n: float(ds[f"worst_{n}"]) for n in MISALIGNMENTS})
    out.update({n: float(ds[f"worst_{n}"]) for n in INERTIA_ERRORS})
    out.update(matrix_items("dJ", ds["worst_dJ"].values))
    out.update(matrix_items("J_pert", ds["worst_J_pert"].values))
    out["n_members"] = int(ds["n_members"])
    out["n_diverged"] = int(ds["n_diverged"])
    # rows after main 999be83's: members lost or with too coarse a step, where counted
    for k in ("n_lost", "n_coarse"):
        if k in ds:
            out[k] = int(ds[k])
    if "worst_psi_step_error_deg" in ds:  # the worst psi's own integration error
        out["psi_step_error_deg"] = float(ds["worst_psi_step_error_deg"])
    if index is not None and out["member"] < 0:  # nothing converged: no worst member
        out = {k: (np.nan if k in paper_worst_values(_ANY) else v) for k, v in out.items()}
    return out


_ANY = {"psi_deg": 0, "drho": 0, "dphi_deg": [0] * 3, "dJ_ii": [0] * 3}


def _worst_table(table: str, ours: dict, entry, what: str) -> xr.Dataset:
    comp = compare_with_paper(ours, paper_worst_values(entry))
    return table_variables(table, comp, what, "P1", _TABLE_UNITS)


def table3(corners: xr.Dataset) -> xr.Dataset:
    """P1 table 3 (the worst corner) beside ours, from :func:`~aocs_lib.studies.corners.
    corner_sweep`'s Dataset."""
    ours = worst_values(corners, "worst_corner")
    return _worst_table("table3", ours, reference()["table3"], "P1 table 3 (worst corner)")


def table4(summary: xr.Dataset) -> xr.Dataset:
    """P1 table 4 (the worst member of each ensemble) beside ours, over ``case``, from
    :func:`~aocs_lib.studies.ensembles.ensembles`'s summary."""
    ref = reference()["table4"]
    per_case = [
        _worst_table(
            "table4", worst_values(summary.sel(case=c)), ref[c], "P1 table 4 (worst member)"
        )
        for c in summary["case"].values
    ]
    out = xr.concat(per_case, dim="case", join="outer", combine_attrs="override")
    return out.assign_coords(case=summary["case"])


def table5(result: xr.Dataset, case: str) -> xr.Dataset:
    """P1 table 5 (the swarm runs) beside ours, from a worst-case Dataset."""
    ours = {
        "max_iter": int(result["max_iter"]),
        "n_particles": int(result["n_particles"]),
        "iterations_at_stop": int(result["n_iterations"]),
        "evaluations": int(result["n_evaluations"]),
    }
    paper = {k: v for k, v in reference()["table5"][case].items() if k in ours}
    return table_variables(
        "table5", compare_with_paper(ours, paper), "P1 table 5 (PSO runs)", "P1", "1"
    )


def table6(result: xr.Dataset, case: str) -> xr.Dataset:
    """P1 table 6 (the swarm's worst point) beside ours, from a worst-case Dataset."""
    return _worst_table(
        "table6", worst_values(result, None), reference()["table6"][case], "P1 table 6 (PSO)"
    )


def add_tables(ds: xr.Dataset, study: str, case: str | None = None) -> xr.Dataset:
    """``ds`` with P1's tables of ``study`` ("corners", "ensembles", "worst_case")
    beside ours, labelled for the report (``paper_label`` attrs)."""
    if study == "corners":
        tabs = [table3(ds)]
    elif study == "ensembles":
        tabs = [table4(ds)]
    elif study == "worst_case":
        tabs = [table5(ds, case), table6(ds, case)]
    else:
        raise ValueError(f"study = {study!r}; expected 'corners', 'ensembles' or 'worst_case'")
    out = xr.merge([ds, *tabs], combine_attrs="override")
    return label_tables(out, "P1")  # relabel after stacking cases (combine_cases)
