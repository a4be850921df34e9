"""P1's tables as P1 prints them, for the report: its rows and its columns, with ours
(P1's methods and beyond P1) beside P1's printed value, the signed difference in the
row's unit, the spread over what P1 leaves open (:mod:`aocs_lib.papers.p1_spread`) and a
verdict — inside the spread, or outside with the reason.

Everything is read from a results folder (the Datasets the notebooks write), so the
report needs no notebook output: :func:`report_tables`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import open_netcdf
from aocs_lib.papers import FIELD_MODELS, LaidTable, p1
from aocs_lib.parameters import INERTIA_ERRORS, MISALIGNMENTS, PARAMETERS
from aocs_lib.physics.spacecraft import perturbed_inertia
from aocs_lib.studies.common import run_facts

__all__ = ["NOTES", "QUANTITY_LABELS", "REASONS", "report_tables", "run_note", "sign_match"]

#: what a reader should know beside each table (reaches the report)
NOTES = {
    "P1 table 1": "P1 gives no epoch and no initial argument of latitude; ours are in the "
    "scenario file. P1 prints neither the reference coefficients nor the gains: ours are "
    "designed by P1's method (notebook 01).",
    "P1 table 2": "P1's table 1 names the tilted dipole as the field model and its table 2 "
    "IGRF for the perturbed runs: P1's methods here take the tilted dipole as the truth (the "
    "controller's model is the truth, P1 §8), beyond P1 IGRF; the spread includes IGRF.",
    "P1 table 3": "P1's J̃ is reproduced only with misalignments of ±0.0873° — its ±5° "
    "converted to radians twice (5·π/180 = 0.0873, read as degrees): P1's corner sweep had "
    "almost no axis misalignment. The like-for-like column is P1's methods at ±0.0873°; "
    "P1's printed δJ matrix is a misprint either way (its off-diagonals are not those of "
    "its angles).",
    "P1 table 4": "Uniform draws, the same for both cases. P1's δJ matrices here are those "
    "of real ±5° rotations.",
    "P1 table 5": "P1 counts evaluations as particles × iterations; ours include the initial "
    "swarm, particles × (iterations + 1). P1's methods run one swarm, as P1 did; beyond P1 "
    f"runs one search of {p1.profile('paper', 'beyond_p1').worst_case.method} under its budget "
    "(docs/worst_case.md), which has no particles or iterations: only its simulations count.",
    "P1 table 6": "The worst case of one swarm with P1's settings (P1 methods) and of the "
    f"budgeted {p1.profile('paper', 'beyond_p1').worst_case.method} search (beyond P1; its "
    "best-known value over 20 seeds of every optimiser is in docs/worst_case.md).",
}

#: why a printed value lies outside the spread, by (table, quantity): the measurements
#: of docs/fidelity.md (the spread study at paper scale, 17 variants inside P1's criteria)
_ANGLES = (
    "P1 prints the box's ±5° as the angles, but its δJ and J̃ are those of ±0.0873° "
    "(to 2e-4; at ±5° they differ by 0.09, tests/test_spacecraft.py): the spread is of the "
    "±0.0873° sweep P1 computed with"
)
_MIXED = (
    "an entry of the matrix of the row's δJ and δφ: those lie inside the spread one by one, "
    "the combination P1's swarm stopped at is not one a variant reached (within 0.001 of it)"
)
REASONS: dict[tuple[str, str], str] = {
    **{("P1 table 3", n): _ANGLES for n in MISALIGNMENTS},
    ("P1 table 3", "J_pert[2,2]"): "ours 0.1187500 (0.95 × 0.125 kg m² at the bound "
    "δJ22 = −0.05; the 0.0873° mixing moves it by 1e-8), P1's 0.11874 is 1e-5 below: a "
    "last digit cut, not rounded",
    ("P1 table 6", "dJ33"): "every variant's swarm ends on the bound −0.05, toward which ψ "
    "grows; P1's stopped 0.001 inside it",
    ("P1 table 6", "dJ[1,1]"): _MIXED,
    ("P1 table 6", "dJ[1,3]"): _MIXED,
    ("P1 table 6", "J_pert[2,2]"): _MIXED,
    ("P1 table 4", "dJ22"): "the worst of the random members: its coordinates that ψ "
    "depends on weakly are draws (17 variants, 17 draws between −0.047 and +0.044)",
    ("P1 table 4", "dJ[2,3]"): _MIXED,
    ("P1 table 4", "J_pert[2,2]"): _MIXED,
}

_MATRIX = ("dJ", "J_pert")

#: P1 table 5's swarm rows for a run that searched by another method
_NOT_A_SWARM = "— (not a swarm)"


#: P1 table 3's two corner sweeps (keys of :func:`p1.corner_cases`): the like-for-like
#: one (the misalignment P1 computed with) and the box as printed
_LIKE_FOR_LIKE, _AS_PRINTED = "p1_effective_0.0873deg", "paper_bounds"

#: the matrices of the worst-member tables: (quantity key, symbol, unit, what it is)
_MATRICES = (
    ("dJ", "δJ", "1", "δJ = diag(√(1 + δJ_ii)) D(δφ)"),
    ("J_pert", "J̃", "kg m²", "J̃ = δJᵀ J δJ, the perturbed inertia"),
)


def _row_label(sym: str, unit: str) -> str:
    return f"{sym} [{unit}]"


def _rows() -> list[tuple[str, str, str]]:
    """(label, quantity, unit) of the worst-member tables, in P1's order."""
    rows = [("Ψ", "psi_deg", "deg"), ("δρ", "drho", "1")]
    rows += [(PARAMETERS[n].symbol, n, PARAMETERS[n].unit) for n in MISALIGNMENTS]
    rows += [(PARAMETERS[n].symbol, n, PARAMETERS[n].unit) for n in INERTIA_ERRORS]
    for key, sym, unit, _ in _MATRICES:
        rows += [(f"{sym}[{i},{j}]", f"{key}[{i},{j}]", unit) for i in (1, 2, 3) for j in (1, 2, 3)]
    return rows


