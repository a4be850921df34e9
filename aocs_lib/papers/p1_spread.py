"""What P1 leaves open, and how far each open input moves P1's headline numbers.

P1 prints neither its reference coefficients nor its gains, its epoch, its initial
argument of latitude u₀, its initial state or its settle window; it prints the
aerodynamic torque with the opposite sign (P1 eqs. 18-19); its table 1 names the tilted
dipole as the field model and its table 2 IGRF for the perturbed runs; its table 3
implies misalignments of ±0.0873° where the box says ±5°. Each open input is varied
here one at a time around the scenario as loaded (P1 by P1's methods), every other
input at its shipped value; each variant is designed by P1's method where the design
depends on it, and its headline numbers are computed
(:func:`aocs_lib.studies.headlines.headlines`). :func:`verdicts` sets the range of each
headline number over the variants beside P1's printed value.

The design seeds stand for "another run of P1's own design": a design counts only if it
meets P1's criteria — all Floquet multipliers inside the unit circle and Φ (eq. 16)
within :data:`PHI_TOLERANCE` of the best Φ of the seeds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import open_netcdf, provenance, write_netcdf
from aocs_lib.papers import p1
from aocs_lib.profiles import profile as library_profile
from aocs_lib.sim.scenario import apply_design, load_scenario
from aocs_lib.studies.common import combine_cases
from aocs_lib.studies.design import design
from aocs_lib.studies.headlines import headlines
from aocs_lib.studies.parallel import map_processes

__all__ = [
    "HEADLINES",
    "OPEN_INPUTS",
    "PHI_TOLERANCE",
    "WORKERS",
    "OpenInput",
    "open_inputs",
    "run_spread",
    "verdicts",
]

#: a seed's design meets P1's criteria when its Φ is at most this factor above the best
PHI_TOLERANCE = 1.5


@dataclass(frozen=True)
class OpenInput:
    """One variant: an input P1 leaves open, at one value."""

    name: str  # the open input
    value: str  # its value here
    changes: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    design_seed: int = 0  # seed of P1's design (0: the shipped design)
    redesign: bool = False  # the design depends on this input

    @property
    def key(self) -> str:
        return f"{self.name}={self.value}"


def open_inputs(n_seeds: int = 7) -> tuple[OpenInput, ...]:
    """The variants: the scenario as loaded, then each open input one at a time."""
    mp = MappingProxyType
    out = [OpenInput("as loaded", "P1 methods")]
    out += [
        OpenInput("design seed", str(s), design_seed=s, redesign=True)
        for s in range(1, n_seeds + 1)
    ]
    out += [
        OpenInput("epoch", e[:10], mp({"epoch": e}), redesign=True)
        for e in ("2024-04-01T00:00:00Z", "2024-07-01T00:00:00Z", "2024-10-01T00:00:00Z")
    ]
    out += [
        OpenInput("u0", f"{u:g} deg", mp({"u0_deg": u}), redesign=True)
        for u in (90.0, 180.0, 270.0)
    ]
    out += [
        OpenInput(
            "aerodynamic torque",
            "as printed (opposite sign)",
            mp({"aero_torque_sign": -1}),
            redesign=True,
        )
    ]
    out += [
        OpenInput("settle window", f"{s:g} orbits", mp({"settle_orbits": s}))
        for s in (0.0, 0.5, 2.0)
    ]
    out += [OpenInput("truth field", "IGRF (P1 table 2)", mp({"truth_field": "igrf"}))]
    return tuple(out)


#: the default set of variants
OPEN_INPUTS = open_inputs()

#: P1's headline numbers: (label, variable of headlines(), its coordinate, P1's value)
HEADLINES = (
    ("nominal psi (fig. 4)", "psi_nominal", None, lambda r: r["nominal"]["psi_deg"]),
    (
        "worst corner, box as printed (table 3)",
        "corner_worst_psi",
        {"corner_box": "paper_bounds"},
        lambda r: r["table3"]["psi_deg"],
    ),
    (
        "worst corner, +-0.0873 deg (table 3)",
        "corner_worst_psi",
        {"corner_box": "p1_effective_0.0873deg"},
        lambda r: r["table3"]["psi_deg"],
    ),
    (
        "ensemble max, 6 parameters (table 4)",
        "ensemble_max_psi",
        {"case": "six_params"},
        lambda r: r["table4"]["six_params"]["psi_deg"],
    ),
    (
        "ensemble max, 7 parameters (table 4)",
        "ensemble_max_psi",
        {"case": "seven_params"},
        lambda r: r["table4"]["seven_params"]["psi_deg"],
    ),
    (
        "worst case, 6 parameters (table 6)",
        "worst_case_psi",
        {"case": "six_params"},
        lambda r: r["table6"]["six_params"]["psi_deg"],
    ),
    (
        "worst case, 7 parameters (table 6)",
        "worst_case_psi",
        {"case": "seven_params"},
        lambda r: r["table6"]["seven_params"]["psi_deg"],
    ),
    (
        "ensemble median, 6 parameters (fig. 6)",
        "ensemble_median_psi",
        {"case": "six_params"},
        lambda r: np.nan,
    ),
    (
        "ensemble median, 7 parameters (fig. 6)",
        "ensemble_median_psi",
        {"case": "seven_params"},
        lambda r: np.nan,
    ),
)


def _design_for(variant: OpenInput, base, profile, cache_dir):
    """The P1-method design of a variant: the shipped one, or made (and cached)."""
    if not variant.redesign and variant.design_seed == 0:
        return load_scenario("drobysheva2025").replace(**variant.changes), None
    path = None
    if cache_dir is not None:
        path = (
            Path(cache_dir) / f"design-{base.design_key()}-seed{variant.design_seed}-"
            f"{library_profile(profile).name}.nc"
        )
        if path.is_file():
            with open_netcdf(path) as ds:
                d = ds.load()
            return apply_design(base, d), d
    d = design(base, profile=profile, seed=variant.design_seed, gain_sets=("floquet",))
    if path is not None:
        write_netcdf(d, path)
    return apply_design(base, d), d


#: variants computed at once per profile, each in a process of its own (every variant
#: flies its own scenario, so no two share a track and a kernel call): the two cores of
#: the machine the README times on where a variant takes tens of seconds; serial
#: elsewhere, since starting a worker (imports, the kernel's cache) costs seconds: notebook
#: 07 at profile quick took 43 s on the pool against 31 s serial (2 shared cores, load 7)
WORKERS = MappingProxyType({"paper": 2})


def run_spread(
    profile="paper",
    variants=OPEN_INPUTS,
    *,
    cache_dir=None,
    progress=True,
    seed: int = 2025,
    workers: int | None = None,
) -> xr.Dataset:
    """Headline numbers of every variant, over the dimension ``variant``.

    Parameters
    ----------
    profile : str or Profile
        Sizes (P1's table-5 swarms at ``"paper"``, via :func:`aocs_lib.papers.p1.profile`).
    variants : sequence of OpenInput
    cache_dir : path, optional
        Keep each variant's design and headline numbers there and reuse them (both are
        deterministic in the scenario, the seeds and the sizes), so that a spread stopped
        part way resumes at the variant it was in.
    seed : int
        Seed of the ensembles and of the swarms (the same for every variant: common
        random numbers, so variants differ by their input only).
    workers : int, optional
        Variants computed at once, on a process pool
        (:func:`aocs_lib.studies.parallel.map_processes`; the cores shared among them);
        default :data:`WORKERS` of the profile (1: one after the other, here).
        Every variant is deterministic in its inputs and seeds, so the numbers are those
        of ``workers=1`` (one after the other, here); only ``wall_s`` differs.

    Returns
    -------
    Dataset
        The variables of :func:`~aocs_lib.studies.headlines.headlines` over ``variant``
        (coordinates ``open_input``, ``value``), plus ``phi`` / ``phi_zero`` [N m] and
        ``max_abs_multiplier`` of each variant's design and ``meets_p1_criteria``.
    """
    prof = p1.profile(profile)
    variants = list(variants)
    done = map_processes(
        _variant_headlines,
        [(v, prof, cache_dir, seed) for v in variants],
        workers=WORKERS.get(prof.name, 1) if workers is None else workers,
        desc="spread",
        unit="variant",
        progress=progress,
    )
    rows = {v.key: h for v, (h, _) in zip(variants, done, strict=True)}
    scn = done[-1][1]
    out = combine_cases(rows, dim="variant")
    out = out.assign_coords(
        open_input=(
            "variant",
            [v.name for v in variants],
            {"units": "1", "long_name": "open input"},
        ),
        value=("variant", [v.value for v in variants], {"units": "1", "long_name": "its value"}),
    )
    seeds = [v.key for v in variants if v.name in ("as loaded", "design seed")]
    best = float(out["phi"].sel(variant=seeds).min())
    meets = (out["max_abs_multiplier"] < 1.0) & (
        (out["open_input"] != "design seed") | (out["phi"] <= PHI_TOLERANCE * best)
    )
    out["meets_p1_criteria"] = meets.astype(np.int8).assign_attrs(
        units="1",
        long_name=f"design inside P1's criteria (all |lambda| < 1; a seed's Phi within "
        f"{PHI_TOLERANCE:g} x the best of the seeds)",
    )
    out.attrs = provenance(
        load_scenario("drobysheva2025"),
        study="spread over P1's open inputs",
        seed=int(seed),
        profile=prof.name,
        variants=json.dumps([v.key for v in variants]),
        step_s=float(scn.step_s),
    )
    return out


def _variant_headlines(job):
    """One variant's headline numbers and its scenario: ``job = (variant, profile,
    cache_dir, seed)`` (a module-level function, so that a worker process can run it)."""
    v, prof, cache_dir, seed = job
    base = load_scenario("drobysheva2025", design=False).replace(**v.changes)
    scn, d = _design_for(v, base, prof, cache_dir)
    if d is None:
        with open_netcdf(p1_design_path()) as ds:
            d = ds.load()
    scn = scn.replace(**prof.scenario_changes(scn))
    done = None
    if cache_dir is not None:  # a killed spread resumes at the variant it was in
        done = Path(cache_dir) / f"headlines-{scn.digest()}-{prof.name}-seed{seed}.nc"
    if done is not None and done.is_file():
        with open_netcdf(done) as ds:
            return ds.load(), scn
    h = headlines(
        scn,
        p1.corner_cases(),
        p1.cases(),
        profile=prof,
        ensemble_seed=seed,
        worst_case_seed=seed,
    )
    h["phi"] = (
        (),
        float(d["phi"]),
        {"units": "N m", "long_name": "Phi (eq. 16) of the design"},
    )
    h["phi_zero"] = (
        (),
        float(d["phi_zero"]),
        {"units": "N m", "long_name": "Phi of the zero reference, same grid"},
    )
    h["max_abs_multiplier"] = (
        (),
        float(d["max_abs_multiplier"]),
        {"units": "1", "long_name": "largest |Floquet multiplier|"},
    )
    if done is not None:
        write_netcdf(h, done)
    return h, scn


def p1_design_path():
    from aocs_lib.sim.scenario import design_path

    return design_path(load_scenario("drobysheva2025", design=False))


def verdicts(spread: xr.Dataset) -> pd.DataFrame:
    """Each headline number: ours as loaded, its range over the variants that meet P1's
    criteria, P1's value, the signed difference, and whether P1's value is inside.

    Columns ``headline``, ``ours [deg]``, ``lo [deg]``, ``hi [deg]``, ``P1 [deg]``,
    ``ours - P1 [deg]``, ``inside``, ``n_variants``, ``argmin``, ``argmax`` (the variants
    at the ends of the range).
    """
    ref = p1.reference()
    ok = spread["meets_p1_criteria"].values.astype(bool)
    rows = []
    for label, var, sel, paper in HEADLINES:
        da = spread[var] if sel is None else spread[var].sel(sel)
        vals = da.values.astype(float)
        keys = spread["variant"].values
        good = ok & np.isfinite(vals)
        lo, hi = (float(vals[good].min()), float(vals[good].max())) if good.any() else (np.nan,) * 2
        printed = float(paper(ref))
        ours = (
            float(vals[list(keys).index(OPEN_INPUTS[0].key)])
            if OPEN_INPUTS[0].key in keys
            else np.nan
        )
        rows.append(
            {
                "headline": label,
                "ours [deg]": ours,
                "lo [deg]": lo,
                "hi [deg]": hi,
                "P1 [deg]": printed,
                "ours - P1 [deg]": ours - printed,
                "inside": bool(lo <= printed <= hi) if np.isfinite(printed) else None,
                "n_variants": int(good.sum()),
                "argmin": str(keys[good][np.argmin(vals[good])]) if good.any() else "",
                "argmax": str(keys[good][np.argmax(vals[good])]) if good.any() else "",
            }
        )
    return pd.DataFrame(rows)
