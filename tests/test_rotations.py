"""Rotation conventions of docs/conventions.md §1, against P1 eq. (3) and by property tests."""

import numpy as np
from conftest import assert_same_discrete
from hypothesis import given, settings
from hypothesis import strategies as st

from aocs_lib.physics.rotations import (
    R1,
    R2,
    R3,
    angles_231,
    angles_232,
    dcm_231,
    dcm_232,
    dcm_from_quat,
    orthonormality_error,
    quat_from_dcm,
    quat_multiply,
    quat_normalize,
    skew,
)

angle = st.floats(-np.pi, np.pi, allow_nan=False)
half = st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, allow_nan=False)
quat = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def test_dcm_231_elements_are_p1_eq3():
    a, b, g = 0.3, -0.2, 0.7
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    p1 = np.array(
        [
            [ca * cb, sb, -sa * cb],
            [-ca * sb * cg + sa * sg, cb * cg, sa * sb * cg + ca * sg],
            [ca * sb * sg + sa * cg, -cb * sg, -sa * sb * sg + ca * cg],
        ]
    )
    np.testing.assert_allclose(dcm_231(a, b, g), p1, atol=1e-15)
    np.testing.assert_allclose(dcm_231(a, b, g), R1(g) @ R3(b) @ R2(a), atol=1e-15)


