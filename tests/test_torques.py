"""Torque models against closed-form cases (docs/conventions.md §2.2)."""

import numpy as np
import pytest

from aocs_lib.physics.control import allocate_dipole, saturate_dipole
from aocs_lib.physics.orbit import MU_EARTH
from aocs_lib.physics.rotations import R2, R3
from aocs_lib.physics.spacecraft import BoxGeometry
from aocs_lib.physics.torques import (
    aerodynamic_force_torque,
    aerodynamic_torque,
    gravity_gradient_torque,
    magnetic_torque,
)

J = np.diag([0.14, 0.125, 0.09])
RAD = 6378137.0 + 545.7635e3


def test_gravity_gradient_vanishes_on_principal_axes():
    for axis in np.eye(3):
        assert np.allclose(gravity_gradient_torque(RAD * axis, J), 0.0, atol=1e-20)


def test_gravity_gradient_pitch_stiffness_is_3_w2_dJ():
    theta = 1e-3
    r_b = R2(theta) @ [0, 0, RAD]
    w2 = MU_EARTH / RAD**3
    M = gravity_gradient_torque(r_b, J)
    np.testing.assert_allclose(M[1], 3 * w2 * (J[2, 2] - J[0, 0]) * theta, rtol=1e-6)
    assert abs(M[0]) < 1e-20 and abs(M[2]) < 1e-20


def _aero(com, theta):
    f = BoxGeometry((0.1, 0.2, 0.3), com).faces()
    v = R3(theta) @ [7600.0, 0, 0]
    return aerodynamic_force_torque(v, 4.3e-13, f.normals, f.areas_m2, f.centres_m, 0.1, 0.1)


@pytest.mark.parametrize("theta", [0.02, 0.1, 0.3])
def test_aerodynamic_torque_is_weathervane_stable_with_com_ahead(theta):
    # CoM ahead of the centre of pressure: a yaw of +theta gets a torque back (-x3)
    _, M_ahead = _aero((0.03, 0, 0), theta)
    _, M_behind = _aero((-0.03, 0, 0), theta)
    assert M_ahead[2] < 0 < M_behind[2]
    _, M_back = _aero((0.03, 0, 0), -theta)
    np.testing.assert_allclose(M_back[2], -M_ahead[2], rtol=1e-12)


