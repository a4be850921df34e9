"""A member whose RK4 step is too coarse for its closed loop gets status 3 (issue 19, item
5): the stability region of RK4, the loop's eigenvalues, and the physics behind the
criterion -- a flagged member's psi is the integrator's, an accepted one's is not."""

import numpy as np
import pandas as pd
import pytest

from aocs_lib.methods.statistics import worst_member
from aocs_lib.physics.control import closed_loop_eigenvalues
from aocs_lib.sim.kernel import STATUS_COARSE
from aocs_lib.sim.simulate import simulate
from aocs_lib.sim.stability import (
    STABILITY_FRACTION,
    largest_stable_step,
    rk4_amplification,
    step_too_coarse,
)
from aocs_lib.studies.common import psi_or_nan


def test_rk4_amplification_is_the_taylor_polynomial_of_exp_and_bounds_the_axes():
    z = np.array([-1e-3, 1e-3j, -0.1 + 0.05j])
    np.testing.assert_allclose(rk4_amplification(z), np.exp(z), rtol=0, atol=1e-6)  # |z|^5/120
    # stability limits on the axes (Hairer & Wanner II, fig. IV.2.1): 2.785 and 2 sqrt 2
    assert abs(rk4_amplification(-2.7852935634)) == pytest.approx(1.0, abs=1e-9)
    assert abs(rk4_amplification(2j * np.sqrt(2.0))) == pytest.approx(1.0, abs=1e-12)
    assert abs(rk4_amplification(-2.7)) < 1 < abs(rk4_amplification(-2.9))


def test_closed_loop_eigenvalues_solve_each_axis_characteristic_equation():
    J = np.array([[0.14, 0.01, 0.0], [0.01, 0.125, -0.002], [0.0, -0.002, 0.09]])
    kw, kd = 3e-3, 2e-4
    lam = closed_loop_eigenvalues(J, kw, kd)
    moments = np.linalg.eigvalsh(J)
    for i, Ji in enumerate(moments):
        for s in lam[i]:
            assert abs(Ji * s * s + kw * s + 2 * kd) <= 1e-12 * (Ji * abs(s) ** 2 + 2 * kd)
    assert np.all(lam.real < 0)  # positive gains: a damped loop


def test_largest_stable_step_of_a_rate_loop_is_the_real_axis_limit():
    J = np.stack([np.diag([0.14, 0.125, 0.09])] * 2)
    kw = np.array([1e-2, 0.5])
    h = largest_stable_step(J, kw, np.zeros(2))
    np.testing.assert_allclose(h, STABILITY_FRACTION * 2.7852935634 * 0.09 / kw, rtol=1e-8)
    assert not step_too_coarse(J, kw, np.zeros(2), 0.999 * h[1]).any()
    assert step_too_coarse(J, kw, np.zeros(2), 1.001 * h[1]).tolist() == [False, True]
    assert not step_too_coarse(J, kw, np.zeros(2), 1e3, actuator="none").any()


def test_both_gains_x_1e4_is_status_3_not_a_result(p1_methods):
    """The issue-19 case: P1's scenario, both gains x 1e4 (k_omega h / J ~ 45 at 2 s): it
    used to come back with status 0 and psi 48 deg (86.7 deg at 1 s, 88.3 at 0.5 s)."""
    scn = p1_methods.replace(duration_orbits=1.2, step_s=2.0)  # the step of the report
    m = pd.DataFrame({"k_omega": [scn.k_omega_N_m_s, 1e4 * scn.k_omega_N_m_s],
                      "k_d": [scn.k_d_N_m, 1e4 * scn.k_d_N_m]})
    ds = simulate(scn, m)
    assert ds["status"].values.tolist() == [0, STATUS_COARSE]
    assert np.isnan(psi_or_nan(ds)[1]) and np.isfinite(ds["psi"].values[1])  # kept, not used
    h = simulate(scn, m, angle_histogram_deg=0.5)["angle_histogram"].values
    assert h[0].sum() == scn.psi_samples and h[1].sum() == 0  # no sample is trusted
    w = worst_member(ds, scn.inertia)
    assert int(w["n_coarse"]) == 1 and int(w["n_diverged"]) == 0 and int(w["worst_member"]) == 0
    # at a step inside the stability region the same member is a result again
    fine = simulate(scn.replace(duration_orbits=0.02, settle_orbits=0.0, step_s=0.05), m.iloc[[1]])
    assert int(fine["status"][0]) == 0


def test_flagged_members_psi_depends_on_the_step_and_accepted_ones_do_not(paper):
    """The criterion has physical meaning: with k_omega set so that |lambda| h = 1, 2, 3, 4
    at h = 2 s (J_min = 0.09 kg m^2), the accepted members (1, 2) give the same psi at 2 s
    and at 0.5 s within 0.01 deg; the flagged ones (3, 4: beyond 0.8 x 2.785) do not."""
    h = 2.0
    n = 573  # 0.2 orbit, the same end at both steps
    scn = paper.replace(duration_orbits=n * h / paper.orbital_period_s, step_s=h)
    zh = np.array([1.0, 2.0, 3.0, 4.0])
    m = pd.DataFrame({"k_omega": zh * 0.09 / h, "k_d": [paper.k_d_N_m] * 4})
    coarse = simulate(scn, m)
    fine = simulate(scn.replace(step_s=h / 4), m)
    assert coarse["status"].values.tolist() == [0, 0, STATUS_COARSE, STATUS_COARSE]
    assert (fine["status"].values == 0).all()
    d = np.abs(coarse["psi"].values - fine["psi"].values)
    assert np.all(d[:2] < 0.01) and np.all(d[2:] > 0.1), d