def test_elementary_rotations_are_passive():
    # a frame rotated by +90 deg about 3 sees the old x axis at -y
    np.testing.assert_allclose(R3(np.pi / 2) @ [1, 0, 0], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(R1(np.pi / 2) @ [0, 1, 0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(R2(np.pi / 2) @ [0, 0, 1], [-1, 0, 0], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(angle, half, angle)
def test_231_round_trip_and_orthonormal(a, b, g):
    D = dcm_231(a, b, g)
    assert orthonormality_error(D) < 1e-14
    assert abs(np.linalg.det(D) - 1) < 1e-14
    np.testing.assert_allclose(angles_231(D), (a, b, g), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(angle, st.floats(1e-3, np.pi - 1e-3), angle)
def test_232_round_trip(psi, alpha, phi):
    A = dcm_232(psi, alpha, phi)
    assert orthonormality_error(A) < 1e-14
    np.testing.assert_allclose(
        np.exp(1j * np.array(angles_232(A))), np.exp(1j * np.array([psi, alpha, phi])), atol=1e-9
    )


def test_vectorised_over_leading_axes():
    rng = np.random.default_rng(0)
    a, b, g = rng.uniform(-1, 1, (3, 4, 5))
    D = dcm_231(a, b, g)
    assert D.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(D[2, 3], dcm_231(a[2, 3], b[2, 3], g[2, 3]))


@settings(max_examples=200, deadline=None)
@given(quat)
def test_quaternion_dcm_round_trip(q):
    q = quat_normalize(q)
    A = dcm_from_quat(q)
    assert orthonormality_error(A) < 1e-13
    back = quat_from_dcm(A)
    # q and -q are the same rotation
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-12


@settings(max_examples=100, deadline=None)
@given(quat, quat)
def test_quaternion_composition(p, q):
    p, q = quat_normalize(p), quat_normalize(q)
    np.testing.assert_allclose(
        dcm_from_quat(quat_multiply(p, q)), dcm_from_quat(q) @ dcm_from_quat(p), atol=1e-12
    )


@settings(max_examples=100, deadline=None)
@given(angle)
def test_quaternion_of_axis_rotation_is_elementary(t):
    c, s = np.cos(t / 2), np.sin(t / 2)
    np.testing.assert_allclose(dcm_from_quat([c, s, 0, 0]), R1(t), atol=1e-14)
    np.testing.assert_allclose(dcm_from_quat([c, 0, s, 0]), R2(t), atol=1e-14)
    np.testing.assert_allclose(dcm_from_quat([c, 0, 0, s]), R3(t), atol=1e-14)


def test_skew_is_cross_product():
    rng = np.random.default_rng(1)
    v, w = rng.normal(size=(2, 7, 3))
    np.testing.assert_allclose(skew(v) @ w[..., None], np.cross(v, w)[..., None], atol=1e-14)


def test_p2_printed_matrix_is_not_orthonormal_but_ours_is():
    """P2 eq. (1.1) prints A(q) with symmetric off-diagonals: not a rotation."""
    q = quat_normalize([0.9, 0.2, -0.3, 0.25])
    q0, q1, q2, q3 = q
    typo = dcm_from_quat(q).copy()
    typo[0, 1] = typo[1, 0] = 2 * (q1 * q2 + q0 * q3)
    assert orthonormality_error(typo) > 1e-2
    assert orthonormality_error(dcm_from_quat(q)) < 1e-14


def test_unit_normalises_along_the_last_axis():
    from aocs_lib.physics.rotations import unit

    v = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, -2.0]])
    np.testing.assert_allclose(unit(v), [[0.6, 0.8, 0.0], [0.0, 0.0, -1.0]])


# --------------------------------------------------------------------------- kernel twins
def test_jit_twins_are_the_numpy_rotations():
    """The kernel's scalar twins compute the NumPy formulas: the DCM element for element,
    the angles to the last bit of libm's asin/atan2 (numpy has its own)."""
    from aocs_lib.physics.rotations import angles_231_jit, dcm_from_quat_jit

    rng = np.random.default_rng(5)
    for q in quat_normalize(rng.normal(size=(50, 4))):
        A = dcm_from_quat(q)
        np.testing.assert_array_equal(np.array(dcm_from_quat_jit(tuple(q))), A.ravel())
        np.testing.assert_allclose(
            angles_231_jit(tuple(A.ravel())), angles_231(A), rtol=0, atol=1e-15
        )


def test_quaternion_rate_twin_is_half_q_times_omega():
    """q' = 1/2 q (x) (0, w) (docs/conventions.md §1), against the Hamilton product."""
    from aocs_lib.physics.rotations import quat_rate_jit

    rng = np.random.default_rng(6)
    qs, ws = quat_normalize(rng.normal(size=(50, 4))), rng.normal(size=(50, 3))
    for q, w in zip(qs, ws, strict=True):
        want = 0.5 * quat_multiply(q, np.concatenate([[0.0], w]))
        np.testing.assert_allclose(quat_rate_jit(tuple(q), tuple(w)), want, rtol=0, atol=1e-15)


def test_rotation_of_a_non_unit_quaternion_is_the_dcm_of_its_direction():
    """A(q) / |q|^2 is orthonormal and equals A(q / |q|) for any q != 0 (issue 11, item 6)."""
    from aocs_lib.physics.rotations import rotation_from_quat, rotation_from_quat_jit

    rng = np.random.default_rng(11)
    for q in rng.normal(size=(50, 4)) * rng.uniform(0.5, 2.0, size=(50, 1)):
        R = rotation_from_quat(q)
        assert orthonormality_error(R) < 1e-15
        np.testing.assert_allclose(R, dcm_from_quat(q / np.linalg.norm(q)), rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.array(rotation_from_quat_jit(tuple(q))), R.ravel(),
                                   rtol=0, atol=1e-15)
    assert orthonormality_error(dcm_from_quat(1.01 * np.array([1.0, 0, 0, 0]))) > 0.02


def test_angle_bound_test_without_inverse_trigonometry_is_the_angle_comparison():
    """angles_231_reach_jit decides max(|alpha|, |beta|, |gamma|) >= E from the matrix
    elements alone; against the angles themselves for random attitudes and bounds over
    [0, 180] deg, including bounds beyond 90 deg (which beta never reaches)."""
    from aocs_lib.physics.rotations import (
        angle_bound_jit,
        angles_231_reach,
        angles_231_reach_jit,
    )

    rng = np.random.default_rng(12)
    D = dcm_from_quat(quat_normalize(rng.normal(size=(400, 4))))
    a, b, g = angles_231(D)
    err = np.maximum(np.maximum(np.abs(a), np.abs(b)), np.abs(g))
    bounds = np.concatenate([np.radians(np.arange(0.0, 180.0, 7.5)), [np.pi / 2, np.pi]])
    n = 0
    for E in bounds:
        c, s, sb = angle_bound_jit(float(E))
        got = np.array([angles_231_reach_jit(tuple(d.ravel()), c, s, sb) for d in D])
        want = angles_231_reach(D, E)
        near = np.abs(err - E) < 1e-12  # within rounding of the bound either answer is right
        assert_same_discrete(f"reach at {E:.3g} rad", got[~near], want[~near])  # booleans
        n += int(got.sum())
    assert 0 < n < D.shape[0] * bounds.size  # both answers occur
