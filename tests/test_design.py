"""Tests of aocs_lib.studies.design and the physics it minimises: P1 eq. (16) objective
(aocs_lib.physics.reference, aocs_lib.sim.reference_torque), Floquet multipliers (eq. 17,
aocs_lib.sim.floquet), the design file and its key, designs for a scenario of one's own.

Authorities: an independent per-time-step loop over aocs_lib.physics.torques and
aocs_lib.physics.control.reference_frame (eq. 16); the analytic closed loop
``J_i theta'' + k_w theta' + 2 k_d theta = 0`` (ideal actuator); the committed design file,
whose numbers are compared to the tolerances of tests/conftest.py (it was made on another
CPU: NumPy and OpenBLAS round differently there) at the step it was made at (its
``scenario`` attribute), and whose swarms' positions stay exact where their decisions are
robust.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from conftest import KERNEL_RTOL, LINALG_RTOL, assert_close_to_stored, decision_margin

from aocs_lib.io import data_path, open_netcdf, write_netcdf
from aocs_lib.physics.control import reference_frame, tracking_error_vector
from aocs_lib.physics.reference import reference_frame_231
from aocs_lib.physics.rotations import dcm_231
from aocs_lib.physics.torques import aerodynamic_torque, gravity_gradient_torque
from aocs_lib.sim.floquet import floquet_multipliers, linearisation_scenario
from aocs_lib.sim.reference_torque import reference_objective
from aocs_lib.sim.scenario import DesignMissingError, apply_design, load_scenario
from aocs_lib.sim.simulate import build_track, simulate
from aocs_lib.studies import design as d


@pytest.fixture(scope="module")
def scn():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario("drobysheva2025", reference="zero")


@pytest.fixture(scope="module")
def design_ds():
    with open_netcdf(data_path("designs", "drobysheva2025.nc")) as ds:
        return ds.load()


def _made_at(ds) -> dict:
    """The step the design file's numbers were made at (kernel runs depend on it)."""
    return {"step_s": json.loads(ds.attrs["scenario"])["step_s"]}


def _phi_loop(scn, coeffs_deg):
    """eq. (16) by a plain loop over the simulator's track (one orbit), torque by torque."""
    s1 = scn.replace(reference="given", reference_coeffs_deg=tuple(coeffs_deg), duration_orbits=1.0,
                     settle_orbits=0.0)
    tr = build_track(s1)
    J = s1.inertia
    worst = 0.0
    for k in range(tr.t.size):
        A = tr.A_RI[k]
        w, wd = tr.w_R[k], tr.w_R_dot[k]
        M = np.cross(w, J @ w) + J @ wd
        M = M - gravity_gradient_torque(A @ tr.r[k], J)
        M = M - aerodynamic_torque(
            A @ tr.v_rel[k],
            tr.rho[k],
            tr.faces_n,
            tr.faces_area,
            tr.faces_rc,
            s1.specular_fraction,
            s1.reemission_speed_ratio,
        )
        B = A @ tr.B_design[k]
        worst = max(worst, abs(B @ M) / np.linalg.norm(B))
    return worst, tr.t.size


def test_reference_frame_closed_form_matches_control_module(scn):
    rng = np.random.default_rng(3)
    c = rng.uniform(-5, 5, (2, 12))
    u = np.linspace(0, 2 * np.pi, 50)
    n = scn.orbital_rate
    w_O = np.tile([0.0, n, 1e-7], (50, 1))
    w_O_dot = np.tile([0.0, 0.0, 1e-10], (50, 1))
    C, w, wd = reference_frame_231(np.radians(c).reshape(-1, 3, 4), u, n, w_O, w_O_dot)
    for p in range(2):
        C2, w2, wd2 = reference_frame(np.radians(c[p]).reshape(3, 4), u, n, w_O, w_O_dot)
        np.testing.assert_allclose(C[p], C2, atol=1e-14)
        np.testing.assert_allclose(w[p], w2, rtol=0, atol=1e-15)
        np.testing.assert_allclose(wd[p], wd2, rtol=0, atol=1e-18)


@pytest.mark.parametrize("which", ["zero", "random"])
def test_phi_vectorised_equals_plain_loop_over_time(scn, which):
    c = np.zeros(12) if which == "zero" else np.random.default_rng(7).uniform(-5, 5, 12)
    phi_loop, K = _phi_loop(scn, c)
    phi_vec = reference_objective(c[None], scn, n_grid=K, n_orbits=1.0)
    assert phi_vec.shape == (1,)
    np.testing.assert_allclose(phi_vec[0], phi_loop, rtol=1e-9)


def test_phi_time_grid_is_converged(scn):
    c = np.random.default_rng(1).uniform(-5, 5, (3, 12))
    coarse = reference_objective(c, scn, n_grid=720)
    fine = reference_objective(c, scn, n_grid=2880)
    np.testing.assert_allclose(coarse, fine, rtol=1e-3)


