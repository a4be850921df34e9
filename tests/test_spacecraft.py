"""Tests of aocs_lib.physics.spacecraft against P1 tables 4 and 6 and rigid-body facts."""

import numpy as np
import pytest

from aocs_lib.papers import p1
from aocs_lib.physics.spacecraft import (
    BoxGeometry,
    perturbed_inertia,
    validate_inertia,
)

REF = p1.reference()
P1_INERTIA_KG_M2 = REF["table1"]["inertia_kg_m2"]
J = np.diag(P1_INERTIA_KG_M2)
#: P1 table 1's 6U: 10 x 20 x 30 cm, CoM 1 cm off along x2
BOX_6U = dict(size_m=(0.1, 0.2, 0.3), com_offset_m=tuple(REF["table1"]["com_offset_m"]))


def test_perturbed_inertia_matches_p1_table6_six_parameters():
    # docs/conventions.md §2.2 test vector; P1 rounds its inputs to 0.001 and 0.01 deg, hence ±2e-4
    dJ, J_pert = perturbed_inertia(J, (0.049, -0.049, -0.049), (4.99, -3.11, -4.99))
    expected = [[0.1464, -0.0018, -0.0055], [-0.0018, 0.1186, -0.0027], [-0.0055, -0.0027, 0.0863]]
    np.testing.assert_allclose(J_pert, expected, rtol=0, atol=2e-4)
    np.testing.assert_allclose(dJ, REF["table6"]["six_params"]["dJ"], rtol=0, atol=2e-3)


def test_perturbed_inertia_matches_p1_table6_seven_parameters():
    entry = REF["table6"]["seven_params"]
    dJ, J_pert = perturbed_inertia(J, entry["dJ_ii"], entry["dphi_deg"])
    np.testing.assert_allclose(J_pert, entry["J_pert"], rtol=0, atol=2e-4)
    printed = np.array(entry["dJ"])
    printed[2, 0] = -printed[2, 0]  # documented misprint: sign of dJ[3,1]
    np.testing.assert_allclose(dJ, printed, rtol=0, atol=2e-3)


@pytest.mark.parametrize("case", ["six_params", "seven_params"])
def test_perturbed_inertia_matches_p1_table4(case):
    entry = REF["table4"][case]
    dJ, J_pert = perturbed_inertia(J, entry["dJ_ii"], entry["dphi_deg"])
    np.testing.assert_allclose(J_pert, entry["J_pert"], rtol=0, atol=3e-4)
    np.testing.assert_allclose(dJ, entry["dJ"], rtol=0, atol=2e-3)


def test_p1_table3_is_reproduced_only_with_angles_converted_to_radians_twice():
    # docs/conventions.md §2.2 calls table 3's dJ a misprint. With the printed 5 deg
    # misalignments our
    # J_pert diagonal misses table 3 by up to 7.6e-4 (J33: 0.0863 vs 0.0855); with
    # dphi = 5 * pi/180 "deg" (a double deg->rad conversion, ~0.087 deg) both printed
    # matrices are reproduced to their rounding: P1's corner sweep evidently used that.
    entry = REF["table3"]
    dphi_deg = np.asarray(entry["dphi_deg"])
    _, J_pert_5deg = perturbed_inertia(J, entry["dJ_ii"], dphi_deg)
    assert np.abs(np.diag(J_pert_5deg) - np.diag(entry["J_pert"])).max() > 5e-4
    dJ, J_pert = perturbed_inertia(J, entry["dJ_ii"], np.deg2rad(dphi_deg))
    np.testing.assert_allclose(J_pert, entry["J_pert"], rtol=0, atol=2e-5)
    np.testing.assert_allclose(dJ, entry["dJ"], rtol=0, atol=2.5e-4)


