"""Attitude models, reachability of P2's phi = 0 form, TRIAD / q-method.

Authorities: solve_ivp (DOP853, rtol 1e-11) of quaternion kinematics + Euler's
equations; the closed-form rigid rotation; known rotations for TRIAD.
"""

import numpy as np
import pytest

from aocs_lib.physics.rotations import R3, dcm_232, orthonormality_error
from aocs_lib.telemetry.attitude import (
    angle_between_dcms,
    quest,
    rotation_about,
    sun_line_rotation,
    triad,
)
from aocs_lib.telemetry.models import (
    constant_omega_sun,
    euler_attitude,
    euler_motion,
    euler_sun,
    inertia_from_ratios,
    p2_reachable,
    reference_euler_motion,
)

RNG = np.random.default_rng(7)
A0 = dcm_232(0.3, 1.0, 0.5)
W0 = np.radians([0.2, 2.0, -0.15])
T = np.sort(RNG.uniform(0, 6400, 80))
S_I = np.tile(np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]), (80, 1))


def test_constant_omega_closed_form_equals_integrated_spherical_body():
    A, w = reference_euler_motion(W0, [1, 1, 1], A0, T)
    S = constant_omega_sun(W0[None], A0[None], S_I, T)[0]
    np.testing.assert_allclose(S, np.einsum("nij,nj->ni", A, S_I), atol=1e-9)
    np.testing.assert_allclose(w, np.tile(W0, (80, 1)), atol=1e-14)


def test_euler_model_matches_reference_within_0p01_deg_at_10_s_step():
    inertia = inertia_from_ratios(0.3, 1.03)
    A, w = reference_euler_motion(W0, inertia, A0, T)
    S = euler_sun(W0[None], inertia[None], A0[None], S_I, T, step_s=10.0)[0]
    assert np.degrees(np.abs(S - np.einsum("nij,nj->ni", A, S_I)).max()) < 0.01
    Ae, we = euler_attitude(W0[None], inertia[None], A0[None], T)
    assert np.degrees(np.abs(we[0] - w).max()) < 1e-4  # deg/s
    assert orthonormality_error(Ae[0]).max() < 1e-12
    # torque-free invariants: |H| and energy constant
    H = np.linalg.norm(inertia * we[0], axis=1)
    E = np.sum(inertia * we[0] ** 2, axis=1)
    assert np.ptp(H) / H[0] < 1e-6 and np.ptp(E) / E[0] < 1e-6


def test_numba_kernel_equals_numpy_reference():
    P = 6
    w0 = np.radians(RNG.normal([0, 2, 0], [0.3, 0.05, 0.3], (P, 3)))
    inertia = inertia_from_ratios(RNG.uniform(0.1, 0.6, P), RNG.uniform(0.9, 1.1, P))
    a = euler_motion(w0, inertia, T, use_numba=True)
    b = euler_motion(w0, inertia, T, use_numba=False)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


def test_p2_reachability_matches_brute_force_grid():
    psi, alpha = np.meshgrid(
        np.radians(np.arange(0, 360, 1.0)), np.radians(np.arange(0, 90.01, 0.5))
    )
    s_o2 = np.array([0.2, 0.9, -0.3])
    s_o2 /= np.linalg.norm(s_o2)
    reach = np.einsum("...ij,j->...i", dcm_232(psi, alpha, 0.0), s_o2).reshape(-1, 3)
    for _ in range(40):
        sb = RNG.normal(size=3)
        sb /= np.linalg.norm(sb)
        ok, sols = p2_reachable(s_o2, sb)
        nearest = np.degrees(np.arccos(np.clip(reach @ sb, -1, 1)).min())
        if ok:
            assert nearest < 1.0
            psi_s, alpha_s = next((p, a) for p, a in sols if 0 <= a <= np.pi / 2)
            np.testing.assert_allclose(dcm_232(psi_s, alpha_s, 0.0) @ s_o2, sb, atol=1e-9)
        else:
            assert nearest > 0.2


def test_triad_and_quest_recover_a_known_rotation():
    A = dcm_232(1.1, 0.4, -2.0)
    r = RNG.normal(size=(6, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    b = r @ A.T
    np.testing.assert_allclose(triad(b[0], b[1], r[0], r[1]), A, atol=1e-12)
    np.testing.assert_allclose(quest(b, r), A, atol=1e-10)
    # TRIAD matches the first vector exactly even with a noisy second one
    At = triad(b[0], b[1] + 0.05, r[0], r[1])
    np.testing.assert_allclose(At @ r[0], b[0], atol=1e-12)
    assert np.degrees(angle_between_dcms(At, A)) < 5


@pytest.mark.parametrize("chi", [-2.5, 0.3, 1.9])
def test_sun_line_rotation_recovers_the_hidden_angle(chi):
    s = np.array([0.0, 0.6, 0.8])
    R = rotation_about(s, chi)
    A_true = np.stack([dcm_232(0.1 * k, 0.7, 0.2 * k) for k in range(20)])
    A_fit = A_true @ R.T  # a Sun-only fit: same Sun in body axes, wrong rotation about s
    np.testing.assert_allclose(A_fit @ s, A_true @ s, atol=1e-12)
    B = RNG.normal(size=(20, 3))
    b = np.einsum("nij,nj->ni", A_true, B)
    est, rms = sun_line_rotation(A_fit, b, B, s)
    assert abs(np.angle(np.exp(1j * (est - chi)))) < 1e-9 and rms < 1e-6
    assert R3(0.0).shape == (3, 3)
