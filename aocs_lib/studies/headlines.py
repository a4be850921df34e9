"""The headline numbers of a scenario in one call: nominal ψ, the worst corner, the
ensemble maximum and median, the worst case found.

What a reader of a study looks at first, as one Dataset, so that many variants of a
scenario (other designs, epochs, truth fields, settle windows …) can be set side by side
(:func:`aocs_lib.studies.common.combine_cases` over a ``variant`` dimension).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import step_check
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.design import nominal_scenario
from aocs_lib.studies.ensembles import ensembles, requirement_histograms
from aocs_lib.studies.worst_case import worst_case

__all__ = ["headlines"]


def _scalar(value, units, long_name):
    return ((), float(value), {"units": units, "long_name": long_name})


def headlines(
    scenario: Scenario,
    corner_spaces: Mapping[str, ParameterSpace],
    cases: Mapping[str, ParameterSpace],
    *,
    profile="paper",
    seed: int = 2025,
    ensemble_seed: int = 2025,
    worst_case_seed: int = 2025,
    progress: bool = False,
) -> xr.Dataset:
    """Nominal ψ, the worst corner of each corner box, and per case the ensemble maximum
    and median and the worst case found.

    Parameters
    ----------
    scenario : Scenario
        A designed scenario (its reference and gains are flown).
    corner_spaces : mapping of name to ParameterSpace
        Boxes whose corners are swept (``corner`` dimension of the result).
    cases : mapping of name to ParameterSpace
        Boxes of the ensembles and worst-case searches (``case`` dimension).
    profile : str or Profile
        Sizes of the ensembles (no time series, no Sobol' indices here) and the swarms.
    seed, ensemble_seed, worst_case_seed : int
        Seeds (``seed`` is recorded; the others seed the sample and the first swarm).

    Returns
    -------
    Dataset
        ``psi_nominal`` [deg] (the unperturbed case: design field = truth, no random
        torque or residual dipole); over ``corner_box``: ``corner_worst_psi`` [deg] and
        the worst corner's parameters ``corner_worst_<name>``; over ``case``:
        ``ensemble_max_psi``, ``ensemble_median_psi`` [deg], the ensemble's worst member's
        parameters ``ensemble_worst_<name>``, ``worst_case_psi`` [deg],
        ``worst_case_evaluations``, the worst case's parameters ``worst_case_<name>``,
        ``n_lost`` (members whose status is not 0, over the ensemble); ``wall_s``. Each
        ψ headline ``X`` has its estimated RK4 step error ``X_step_error`` [deg] beside
        it (:func:`~aocs_lib.studies.common.step_check`); attrs ``step_s``,
        ``psi_tolerance_deg``.
    """
    t0 = time.perf_counter()
    scenario = resolve_step(scenario)
    prof = get_profile(profile)
    sizes = dataclasses.replace(prof.ensemble, n_timeseries=0, sobol_n=0)
    out = xr.Dataset()
    nom = simulate(nominal_scenario(scenario))
    out["psi_nominal"] = _scalar(
        nom["psi"].values[0], "deg", "psi of the unperturbed case (design field = truth, no noise)"
    )
    chk = step_check(nominal_scenario(scenario), None, what=f"nominal psi of {scenario.name!r}")
    out["psi_nominal_step_error"] = _scalar(
        chk["psi_step_error_deg"].values[0], "deg", "estimated RK4 step error of psi_nominal"
    )
    names = list(next(iter(corner_spaces.values())).names)
    cw = {k: corner_sweep(scenario, s) for k, s in corner_spaces.items()}
    out = out.assign_coords(
        corner_box=("corner_box", list(cw), {"units": "1", "long_name": "corner box"})
    )
    out["corner_worst_psi"] = (
        "corner_box",
        [float(d["worst_psi"]) for d in cw.values()],
        {"units": "deg", "long_name": "worst psi over the corners"},
    )
    out["corner_worst_psi_step_error"] = (
        "corner_box",
        [float(d["worst_psi_step_error_deg"]) for d in cw.values()],
        {"units": "deg", "long_name": "estimated RK4 step error of corner_worst_psi"},
    )
    for n in names:
        out[f"corner_worst_{n}"] = (
            "corner_box",
            [float(d[f"worst_{n}"]) for d in cw.values()],
            {
                "units": cw[next(iter(cw))][f"worst_{n}"].attrs["units"],
                "long_name": f"{n} of the worst corner",
            },
        )
    # the headlines read no histogram: the members keep one only for a requirement's
    # verdict on the time interpretations (~5 % of the ensembles' kernel time)
    summary, members = ensembles(
        scenario, cases, sizes=sizes, seed=ensemble_seed, progress=progress,
        angle_histogram_deg=requirement_histograms(scenario),
    )
    out = out.assign_coords(case=("case", list(cases), {"units": "1", "long_name": "case"}))
    out["ensemble_max_psi"] = (
        "case",
        summary["psi_max"].values,
        {"units": "deg", "long_name": "ensemble maximum of psi"},
    )
    out["ensemble_median_psi"] = (
        "case",
        summary["psi_median"].values,
        {"units": "deg", "long_name": "ensemble median of psi"},
    )
    for k, v in (("max", "worst"), ("median", "median")):
        out[f"ensemble_{k}_psi_step_error"] = (
            "case",
            summary[f"{v}_psi_step_error_deg"].values,
            {"units": "deg", "long_name": f"estimated RK4 step error of ensemble_{k}_psi"},
        )
    for n in names:
        out[f"ensemble_worst_{n}"] = (
            "case",
            summary[f"worst_{n}"].values,
            {
                "units": summary[f"worst_{n}"].attrs["units"],
                "long_name": f"{n} of the ensemble's worst member",
            },
        )
    out["n_lost"] = (
        "case",
        summary["n_diverged"].values.astype(np.int64),
        {"units": "1", "long_name": "ensemble members not tracked (status != 0)"},
    )
    out["n_members"] = (
        (),
        int(summary.attrs["n"]),
        {"units": "1", "long_name": "members per case"},
    )
    wc = {
        c: worst_case(scenario, s, profile=prof, seed=worst_case_seed, progress=progress)
        for c, s in cases.items()
    }
    out["worst_case_psi"] = (
        "case",
        [float(r["psi_worst"]) for r in wc.values()],
        {"units": "deg", "long_name": "worst psi found by the swarm"},
    )
    out["worst_case_psi_step_error"] = (
        "case",
        [float(r["worst_psi_step_error_deg"]) for r in wc.values()],
        {"units": "deg", "long_name": "estimated RK4 step error of worst_case_psi"},
    )
    out["worst_case_evaluations"] = (
        "case",
        [int(r["n_simulations"]) for r in wc.values()],
        {"units": "1", "long_name": "simulations of the search (all swarms)"},
    )
    for n in names:
        out[f"worst_case_{n}"] = (
            "case",
            [float(r[f"worst_{n}"]) for r in wc.values()],
            {
                "units": cw[next(iter(cw))][f"worst_{n}"].attrs["units"],
                "long_name": f"{n} of the worst case found",
            },
        )
    out["wall_s"] = _scalar(time.perf_counter() - t0, "s", "wall time of these numbers")
    out.attrs = provenance(scenario, study="headline numbers", seed=int(seed), profile=prof.name,
                           step_s=float(scenario.step_s),
                           psi_tolerance_deg=float(scenario.psi_tolerance_deg))
    return out