def test_small_angle_tracking_error_is_twice_the_rotation_vector():
    # D = R1(g) R3(b) R2(a) ~ E - [theta]x with theta = (g, a, b): S_d ~ 2 theta
    a, b, g = 1e-4, -2e-4, 3e-4
    np.testing.assert_allclose(
        tracking_error_vector(dcm_231(a, b, g)), 2 * np.array([g, a, b]), rtol=1e-3
    )


def _analytic_multipliers(scn, k_omega, k_d):
    """exp(lambda T) of J_i theta'' + k_w theta' + 2 k_d theta = 0, per principal axis."""
    T = linearisation_scenario(scn).duration_s
    lam = [np.exp(r * T) for J in np.diag(scn.inertia) for r in np.roots([J, k_omega, 2 * k_d])]
    return np.sort_complex(np.array(lam))


@pytest.mark.parametrize("k_omega,k_d", [(5e-5, 1e-8), (2e-5, 5e-9)])
def test_ideal_actuator_multipliers_match_analytic_closed_loop(scn, k_omega, k_d):
    ideal = scn.replace(actuator="ideal")
    fm = floquet_multipliers(ideal, k_omega, k_d)
    lam = np.sort_complex(fm["multiplier_real"].values + 1j * fm["multiplier_imag"].values)
    np.testing.assert_allclose(lam, _analytic_multipliers(scn, k_omega, k_d), atol=2e-5)


def test_designed_pair_stable_and_insensitive_to_delta(design_ds):
    scn = load_scenario("drobysheva2025", design=design_ds, **_made_at(design_ds))
    kw, kd = float(design_ds["k_omega_floquet"]), float(design_ds["k_d_floquet"])
    mods = [
        floquet_multipliers(scn, kw, kd, delta=delta)["multiplier_abs"].values
        for delta in (1e-5, 1e-4, 1e-3)
    ]
    assert np.all(mods[1] < 1.0)
    np.testing.assert_allclose(mods[0], mods[1], atol=2e-4)  # a decade below the default
    np.testing.assert_allclose(mods[2], mods[1], atol=2e-3)  # a decade above
    assert_close_to_stored("max_abs_multiplier", mods[1].max(),
                           float(design_ds["max_abs_multiplier"]), KERNEL_RTOL)


def test_gain_objective_penalises_diverging_and_unstable_pairs_without_raising(scn):
    lin = linearisation_scenario(scn.replace(actuator="ideal"))
    # k_omega = 10 N m s: explicit RK4 with h = 2 s blows up (|omega| > 1 rad/s)
    x = np.log10([[10.0, 1e-6], [5e-5, 1e-8]])
    val = d.gains_objective(x, lin)
    assert val[0] == d.DIVERGED_PENALTY
    assert 0.0 < val[1] < 1.0
    # magnetic loop at the top corner of P1's box: unstable, penalised as >= 2
    mag = d.gains_objective(np.log10([[1e-2, 5e-5]]), linearisation_scenario(scn))
    assert np.isfinite(mag[0]) and mag[0] >= 2.0


def test_gain_search_runs_on_a_tiny_swarm(scn):
    ds = d.gains(scn, n_particles=3, max_iter=2, seed=0)
    lo, hi = scn.gain_bounds["k_omega"]
    assert (lo, hi) == (5e-5, 1e-2)  # P1's box, as its scenario file states
    assert lo <= float(ds["k_omega_floquet"]) <= hi
    assert ds["multiplier_abs"].sizes["multiplier"] == 6
    assert "gain_iteration" in ds.dims and "git_revision" in ds.attrs


def test_gain_search_names_the_gain_sets_it_knows(scn):
    expected = r"gain_set = 'fastest'; expected one of \('floquet', 'tuned'\)"
    with pytest.raises(ValueError, match=expected):
        d.gains(scn, gain_set="fastest")


def test_committed_design_file_has_what_load_scenario_reads(design_ds):
    for v, unit in (("reference_coeffs", "deg"), ("k_omega", "N m s"), ("k_d", "N m")):
        assert v in design_ds and design_ds[v].attrs["units"] == unit
    assert design_ds["reference_coeffs"].size == 12
    scn = load_scenario("drobysheva2025")  # load_scenario itself reads the committed file
    np.testing.assert_array_equal(scn.reference_coeffs_deg, design_ds["reference_coeffs"].values)
    assert scn.k_omega_N_m_s == float(design_ds["k_omega"])
    assert scn.k_d_N_m == float(design_ds["k_d"])
    assert np.all(np.abs(design_ds["reference_coeffs"].values) <= scn.reference_bound_deg)
    for v in design_ds.data_vars:
        assert "units" in design_ds[v].attrs, v
    assert design_ds.attrs["design_key"] == scn.design_key()


