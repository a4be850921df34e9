"""Worst case by particle swarm (P1 §6, tables 5-6)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods import pso
from aocs_lib.methods import statistics as analysis
from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.studies.ensembles import _psi_or_nan
from aocs_lib.studies.tables import (
    _params_frame,
    _ref_attrs,
    _space_attrs,
    _table_vars,
    _worst_table,
    case_of,
    paper_reference,
)


def pso_worst_case(
    scenario: Scenario,
    space: ParameterSpace,
    n_particles: int,
    max_iter: int,
    seed: int,
    *,
    tol: float = 1e-4,
    patience: int = 10,
    radius: float = 0.05,
    schedule: pso.Schedule | None = None,
    restarts: int = 1,
    progress: bool = True,
) -> xr.Dataset:
    """Worst ψ over ``space`` by particle swarm (P1 §6, tables 5-6).

    The objective is ψ of the batched simulator: each iteration simulates the whole
    swarm in one :func:`~aocs_lib.simulate.simulate` call. A diverged particle gives
    NaN, which the swarm treats as the worst value for itself (never preferred) and
    counts in ``n_nonfinite``.

    Parameters
    ----------
    scenario : Scenario
    space : ParameterSpace
        Search box: its free parameters (P1: δρ fixed at 1.25 with 24 particles, or all
        seven with 35), 150 iterations.
    n_particles, max_iter, seed, tol, patience, radius, schedule
        Passed to :func:`aocs_lib.pso.maximize`.
    restarts : int
        Independent swarms with seeds ``seed, seed + 1, ...``; the best is kept (its
        history and table 5), every swarm's best ψ and evaluations are stored
        (``restart_*`` over ``restart``). A single swarm with P1's settings can stop
        early on a local maximum of the rugged ψ landscape; restarts are the cheap cure.

    Returns
    -------
    Dataset
        The swarm history (``position`` (iteration, particle, parameter), ``value``,
        ``best_value`` [deg], coefficients); ``psi_worst`` [deg], ``x_worst``
        (parameter), ``n_iterations``, ``n_evaluations`` (``n_particles * (nit + 1)``,
        initial swarm included; P1 counts ``n_particles * nit``), ``n_nonfinite``,
        ``stop_reason``; table 5 and table 6 (``table5_*``, ``table6_*``).
    """
    free = space.free_names
    bounds = [space.bounds_of(k) for k in free]

    def objective(x):
        return _psi_or_nan(simulate(scenario, _params_frame(space, x)))

    if isinstance(restarts, bool) or int(restarts) != restarts or restarts < 1:
        raise ValueError(f"restarts = {restarts} must be an integer >= 1")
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
    case = case_of(space)
    ref = paper_reference()
    best = simulate(scenario, _params_frame(space, res.x))
    tab6, _ = _worst_table(best, scenario, "table6", ref["table6"][case], "P1 table 6 (PSO)")
    ours5 = {
        "max_iter": int(max_iter),
        "n_particles": int(n_particles),
        "iterations_at_stop": int(res.nit),
        "evaluations": int(res.nfev),
    }
    p5 = {k: v for k, v in ref["table5"][case].items() if k in ours5}
    tab5 = _table_vars("table5", analysis.compare_with_paper(ours5, p5), "P1 table 5 (PSO runs)")
    tab5["table5_ours"].attrs["units"] = "1"
    for v in ("table5_paper", "table5_abs_diff"):
        tab5[v].attrs["units"] = "1"

    hist = res.history.copy()
    hist_attrs = dict(hist.attrs)
    hist.attrs = {}
    units = {
        "position": "per parameter (see parameter units)",
        "value": "deg",
        "best_value": "deg",
        "best_position": "per parameter (see parameter units)",
        "c_in": "1",
        "c_cog": "1",
        "c_soc": "1",
        "lower": "per parameter",
        "upper": "per parameter",
    }
    for k, u in units.items():
        hist[k].attrs["units"] = u
    hist["parameter"] = hist["parameter"].astype(object)
    for c, ln in (("iteration", "PSO iteration (0 = initial swarm)"), ("particle", "particle")):
        hist[c].attrs.update(units="1", long_name=ln)
    hist["parameter"].attrs.update(units="1", long_name="parameter name")
    out = xr.merge([hist, tab5, tab6], combine_attrs="override")
    out["psi_worst"] = ((), float(res.fun), {"units": "deg", "long_name": "worst psi found"})
    out["x_worst"] = (
        "parameter",
        np.asarray(res.x, dtype=float),
        {"units": "per parameter", "long_name": "parameters of the worst psi"},
    )
    out["n_iterations"] = ((), int(res.nit), {"units": "1", "long_name": "iterations at stop"})
    out["n_evaluations"] = (
        (),
        int(res.nfev),
        {"units": "1", "long_name": "objective evaluations (initial swarm included)"},
    )
    out["n_nonfinite"] = ((), int(res.n_nonfinite), {"units": "1", "long_name": "NaN values"})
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
    parameter_units = [space.units_of(k) for k in free]
    out["parameter_units"] = (
        "parameter",
        np.array(parameter_units, dtype=object),
        {"units": "1", "long_name": "unit of each parameter"},
    )
    attrs = provenance(
        scenario,
        study=f"PSO worst case (P1 §6, tables 5-6), {case}",
        case=case,
        seed=int(seed),
        noise=scenario.noise,
        sampler="pso",
        restarts=int(restarts),
        **_space_attrs(space),
        **{f"pso_{k}": v for k, v in hist_attrs.items() if k not in ("seed",)},
        **_ref_attrs(f"P1_table5_{case}", ref["table5"][case]),
        **_ref_attrs(f"P1_table6_{case}", ref["table6"][case]),
    )
    out.attrs = {k: (v if isinstance(v, int | float | str) else str(v)) for k, v in attrs.items()}
    return out