def test_aerodynamic_force_is_drag_of_the_front_face():
    F, M = _aero((0.0, 0.0, 0.0), 0.0)
    eps, vr = 0.1, 0.1
    # flat plate normal to the flow: |F| = rho V^2 A (1 - eps + 2 eps + (1 - eps) v/V)
    expected = 4.3e-13 * 7600.0**2 * 0.2 * 0.3 * (1 - eps + 2 * eps + (1 - eps) * vr)
    np.testing.assert_allclose(F, [-expected, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(M, 0, atol=1e-22)


def test_aerodynamic_torque_of_p1_com_offset_order_of_magnitude():
    f = BoxGeometry((0.1, 0.2, 0.3), (0.0, 0.01, 0.0)).faces()  # P1 table 1's 6U
    M = aerodynamic_torque([7600.0, 0, 0], 4.3e-13, f.normals, f.areas_m2, f.centres_m, 0.1, 0.1)
    # 0.01 m lever on the 0.06 m^2 front face: ~1.6e-8 N m about x3
    assert 1e-8 < abs(M[2]) < 3e-8


def test_magnetorquer_torque_is_perpendicular_to_B_and_loses_the_parallel_part():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(50, 3)) * 3e-5
    Mw = rng.normal(size=(50, 3)) * 1e-7
    m = allocate_dipole(Mw, B, m_max=np.inf)
    M = magnetic_torque(m, B)
    Bh = B / np.linalg.norm(B, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ni,ni->n", M, B), 0, atol=1e-20)
    np.testing.assert_allclose(M, Mw - Bh * np.einsum("ni,ni->n", Bh, Mw)[:, None], atol=1e-18)


def test_saturation_keeps_direction_or_clips():
    m = np.array([3.0, -1.5, 0.5])
    s = saturate_dipole(m, 1.0, "scale")
    np.testing.assert_allclose(s, m / 3.0)
    np.testing.assert_allclose(saturate_dipole(m, 1.0, "clip"), [1.0, -1.0, 0.5])
    np.testing.assert_allclose(saturate_dipole(m / 10, 1.0, "scale"), m / 10)


def test_noise_realisation_is_seeded_per_realisation_and_bounded():
    from aocs_lib.physics.torques import noise_realisation

    m1, u1 = noise_realisation(7, 3, 500, 0.1, 2e-5)
    m2, u2 = noise_realisation(7, 3, 500, 0.1, 2e-5)
    m3, u3 = noise_realisation(7, 4, 500, 0.1, 2e-5)
    np.testing.assert_array_equal(u1, u2)
    np.testing.assert_array_equal(m1, m2)
    assert not np.array_equal(u1, u3)
    assert np.abs(u1).max() <= 0.1 and np.abs(m1).max() <= 2e-5
    # uniform on (-f, f): mean ~0 and variance f^2/3 within 4 sigma of the estimate
    assert abs(u1.mean()) < 4 * 0.1 / np.sqrt(3 * u1.size)
    np.testing.assert_allclose(u1.var(), 0.1**2 / 3, rtol=0.1)


# --------------------------------------------------------------------------- kernel twins
def test_gravity_gradient_twin_matches_numpy():
    from aocs_lib.physics.torques import (
        gravity_gradient_coefficient_jit,
        gravity_gradient_torque_jit,
    )

    rng = np.random.default_rng(8)
    Jt = J + 0.01 * np.array([[0, 1, -2], [1, 0, 0.5], [-2, 0.5, 0]])
    for r in rng.normal(size=(20, 3)) * RAD / np.sqrt(3):
        for mu in (MU_EARTH, 1.1 * MU_EARTH):
            c = gravity_gradient_coefficient_jit(float(r @ r), mu)
            got = gravity_gradient_torque_jit(c, tuple(r), tuple(Jt.ravel()))
            np.testing.assert_allclose(got, gravity_gradient_torque(r, Jt, mu), rtol=1e-12,
                                       atol=1e-25)


def test_aerodynamic_face_twin_summed_over_faces_matches_numpy():
    from aocs_lib.physics.torques import aerodynamic_face_force_torque_jit, relative_flow_jit

    f = BoxGeometry((0.1, 0.2, 0.3), (0.01, -0.02, 0.005)).faces()
    rng = np.random.default_rng(9)
    for v in rng.normal(size=(20, 3)) * 7600.0:
        F_ref, M_ref = aerodynamic_force_torque(v, 4.3e-13, f.normals, f.areas_m2, f.centres_m,
                                                0.1, 0.1)
        e, V2 = relative_flow_jit(tuple(v))
        F, M = np.zeros(3), np.zeros(3)
        for n, a, c in zip(f.normals, f.areas_m2, f.centres_m, strict=True):
            Ff, Mf = aerodynamic_face_force_torque_jit(e, V2, 4.3e-13, tuple(n), a, tuple(c),
                                                       0.1, 0.1)
            F += Ff
            M += Mf
        np.testing.assert_allclose(F, F_ref, rtol=1e-12, atol=1e-24)
        np.testing.assert_allclose(M, M_ref, rtol=1e-12, atol=1e-24)


def test_magnetic_and_random_torque_twins():
    from aocs_lib.physics.torques import magnetic_torque_jit, random_torque_jit

    rng = np.random.default_rng(10)
    m, B, u, Mg = rng.normal(size=(4, 3))
    np.testing.assert_array_equal(magnetic_torque_jit(tuple(m), tuple(B)), magnetic_torque(m, B))
    np.testing.assert_allclose(random_torque_jit(tuple(u), tuple(Mg), 1.0),
                               u * np.linalg.norm(Mg), rtol=1e-15)
    np.testing.assert_array_equal(random_torque_jit(tuple(u), tuple(Mg), 0.0), 0.0)