def test_designed_phi_below_zero_reference_phi(design_ds, scn):
    n_orbits = float(design_ds.attrs["ref_n_orbits"])
    n_grid = int(design_ds.attrs["ref_n_grid"])
    c = design_ds["reference_coeffs"].values
    made = scn.replace(**_made_at(design_ds))  # the grid is the track's, at the design's step
    phi = reference_objective(np.vstack([c, np.zeros(12)]), made, n_grid, n_orbits)
    assert_close_to_stored("phi", phi[0], float(design_ds["phi"]), LINALG_RTOL)
    assert_close_to_stored("phi_zero", phi[1], float(design_ds["phi_zero"]), LINALG_RTOL)
    assert phi[0] < 0.5 * phi[1]


def test_tuned_pair_is_admissible(design_ds):
    assert np.all(design_ds["tuned_multiplier_abs"].values < 1.0)
    assert np.all(design_ds["multiplier_abs"].values < 1.0)


@pytest.fixture(scope="module")
def paper_design(design_ds):
    """The shipped design made again: same scenario, step, profile and seed."""
    scn = load_scenario("drobysheva2025", design=False, **_made_at(design_ds))
    return d.design(scn, profile="paper", seed=int(design_ds.attrs["seed"]))


@pytest.mark.slow
def test_paper_scale_reference_design_is_reproducible(design_ds, paper_design):
    # every decision of the shipped reference swarm compared values further apart than
    # the tolerance: on any CPU it takes the same path, to the same coefficients (to the
    # rounding of the swarm's arithmetic; another path would move them by far more)
    assert decision_margin(design_ds["ref_value"].values) > LINALG_RTOL
    assert_close_to_stored("reference_coeffs", paper_design["reference_coeffs"].values,
                           design_ds["reference_coeffs"].values, LINALG_RTOL)
    for v in ("phi", "phi_zero", "ref_value"):
        assert_close_to_stored(v, paper_design[v].values, design_ds[v].values, LINALG_RTOL)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="the shipped design's gains predate issue 14's gain objective (a pair whose "
    "members lose tracking scores DIVERGED_PENALTY, 1000, not 101): the swarm leaves the "
    "shipped path at its first iteration and finds k_omega 1.5e-4, k_d 1.3e-3 relative "
    "away, until the file is made anew (python -m aocs_lib design drobysheva2025)",
)
def test_paper_scale_gains_are_reproducible(design_ds, paper_design):
    for h in ("gain_value", "tuned_value"):  # robust paths: the gains would be exact
        assert decision_margin(design_ds[h].values) > KERNEL_RTOL, h
    for k in ("k_omega", "k_d", "k_omega_floquet", "k_d_floquet"):
        assert float(paper_design[k]) == float(design_ds[k]), k


# ------------------------------------------------------------------ designs and scenarios
def test_a_scenario_without_its_design_says_which_command_makes_it():
    scn = load_scenario("cubesat3u")
    assert scn.reference == "design"
    with pytest.raises(DesignMissingError, match=r"python -m aocs_lib design cubesat3u"):
        simulate(scn)


def test_design_is_keyed_by_the_scenario_and_refused_elsewhere(tmp_path):
    scn = load_scenario("cubesat3u").replace(duration_orbits=0.2)
    ds = d.design(scn, profile="quick", seed=0)
    assert ds.attrs["design_key"] == scn.design_key()
    designed = apply_design(scn, ds)
    assert designed.reference == "given" and designed.k_d_N_m == float(ds["k_d"])
    assert np.isfinite(simulate(designed)["psi"].values).all()
    # run length, truth field, noise do not change a design; inertia does
    assert apply_design(scn.replace(duration_orbits=1.0, truth_field="dipole"), ds).k_omega_N_m_s \
        == designed.k_omega_N_m_s
    other = scn.replace(inertia_kg_m2=(0.05, 0.07, 0.028))
    with pytest.raises(ValueError, match=r"another scenario.*inertia_kg_m2"):
        apply_design(other, ds)
    # written and found again by load_scenario(design=...)
    path = write_netcdf(ds, tmp_path / "design.nc")
    again = load_scenario("cubesat3u", design=path, duration_orbits=0.2)
    assert again.reference_coeffs_deg == designed.reference_coeffs_deg


def test_gain_box_scales_with_the_spacecraft():
    p1_box = load_scenario("drobysheva2025").gain_bounds
    assert p1_box == {"k_omega": (5e-5, 1e-2), "k_d": (1e-8, 5e-5)}  # stated in its file
    scn = load_scenario("drobysheva2025").replace(k_omega_bounds_N_m_s=(), k_d_bounds_N_m=())
    scaled = scn.gain_bounds
    # for P1's 6U the scaled box is within a factor 2 of P1's own
    for k in ("k_omega", "k_d"):
        for got, want in zip(scaled[k], p1_box[k], strict=True):
            assert 0.5 < got / want < 2.0, (k, got, want)
    # a spacecraft of half the inertia gets half the gains
    half = scn.replace(inertia_kg_m2=tuple(0.5 * x for x in (0.14, 0.125, 0.09))).gain_bounds
    np.testing.assert_allclose(half["k_omega"], np.multiply(scaled["k_omega"], 0.5))
    with pytest.raises(ValueError, match="k_d_bounds_N_m"):
        scn.replace(k_d_bounds_N_m=(1e-5, 1e-8))
