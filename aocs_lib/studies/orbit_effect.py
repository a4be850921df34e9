"""What flying the real orbit changes: the headline numbers on a TLE's SGP4 track beside
those on the mean circle the design assumed.

A scenario whose orbit is a TLE (``tle`` or ``tle_file``) flies SGP4's track, while its
design (reference motion, gains) was made on the mean circular orbit the TLE implies
(:meth:`~aocs_lib.sim.scenario.Scenario.circular`, the same design key; docs/orbit.md).
:func:`orbit_effect` computes :func:`~aocs_lib.studies.headlines.headlines` on both
tracks with the same design, spacecraft, boxes and seeds, so that the two differ by the
track only.
"""

from __future__ import annotations

from collections.abc import Mapping

import xarray as xr

from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.scenario import Scenario
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.common import combine_cases
from aocs_lib.studies.headlines import headlines

__all__ = ["ORBITS", "orbit_effect"]

#: the two tracks compared (the ``orbit`` coordinate): the mean circle (Kepler + J2 from a
#: circular state, as a scenario of circular elements flies) and SGP4 of the TLE
ORBITS = ("circular", "sgp4")


def orbit_effect(
    scenario: Scenario,
    corner_spaces: Mapping[str, ParameterSpace] | None = None,
    cases: Mapping[str, ParameterSpace] | None = None,
    *,
    profile="paper",
    seed: int = 2025,
    progress: bool = False,
) -> xr.Dataset:
    """Headline numbers on the circular and on the SGP4 track of a TLE scenario.

    Parameters
    ----------
    scenario : Scenario
        A designed scenario whose orbit is a TLE.
    corner_spaces, cases : mapping of name to ParameterSpace, optional
        Corner boxes and ensemble / worst-case boxes (default ``{"all": scenario.space}``
        for both).
    profile : str or Profile
        Ensemble and swarm sizes (:func:`~aocs_lib.studies.headlines.headlines`) and the
        run length (:meth:`~aocs_lib.profiles.Profile.scenario_changes`: one orbit at
        ``"quick"``, as a quick study flies).
    seed : int
        Seed of the ensembles and of the swarms, the same on both tracks (common random
        numbers: the tracks differ by the orbit only).
    progress : bool
        Progress bars.

    Returns
    -------
    Dataset
        The variables of :func:`~aocs_lib.studies.headlines.headlines` over ``orbit``
        (:data:`ORBITS`), and ``<X>_sgp4_minus_circular`` [deg] for the ψ headlines
        ``psi_nominal``, ``corner_worst_psi``, ``ensemble_max_psi``,
        ``ensemble_median_psi`` and ``worst_case_psi``; attrs ``tle`` (the two lines) and
        ``design_key``.

    Raises
    ------
    ValueError
        The scenario's orbit is not a TLE (there is no SGP4 track to compare).
    """
    if not scenario.tle:
        raise ValueError(
            f"scenario {scenario.name!r} has circular elements, not a TLE (tle or "
            "tle_file): there is no SGP4 track to compare"
        )
    scenario = scenario.replace(**get_profile(profile).scenario_changes(scenario))
    space = {"all": scenario.space}
    corner_spaces = space if corner_spaces is None else corner_spaces
    cases = space if cases is None else cases
    rows = {
        name: headlines(
            scn, corner_spaces, cases, profile=profile, seed=seed, ensemble_seed=seed,
            worst_case_seed=seed, progress=progress,
        )
        for name, scn in zip(ORBITS, (scenario.circular(), scenario), strict=True)
    }
    out = combine_cases(rows, dim="orbit")
    out["orbit"].attrs.update(long_name="track flown (the design is the same)")
    for k in ("psi_nominal", "corner_worst_psi", "ensemble_max_psi", "ensemble_median_psi",
              "worst_case_psi"):
        diff = out[k].sel(orbit="sgp4", drop=True) - out[k].sel(orbit="circular", drop=True)
        out[f"{k}_sgp4_minus_circular"] = diff.assign_attrs(
            units="deg", long_name=f"{k} on the SGP4 track minus on the mean circle"
        )
    out.attrs.update(tle="\n".join(scenario.tle), design_key=scenario.design_key())
    return out