#: the reader's name of each quantity of a worst-member row (:func:`p1.worst_values`):
#: ``"J_pert[1,1]"`` -> ``"J̃[1,1] [kg m²]"``, ``"psi_deg"`` -> ``"Ψ [deg]"``
QUANTITY_LABELS = {q: _row_label(sym, unit) for sym, q, unit in _rows()}

#: the matrix rows the report folds away, one block of nine per matrix
_FOLDED = tuple(
    (f"{sym}, entry by entry ({what}) [{unit}]",
     tuple(_row_label(s, u) for s, q, u in _rows() if q.startswith(f"{key}[")))
    for key, sym, unit, what in _MATRICES
)


def _open(results_dir: Path, name: str) -> xr.Dataset | None:
    path = Path(results_dir) / name
    if not path.is_file():
        return None
    with open_netcdf(path) as ds:
        return ds.load()


def _spread(fid: xr.Dataset | None, prefix: str, sel: dict) -> dict[str, np.ndarray]:
    """Every worst-member quantity over the variants that meet P1's criteria."""
    if fid is None:
        return {}
    keep = fid["meets_p1_criteria"].values.astype(bool)
    psi_var = {
        "corner_worst_": "corner_worst_psi",
        "ensemble_worst_": "ensemble_max_psi",
        "worst_case_": "worst_case_psi",
    }[prefix]
    get = lambda v: fid[v].sel(sel).values[keep].astype(float)  # noqa: E731
    out = {"psi_deg": get(psi_var)}
    for n in PARAMETERS:
        out[n] = get(f"{prefix}{n}")
    J = np.diag(p1.reference()["table1"]["inertia_kg_m2"])
    mats = [
        perturbed_inertia(
            J, [out[n][k] for n in INERTIA_ERRORS], [out[n][k] for n in MISALIGNMENTS]
        )
        for k in range(keep.sum())
    ]
    for key, m in zip(_MATRIX, zip(*mats, strict=True), strict=True):
        arr = np.array(m)
        for i in range(3):
            for j in range(3):
                out[f"{key}[{i + 1},{j + 1}]"] = arr[:, i, j]
    return out