def test_zero_perturbation_gives_nominal_inertia():
    dJ, J_pert = perturbed_inertia(P1_INERTIA_KG_M2, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(dJ, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(J_pert, J, atol=1e-15)


def test_pure_moment_error_scales_moments_by_one_plus_dJ():
    _, J_pert = perturbed_inertia(J, (0.05, -0.05, 0.02), np.zeros(3))
    np.testing.assert_allclose(J_pert, np.diag(np.diag(J) * [1.05, 0.95, 1.02]), atol=1e-15)


def test_rotation_only_preserves_principal_moments():
    # a pure misalignment is a similarity transform: same eigenvalues and trace
    _, J_pert = perturbed_inertia(J, np.zeros(3), (5.0, -5.0, 5.0))
    np.testing.assert_allclose(np.linalg.eigvalsh(J_pert), np.sort(np.diag(J)), rtol=1e-12)
    assert abs(J_pert[0, 1]) > 1e-4  # and it really is rotated


def test_vectorised_over_members_symmetric_positive_definite():
    rng = np.random.default_rng(1)
    n = 64
    dJ_ii = rng.uniform(-0.05, 0.05, (n, 3))
    dphi = rng.uniform(-5, 5, (n, 3))
    dJ, J_pert = perturbed_inertia(J, dJ_ii, dphi)
    assert dJ.shape == J_pert.shape == (n, 3, 3)
    np.testing.assert_array_equal(J_pert, np.swapaxes(J_pert, -1, -2))
    assert np.all(np.linalg.eigvalsh(J_pert) > 0)
    validate_inertia(J_pert)
    _, J7 = perturbed_inertia(J, dJ_ii[7], dphi[7])
    np.testing.assert_allclose(J_pert[7], J7, rtol=1e-14)
    # det(J_pert) = det(J) * prod(1 + dJ_ii): rotations have unit determinant
    np.testing.assert_allclose(
        np.linalg.det(J_pert), np.linalg.det(J) * np.prod(1 + dJ_ii, axis=1), rtol=1e-12
    )


def test_perturbed_inertia_rejects_bad_inputs():
    with pytest.raises(ValueError, match="dJ_diag"):
        perturbed_inertia(J, (-1.0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="dphi_deg"):
        perturbed_inertia(J, (0, 0, 0), (0, 0))


def test_unknown_perturbation_gives_unknown_inertia():
    """A table row where no member converged holds NaN: its tensor is NaN, not an error
    (make quick's index builds P1 table 3's spread from such rows)."""
    J = np.diag([0.14, 0.125, 0.06])
    dJ, Jp = perturbed_inertia(J, [np.nan] * 3, [np.nan] * 3)
    assert np.all(np.isnan(Jp)) and np.all(np.isnan(dJ))
    with pytest.raises(ValueError, match="must be > -1"):
        perturbed_inertia(J, [np.nan, -1.5, 0.0], [0.0] * 3)


def test_validate_inertia_rejects_unphysical_tensor():
    with pytest.raises(ValueError, match="triangle"):
        validate_inertia(np.diag([0.1, 0.1, 0.3]))
    with pytest.raises(ValueError, match="positive definite"):
        validate_inertia(np.diag([0.1, -0.1, 0.05]))
    with pytest.raises(ValueError, match="symmetric"):
        validate_inertia(np.array([[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]]))


def test_box_faces_p1_6u_geometry():
    f = BoxGeometry(**BOX_6U).faces()
    assert f.normals.shape == (6, 3) and f.areas_m2.shape == (6,) and f.centres_m.shape == (6, 3)
    # 0.1 x 0.2 x 0.3 m: x1 faces 0.2*0.3, x2 faces 0.1*0.3, x3 faces 0.1*0.2 m²
    np.testing.assert_allclose(f.areas_m2, [0.06, 0.06, 0.03, 0.03, 0.02, 0.02], rtol=1e-14)
    assert BoxGeometry(**BOX_6U).surface_area_m2 == pytest.approx(0.22, rel=1e-14)
    np.testing.assert_allclose(np.linalg.norm(f.normals, axis=1), 1.0)
    # CoM shifted 0.01 m along +x2: the +x2 face is 0.09 m away, the -x2 face 0.11 m
    np.testing.assert_allclose(f.centres_m[2], [0, 0.09, 0], atol=1e-15)
    np.testing.assert_allclose(f.centres_m[3], [0, -0.11, 0], atol=1e-15)
    # outward: each face centre lies on the side its normal points to, seen from the CoM
    assert np.all(np.einsum("ij,ij->i", f.normals, f.centres_m) > 0)


def test_box_faces_closed_surface_identities():
    # divergence theorem: sum sigma n = 0 and sum sigma (r_c x n) = 0 for a closed body,
    # wherever the reference point is (no net force/torque from uniform pressure)
    f = BoxGeometry(size_m=(0.3, 0.1, 0.2), com_offset_m=(0.02, -0.01, 0.03)).faces()
    np.testing.assert_allclose(f.areas_m2 @ f.normals, 0.0, atol=1e-15)
    np.testing.assert_allclose(f.areas_m2 @ np.cross(f.centres_m, f.normals), 0.0, atol=1e-15)
    # sum sigma (r_c . n) = 3 V (divergence of the position vector)
    assert f.areas_m2 @ np.einsum("ij,ij->i", f.centres_m, f.normals) == pytest.approx(
        3 * 0.3 * 0.1 * 0.2, rel=1e-12
    )


def test_box_geometry_rejects_com_outside_box():
    with pytest.raises(ValueError, match="inside the box"):
        BoxGeometry(size_m=(0.1, 0.2, 0.3), com_offset_m=(0.0, 0.11, 0.0))
    with pytest.raises(ValueError, match="positive"):
        BoxGeometry(size_m=(0.1, 0.0, 0.3), com_offset_m=(0.0, 0.0, 0.0))
