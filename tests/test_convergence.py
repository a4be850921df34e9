"""The RK4 step (docs/convergence.md): the shipped step of P1's scenario is converged
(psi changes by less than 0.01 deg against a step four times smaller), every study's step
error estimate is honest against a much finer run, and ``step_s = "auto"`` finds the
largest step that meets the tolerance (issue 19, items 2-3). Runs compared with each other
end at the same time (:func:`aocs_lib.sim.convergence.same_end`), so only the integration
and the sampling of psi differ."""

import warnings

import numpy as np
import pandas as pd
import pytest

import aocs_lib as aw
from aocs_lib.papers import p1
from aocs_lib.sim.convergence import (
    MAX_HALVINGS,
    StepErrorWarning,
    converged_step,
    design_step,
    resolve_step,
    same_end,
    step_error,
)
from aocs_lib.sim.scenario import AUTO_STEP, StepUnresolvedError, load_scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace

# nominal, 7 corners and 8 interior points of P1's space (eq. 20)
_SPACE = ParameterSpace.default()
MEMBERS = pd.concat(
    [_SPACE.nominal(), _SPACE.corners().sample(7, random_state=1), _SPACE.sample(8, seed=3)],
    ignore_index=True,
)
CHECKED = pd.concat([_SPACE.nominal(), _SPACE.corners().iloc[[0, 77, 127]]], ignore_index=True)


@pytest.mark.parametrize("variant", ["beyond_p1", None], ids=["beyond_p1", "p1_methods"])
def test_shipped_step_changes_psi_by_less_than_0p01_deg_against_step_over_4(variant):
    paper = same_end(load_scenario(p1.SCENARIO, variant=variant))
    coarse = simulate(paper, MEMBERS)
    fine = simulate(paper.replace(step_s=paper.step_s / 4), MEMBERS)
    assert not coarse.status.any() and not fine.status.any()
    assert np.max(np.abs(coarse.psi.values - fine.psi.values)) < 0.01


@pytest.mark.parametrize("variant", ["beyond_p1", None], ids=["beyond_p1", "p1_methods"])
def test_step_error_estimate_is_honest_against_a_step_16_times_smaller(variant):
    """The Richardson estimate at 10 s from 10, 5 and 2.5 s, against psi at 0.625 s:
    measured 0.97 to 2.1 times the actual error on these members."""
    scn = load_scenario(p1.SCENARIO, variant=variant).replace(step_s=10.0)
    est = step_error(scn, CHECKED)
    ref = simulate(same_end(scn).replace(step_s=0.625), CHECKED)["psi"].values
    actual = np.abs(est["psi_step"].values[:, 0] - ref)
    e = est["psi_step_error_deg"].values
    assert np.all(e >= 0.8 * actual) and np.all(e <= 5 * actual + 1e-9), (e, actual)
    assert est.attrs["step_error_max_deg"] == pytest.approx(e.max())
    assert est["psi_step_error_deg"].attrs["units"] == "deg"


def test_the_checked_run_at_h_is_the_study_run_itself(paper):
    """same_end keeps the steps and the grid: psi(h) of the check is the study's psi."""
    scn = paper.replace(duration_orbits=0.37)
    assert same_end(scn).n_steps == scn.n_steps
    est = step_error(scn, CHECKED)
    np.testing.assert_array_equal(est["psi_step"].values[:, 0], simulate(scn, CHECKED).psi.values)
    h2 = same_end(scn).replace(step_s=scn.step_s / 2)
    assert h2.n_steps == 2 * scn.n_steps and h2.duration_s == scn.duration_s


@pytest.mark.parametrize("variant", ["beyond_p1", None], ids=["beyond_p1", "p1_methods"])
def test_auto_step_of_p1_is_the_shipped_step(variant):
    """docs/convergence.md: the converged step of both runs of P1's scenario is the 10 s
    hold (estimated errors 3.6e-4 and 5.3e-4 deg), and the file ships it."""
    scn = load_scenario(p1.SCENARIO, variant=variant)
    h, record = converged_step(scn.replace(step_s=AUTO_STEP))
    assert h == scn.step_s == scn.disturbance_hold_s == 10.0
    assert record[0]["step_s"] == 10.0 and record[0]["error_deg"] < scn.psi_tolerance_deg


