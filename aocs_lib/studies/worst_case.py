"""Worst case by particle swarm: the point of the box with the largest ψ (P1 §6)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import pso, statistics
from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.profiles import WorstCaseSizes
from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.studies.common import psi_or_nan, space_attrs

__all__ = ["swarm_history", "worst_case"]

_HISTORY_UNITS = {
    "position": "per parameter (see parameter_units)",
    "value": "deg",
    "best_value": "deg",
    "best_position": "per parameter (see parameter_units)",
    "c_in": "1",
    "c_cog": "1",
    "c_soc": "1",
    "lower": "per parameter",
    "upper": "per parameter",
}


def swarm_history(res: pso.PSOResult) -> tuple[xr.Dataset, dict]:
    """A swarm's history with units and coordinate descriptions, and its attrs."""
    hist = res.history.copy()
    attrs = dict(hist.attrs)
    hist.attrs = {}
    for k, u in _HISTORY_UNITS.items():
        hist[k].attrs["units"] = u
    hist["parameter"] = hist["parameter"].astype(object)
    for c, ln in (("iteration", "PSO iteration (0 = initial swarm)"), ("particle", "particle")):
        hist[c].attrs.update(units="1", long_name=ln)
    hist["parameter"].attrs.update(units="1", long_name="parameter name")
    return hist, attrs


def worst_case(
    scenario: Scenario,
    space: ParameterSpace | None = None,
    *,
    profile="paper",
    sizes: WorstCaseSizes | None = None,
    seed: int = 2025,
    tol: float = 1e-4,
    patience: int = 10,
    radius: float = 0.05,
    schedule: pso.Schedule | None = None,
    progress: bool = True,
) -> xr.Dataset:
    """Worst ψ over ``space`` by particle swarm (P1 §6, eqs. 13-14).

    The objective is ψ of the batched simulator: each iteration simulates the whole
    swarm in one :func:`~aocs_lib.sim.simulate.simulate` call. A diverged particle
    gives NaN, which the swarm treats as the worst value for itself (never preferred)
    and counts in ``n_nonfinite``.

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace, optional
        Search box (its free parameters); default :meth:`ParameterSpace.default`.
    profile : str or Profile
        Swarm sizes (``profile.worst_case``): particles for the box's dimension,
        iterations, restarts; ``sizes`` overrides them.
    seed : int
        Seed of the first swarm; restart ``r`` uses ``seed + r``.
    tol, patience, radius, schedule
        Stopping rule and coefficients, see :func:`aocs_lib.methods.pso.maximize`.

    Returns
    -------
    Dataset
        The kept swarm's history (``position`` (iteration, particle, parameter),
        ``value``, ``best_value`` [deg], coefficients); ``psi_worst`` [deg], ``x_worst``
        (parameter), ``parameter_units``, ``n_particles``, ``max_iter``,
        ``n_iterations``, ``n_evaluations`` (``n_particles * (nit + 1)``, initial swarm
        included), ``n_nonfinite``, ``stop_reason``; ``restart_*`` over ``restart``
        (every swarm's best ψ, iterations, evaluations) and ``best_restart``; the
        ``worst_*`` variables of :func:`aocs_lib.methods.statistics.worst_member` at the
        worst point (its δJ and J̃).

    Notes
    -----
    Restarts: a single swarm can stop early on a local maximum of the rugged ψ
    landscape; independent swarms are the cheap cure, the best is kept.
    """
    space = ParameterSpace.default() if space is None else space
    sizes = get_profile(profile).worst_case if sizes is None else sizes
    restarts, max_iter = sizes.restarts, sizes.max_iter
    n_particles = sizes.particles(space.dim)
    if isinstance(restarts, bool) or int(restarts) != restarts or restarts < 1:
        raise ValueError(f"restarts = {restarts} must be an integer >= 1")
    free = space.free_names
    bounds = [space.bounds_of(k) for k in free]

    def objective(x):
        return psi_or_nan(simulate(scenario, space.frame(x)))

    results = [
        pso.maximize(
            objective,
            bounds,
            n_particles=n_particles,
            max_iter=max_iter,
            seed=seed + r,
            tol=tol,
            patience=patience,
            radius=radius,
            schedule=schedule,
            names=list(free),
            progress=progress,
        )
        for r in range(int(restarts))
    ]
    best_r = int(np.argmax([r.fun if np.isfinite(r.fun) else -np.inf for r in results]))
    res = results[best_r]
    worst = statistics.worst_member(simulate(scenario, space.frame(res.x)), scenario.inertia)
    hist, hist_attrs = swarm_history(res)
    out = xr.merge([hist, worst.drop_vars("worst_member")], combine_attrs="override")  # one point
    out["psi_worst"] = ((), float(res.fun), {"units": "deg", "long_name": "worst psi found"})
    out["x_worst"] = (
        "parameter",
        np.asarray(res.x, dtype=float),
        {"units": "see parameter_units", "long_name": "parameters of the worst psi"},
    )
    out["parameter_units"] = (
        "parameter",
        np.array([space.units_of(k) for k in free], dtype=object),
        {"units": "1", "long_name": "unit of each parameter"},
    )
    for k, v, ln in (
        ("n_particles", n_particles, "particles per swarm"),
        ("max_iter", max_iter, "iteration cap"),
        ("n_iterations", res.nit, "iterations at stop"),
        ("n_evaluations", res.nfev, "objective evaluations (initial swarm included)"),
        ("n_nonfinite", res.n_nonfinite, "NaN values (diverged particles)"),
    ):
        out[k] = ((), int(v), {"units": "1", "long_name": ln})
    rr = {"long_name": "independent swarm (seed + restart)", "units": "1"}
    out["restart_psi_worst"] = (
        "restart",
        [float(r.fun) for r in results],
        {"units": "deg", "long_name": "best psi of each swarm"},
    )
    out["restart_n_iterations"] = (
        "restart",
        [int(r.nit) for r in results],
        {"units": "1", "long_name": "iterations at stop of each swarm"},
    )
    out["restart_n_evaluations"] = (
        "restart",
        [int(r.nfev) for r in results],
        {"units": "1", "long_name": "evaluations of each swarm"},
    )
    out = out.assign_coords(restart=("restart", np.arange(len(results)), rr))
    out["best_restart"] = ((), best_r, {"units": "1", "long_name": "swarm kept"})
    out["stop_reason"] = ((), str(res.stop_reason), {"units": "1", "long_name": "why it stopped"})
    attrs = provenance(
        scenario,
        study="worst case by particle swarm",
        seed=int(seed),
        noise=scenario.noise,
        sampler="pso",
        restarts=int(restarts),
        **space_attrs(space),
        **{f"pso_{k}": v for k, v in hist_attrs.items() if k not in ("seed",)},
    )
    out.attrs = {k: (v if isinstance(v, int | float | str) else str(v)) for k, v in attrs.items()}
    return out