def _half_last_digit(x: float) -> float:
    """Half a unit in the last digit P1 printed (41.26 -> 0.005): the print's rounding."""
    s = repr(float(x))
    if "e" in s:
        return 0.0
    return 0.5 * 10.0 ** -len(s.split(".")[1].rstrip("0") or "")


def _verdict(label, quantity, printed, lo, hi):
    """ "inside" when P1's value lies in the spread (within the print's rounding), else
    "outside: <reason>"."""
    if not (np.isfinite(printed) and np.isfinite(lo) and np.isfinite(hi)):
        return ""
    # the print's rounding, and a float's: 0.11875 printed as 0.1187 is inside [0.11875, ..]
    tol = _half_last_digit(printed) * (1.0 + 1e-9)
    if lo - tol <= printed <= hi + tol:
        return "inside"
    return "outside: " + REASONS.get((label, quantity), "see docs/fidelity.md")


def _worst_table(label, caption, runs, printed, fid_prefix, fid_sel, fid) -> LaidTable:
    """One case of a worst-member table: rows as P1's, ours beside P1's."""
    spread = _spread(fid, fid_prefix, fid_sel)
    frame = []
    for sym, q, unit in _rows():
        row = {"": _row_label(sym, unit), "P1": printed.get(q, np.nan)}
        for col, values in runs.items():
            row[col] = values.get(q, np.nan) if values else np.nan
        first = next(iter(runs.values())) or {}
        row["P1 methods − P1"] = first.get(q, np.nan) - row["P1"]
        s = spread.get(q)
        s = s[np.isfinite(s)] if s is not None else None  # a variant with no result: not a bound
        lo, hi = (float(np.min(s)), float(np.max(s))) if s is not None and s.size else (np.nan,) * 2
        row["spread lo"], row["spread hi"] = lo, hi
        row["verdict"] = _verdict(label, q, row["P1"], lo, hi)
        frame.append(row)
    signs = {"": "signs of (δρ − 1, δφ, δJ_ii) = P1's", "P1": ""}
    for col, values in runs.items():
        signs[col] = sign_match(values, printed) if values else ""
    frame.append(signs)
    return pd.DataFrame(frame).set_index("")


def run_note(dss: dict) -> str:
    """What the runs of a table were, read from their Datasets (never typed): each run's
    orbits and members or simulations (:func:`~aocs_lib.studies.common.run_facts`), and
    the members Hoeffding/DKW asks for the ensemble's ε and p."""
    parts, hoeffding = [], set()
    for key, ds in dss.items():
        if ds is None:
            continue
        facts = run_facts(ds)
        if facts:
            parts.append(f"{p1.VARIANT_LABELS[key]}: {facts}")
        if "n_hoeffding" in ds.attrs:
            a = ds.attrs
            eps, p = float(a.get("eps", "nan")), float(a.get("p", "nan"))
            hoeffding.add((int(a["n_hoeffding"]), eps, p))
    out = "; ".join(parts) + "." if parts else ""
    for n, eps, p in sorted(hoeffding):
        n_text = f"{n:,}".replace(",", " ")
        out += f" Hoeffding/DKW asks {n_text} members for ε = {eps:g}, p = {p:g}."
    return out.strip()


def sign_match(ours: dict, printed: dict) -> str:
    """ "yes", or the parameters whose sign differs from P1's: does our worst point sit at
    P1's corner (δρ above or below 1, each angle and moment error above or below 0)?"""
    keys = ["drho", *MISALIGNMENTS, *INERTIA_ERRORS]
    offset = {"drho": 1.0}
    differ = [
        PARAMETERS[k].symbol
        for k in keys
        if np.sign(ours.get(k, np.nan) - offset.get(k, 0.0))
        != np.sign(printed.get(k, np.nan) - offset.get(k, 0.0))
    ]
    return "yes" if not differ else "no: " + ", ".join(differ)