def test_auto_halves_until_the_tolerance_is_met_and_records_why(paper):
    scn = paper.replace(duration_orbits=0.5, step_s=AUTO_STEP, psi_tolerance_deg=1e-7)
    with pytest.raises(StepUnresolvedError, match="auto"):
        scn.n_steps  # noqa: B018
    h, record = converged_step(scn)
    assert h < scn.disturbance_hold_s and [r["step_s"] for r in record][-1] == h
    assert all(r["error_deg"] > 1e-7 for r in record[:-1]) and record[-1]["error_deg"] <= 1e-7
    resolved = resolve_step(scn)
    assert resolved.step_s == h and "auto" in resolved.step_origin
    assert "auto" in aw.corner_sweep(resolved).attrs["step_origin"]  # in every provenance
    ds = simulate(scn)  # simulate resolves an "auto" step itself
    assert ds.attrs["step_s"] == h and "auto" in ds.attrs["step_origin"]
    assert resolved.replace(step_s=10.0).step_origin == ""  # a new step: no stale record
    with pytest.raises(ValueError, match=f"2\\*\\*{MAX_HALVINGS}"):
        converged_step(scn.replace(psi_tolerance_deg=1e-14, duration_orbits=0.05))


def test_a_study_above_its_tolerance_warns_and_the_step_it_names_meets_it(paper):
    scn = paper.replace(duration_orbits=0.5, step_s=10.0, psi_tolerance_deg=1e-7)
    with pytest.warns(StepErrorWarning, match="step_s = .* would meet it") as w:
        c = aw.corner_sweep(scn)
    assert c.attrs["step_error_max_deg"] > 1e-7
    better = c.attrs["step_for_tolerance_s"]
    assert better < 10.0 and f"{better:g} s" in str(w[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StepErrorWarning)
        fine = aw.corner_sweep(scn.replace(step_s=better))
    assert fine.attrs["step_error_max_deg"] <= 1e-7


def test_every_study_stores_the_step_error_of_its_headline(paper):
    from aocs_lib.profiles import EnsembleSizes, WorstCaseSizes

    scn = paper.replace(duration_orbits=0.3)
    nom = aw.nominal(scn, timeseries_s=60.0)
    assert nom["psi_step_error_deg"].dims == ("case",)
    c = aw.corner_sweep(scn)
    assert np.isfinite(float(c["worst_psi_step_error_deg"]))
    assert int(c["checked_corner"][1]) == int(c["worst_corner"])
    sm, _ = aw.ensembles(scn, {"box": _SPACE}, progress=False,
                         sizes=EnsembleSizes(n=16, n_timeseries=0, sobol_n=0))
    assert sm["worst_psi_step_error_deg"].dims == ("case",)
    assert int(sm["checked_member"].sel(case="box")[0]) == int(sm["worst_member"].sel(case="box"))
    wc = aw.worst_case(scn, _SPACE.fix(drho=1.25), sizes=WorstCaseSizes({6: 4}, 2, 1),
                       method="pso_restarts", progress=False)
    np.testing.assert_allclose(float(wc["step_check_psi"][0, 0]), float(wc["psi_worst"]),
                               rtol=0, atol=1e-9)
    for ds in (nom, c, sm, wc):
        assert ds.attrs["psi_tolerance_deg"] == 0.01
        assert ds.attrs["step_error_max_deg"] < 0.01
        assert ds["psi_step_error_deg"].attrs["units"] == "deg"


def test_design_step_keeps_the_top_of_the_gain_box_stable(paper):
    from aocs_lib.sim.stability import step_too_coarse

    scn = load_scenario("cubesat3u", design=False).replace(
        step_s=AUTO_STEP, k_omega_bounds_N_m_s=[1e-5, 0.05], k_d_bounds_N_m=[1e-9, 1e-5]
    )
    h = design_step(scn)
    assert h < scn.disturbance_hold_s  # 0.05 N m s on 0.028 kg m^2 needs a short step
    J = scn.inertia * 0.97  # the box's lightest body (dJ = -3 %)
    assert not step_too_coarse(J[None], [0.05], [1e-5], h).any()
    assert step_too_coarse(J[None], [0.05], [1e-5], 2 * h).any()
    assert design_step(paper) == paper.step_s  # a numeric step is the design's