def _case_values(ds, case, index):
    if ds is None:
        return None
    sub = ds.sel(case=case) if "case" in ds.dims else ds
    return p1.worst_values(sub, index)


def _variant_files(results_dir, stem: str) -> dict:
    """``<stem>.nc`` (P1 methods) and ``<stem>-beyond_p1.nc`` by run key (None: absent)."""
    return {
        k: _open(results_dir, f"{stem}{'' if v is None else '-' + v}.nc")
        for k, v in p1.VARIANTS.items()
    }


def report_tables(results_dir) -> list[LaidTable]:
    """P1 tables 1-6 laid out as P1 prints them, from the Datasets in ``results_dir``.

    Tables 1 and 2 come from the scenario files; tables 3-6 only where the P1-methods
    Dataset of their study exists (a missing one is missing in the report too).
    """
    ref = p1.reference()
    fid = _open(results_dir, "fidelity.nc")
    tables = [_table1(), _table2()]
    corners = _variant_files(results_dir, "corners")
    if corners["p1_methods"] is not None:
        lab = p1.LABELS
        runs3 = {
            f"{lab[run]}, {lab[box]}": _case_values(corners[run], box, "worst_corner")
            for run, box in (
                ("p1_methods", _LIKE_FOR_LIKE), ("p1_methods", _AS_PRINTED),
                ("beyond_p1", _AS_PRINTED),
            )
        }
        t3 = _worst_table(
            "P1 table 3",
            "",
            runs3,
            p1.paper_worst_values(ref["table3"]),
            "corner_worst_",
            {"corner_box": _LIKE_FOR_LIKE},
            fid,
        )
        tables.append(
            LaidTable(
                "P1 table 3",
                f"the worst corner of the box ({corners['p1_methods'].sizes['corner']} corners)",
                t3,
                " ".join(filter(None, (run_note(corners), NOTES["P1 table 3"]))),
                ("corners.nc", "corners-beyond_p1.nc"),
                _FOLDED,
            )
        )
    for label, stem, prefix, what, index, printed in (
        (
            "P1 table 4",
            "ensembles",
            "ensemble_worst_",
            "the worst member of each ensemble",
            "worst_member",
            "table4",
        ),
        (
            "P1 table 6",
            "worst_case",
            "worst_case_",
            "the worst case found by the swarm",
            None,
            "table6",
        ),
    ):
        dss = _variant_files(results_dir, stem)
        if dss["p1_methods"] is None:
            continue
        parts = {}
        for case in p1.CASES:
            runs = {p1.VARIANT_LABELS[k]: _case_values(ds, case, index) for k, ds in dss.items()}
            parts[case] = _worst_table(
                label,
                "",
                runs,
                p1.paper_worst_values(ref[printed][case]),
                prefix,
                {"case": case},
                fid,
            )
        frame = pd.concat(_titled(parts), axis=1, names=["case", ""])
        note = " ".join(filter(None, (run_note(dss), NOTES[label])))
        tables.append(
            LaidTable(
                label, what, frame, note, (f"{stem}.nc", f"{stem}-beyond_p1.nc"), _FOLDED
            )
        )
        if label == "P1 table 4":
            t5 = _table5(results_dir)
            if t5 is not None:
                tables.append(t5)
    return sorted(tables, key=lambda t: int(t.label.split()[-1]))


def _titled(parts: dict) -> dict:
    """P1's cases by their reader's names ("6 parameters, δρ = 1.25"), not their keys."""
    return {p1.LABELS.get(c, c): frame for c, frame in parts.items()}


def _table1() -> LaidTable:
    from aocs_lib.sim.scenario import load_scenario

    frame = p1.table1(load_scenario("drobysheva2025"))
    beyond = p1.table1(load_scenario("drobysheva2025", variant="beyond_p1"))
    frame = frame.rename(columns={"ours": p1.VARIANT_LABELS["p1_methods"]})
    frame[p1.VARIANT_LABELS["beyond_p1"]] = beyond["ours"]
    return LaidTable("P1 table 1", "the problem's parameters", frame, NOTES["P1 table 1"])


def _table2() -> LaidTable:
    from aocs_lib.sim.scenario import load_scenario

    t2 = p1.reference()["table2"]
    scns = {k: load_scenario("drobysheva2025", variant=v) for k, v in p1.VARIANTS.items()}
    box = p1.space()

    def ours(fn):
        return {p1.VARIANT_LABELS[k]: fn(s) for k, s in scns.items()}

    rows = [
        ("field model (truth)", t2["truth_field"],
         ours(lambda s: FIELD_MODELS.get(s.truth_field, s.truth_field))),
        ("δρ [1]", t2["drho"], ours(lambda s: list(box.bounds_of("drho")))),
        ("δJ_ii [1]", t2["dJ_ii"], ours(lambda s: list(box.bounds_of("dJ11")))),
        ("δφ_i [deg]", t2["dphi_deg"], ours(lambda s: list(box.bounds_of("dphi1_deg")))),
        (
            "external disturbance",
            t2["disturbance_torque"],
            ours(
                lambda s: (
                    f"U(-{s.random_torque_fraction:g}, {s.random_torque_fraction:g}) |M_grav|"
                    f" per component, held {s.disturbance_hold_s:g} s"
                    if s.random_torque
                    else "off"
                )
            ),
        ),
        ("J2 parameter [m^5/s^2]", t2["j2_parameter_m5_s2"], ours(lambda s: s.eps_j2_m5_s2)),
        (
            "residual dipole [A m^2]",
            t2["residual_dipole_A_m2"],
            ours(
                lambda s: (
                    [-s.residual_dipole_A_m2, s.residual_dipole_A_m2]
                    if s.residual_dipole
                    else "off"
                )
            ),
        ),
    ]
    frame = pd.DataFrame(
        [{"": item, "P1": str(p), **{k: str(v) for k, v in o.items()}} for item, p, o in rows]
    ).set_index("")
    return LaidTable(
        "P1 table 2", "the parameters of the perturbed runs", frame, NOTES["P1 table 2"]
    )


def _table5(results_dir) -> LaidTable | None:
    t5 = p1.reference()["table5"]
    dss = _variant_files(results_dir, "worst_case")
    if dss["p1_methods"] is None:
        return None
    rows = [
        ("iteration cap", "max_iter", "max_iter"),
        ("particles", "n_particles", "n_particles"),
        ("iterations at stop", "iterations_at_stop", "n_iterations"),
        ("evaluations (all swarms or the search)", "evaluations", "restart_n_evaluations"),
    ]
    parts = {}
    for case in p1.CASES:
        frame = []
        for label, key, var in rows:
            row = {"": label, "P1": float(t5[case][key])}
            for k, ds in dss.items():
                if ds is None:
                    row[p1.VARIANT_LABELS[k]] = np.nan
                    continue
                if var not in ds and var == "restart_n_evaluations":
                    var_k = "n_evaluations"  # one search (e.g. cmaes_edges), not swarms
                else:
                    var_k = var
                if "simulation" in ds.dims and var_k != "n_evaluations":
                    row[p1.VARIANT_LABELS[k]] = _NOT_A_SWARM  # no particles, no iterations
                    continue
                v = ds[var_k].sel(case=case)
                row[p1.VARIANT_LABELS[k]] = float(v.sum() if "restart" in v.dims else v)
            row["P1 methods − P1"] = row[p1.VARIANT_LABELS["p1_methods"]] - row["P1"]
            frame.append(row)
        parts[case] = pd.DataFrame(frame).set_index("")
    return LaidTable(
        "P1 table 5",
        "the swarm searches",
        pd.concat(_titled(parts), axis=1),
        " ".join(filter(None, (run_note(dss), NOTES["P1 table 5"]))),
        ("worst_case.nc", "worst_case-beyond_p1.nc"),
    )
