"""Reference motion (P1 eq. 15) and the tracking law (P1 eq. 7)."""

import numpy as np

from aocs_lib.physics.control import reference_angles, reference_frame, tracking_torque
from aocs_lib.physics.rotations import dcm_231, skew

W = 1.1e-3


def _coeffs():
    return np.radians(
        np.array([[2.0, -1.0, 0.5, 3.0], [-4.0, 1.0, 2.0, -0.5], [1.0, 4.5, -3.0, 1.0]])
    )


def test_reference_angle_derivatives_match_finite_differences():
    t = np.linspace(0, 6000, 4001)
    a, da, dda = reference_angles(_coeffs(), W * t, W)
    np.testing.assert_allclose(np.gradient(a, t, axis=0)[2:-2], da[2:-2], atol=1e-9)
    np.testing.assert_allclose(np.gradient(da, t, axis=0)[2:-2], dda[2:-2], atol=1e-12)


def test_reference_frame_rates_match_finite_differences():
    t = np.linspace(0, 3000, 6001)
    # a rotating O1 with a slowly varying out-of-plane component
    w_o = np.stack([np.zeros_like(t), W + 1e-5 * np.sin(W * t), 2e-6 * np.cos(W * t)], axis=1)
    w_o_dot = np.stack([np.zeros_like(t), 1e-5 * W * np.cos(W * t), -2e-6 * W * np.sin(W * t)], 1)
    C, w_R, w_R_dot = reference_frame(_coeffs(), W * t, W, w_o, w_o_dot)
    # the absolute rate of R is w_R = C w_o + w_rel, and C' = -[w_rel]x C
    dC = np.gradient(C, t, axis=0, edge_order=2)
    Wx = -dC @ np.swapaxes(C, 1, 2)
    w_rel_fd = np.stack([Wx[:, 2, 1], Wx[:, 0, 2], Wx[:, 1, 0]], axis=1)
    w_rel = w_R - np.einsum("nij,nj->ni", C, w_o)
    np.testing.assert_allclose(w_rel_fd[3:-3], w_rel[3:-3], atol=1e-10)
    np.testing.assert_allclose(
        np.gradient(w_R, t, axis=0)[3:-3], w_R_dot[3:-3], atol=1e-11, rtol=1e-5
    )


def test_tracking_law_gives_the_linear_error_dynamics():
    """With the exact model, J w_rel' = -k_w w_rel - k_d S_d (P1 eq. 8)."""
    rng = np.random.default_rng(0)
    J = np.diag([0.14, 0.125, 0.09])
    kw, kd = 1e-3, 1e-5
    dt = 1e-3
    for _ in range(5):
        D = dcm_231(*rng.uniform(-0.5, 0.5, 3))
        w_T = rng.normal(size=3) * 1e-3
        w_T_dot = rng.normal(size=3) * 1e-6
        w = D @ w_T + rng.normal(size=3) * 1e-2
        M_ext = rng.normal(size=3) * 1e-7
        M, w_rel = tracking_torque(w, D, w_T, w_T_dot, J, kw, kd, M_ext, 0 * M_ext)
        w_dot = np.linalg.solve(J, M + M_ext - np.cross(w, J @ w))
        # propagate one tiny step to differentiate w_rel = w - D w_T
        D2 = (np.eye(3) - skew(w_rel) * dt) @ D
        w2 = w + w_dot * dt
        w_rel2 = w2 - D2 @ (w_T + w_T_dot * dt)
        S = np.array([D[1, 2] - D[2, 1], D[2, 0] - D[0, 2], D[0, 1] - D[1, 0]])
        np.testing.assert_allclose(
            J @ (w_rel2 - w_rel) / dt, -kw * w_rel - kd * S, rtol=1e-3, atol=1e-10
        )


# --------------------------------------------------------------------------- kernel twins
def test_tracking_law_twin_matches_numpy():
    from aocs_lib.physics.control import tracking_errors_jit, tracking_torque_jit

    rng = np.random.default_rng(11)
    J = np.array([[0.14, 0.001, -0.002], [0.001, 0.125, 0.0005], [-0.002, 0.0005, 0.09]])
    for _ in range(20):
        D = dcm_231(*rng.uniform(-0.5, 0.5, 3))
        w_T, w_T_dot = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-6
        w = D @ w_T + rng.normal(size=3) * 1e-3
        Mg, Ma = rng.normal(size=(2, 3)) * 1e-8
        kw, kd = 1e-3, 1e-5
        M_ref, w_rel_ref = tracking_torque(w, D, w_T, w_T_dot, J, kw, kd, Mg, Ma)
        w_rel, Dw, Dw_dot, S_d = tracking_errors_jit(tuple(D.ravel()), tuple(w), tuple(w_T),
                                                     tuple(w_T_dot))
        np.testing.assert_allclose(w_rel, w_rel_ref, rtol=1e-13, atol=1e-20)
        M = tracking_torque_jit(tuple(w), w_rel, Dw, Dw_dot, S_d, tuple(J.ravel()), kw, kd,
                                tuple(Mg), tuple(Ma))
        np.testing.assert_allclose(M, M_ref, rtol=1e-10, atol=1e-20)


def test_allocation_and_saturation_twins_match_numpy():
    from aocs_lib.physics.control import (
        allocate_dipole,
        allocate_dipole_jit,
        saturate_dipole,
        saturate_dipole_jit,
    )

    rng = np.random.default_rng(12)
    for _ in range(50):
        B, M = rng.normal(size=3) * 3e-5, rng.normal(size=3) * 1e-5
        m = np.array(allocate_dipole_jit(tuple(M), tuple(B)))
        np.testing.assert_allclose(m, allocate_dipole(M, B, np.inf), rtol=1e-13)
        for mode in ("scale", "clip"):
            np.testing.assert_allclose(saturate_dipole_jit(tuple(m), 0.3, mode == "clip"),
                                       saturate_dipole(m, 0.3, mode), rtol=1e-15)
    assert saturate_dipole_jit((0.0, 0.0, 0.0), 1.0, False) == (0.0, 0.0, 0.0)


def _frame_inputs(n=1201):
    t = np.linspace(0, 6000, n)
    w_o = np.stack([1e-6 * np.sin(W * t), W + 1e-5 * np.sin(W * t), 2e-6 * np.cos(W * t)], 1)
    w_o_dot = np.stack([1e-6 * W * np.cos(W * t), 1e-5 * W * np.cos(W * t),
                        -2e-6 * W * np.sin(W * t)], 1)
    return W * t, W, w_o, w_o_dot


def test_reference_frame_of_a_batch_is_bit_identical_to_one_set_at_a_time():
    rng = np.random.default_rng(13)
    coeffs = np.radians(rng.uniform(-5, 5, (6, 3, 4)))
    batch = reference_frame(coeffs, *_frame_inputs())
    for p in range(coeffs.shape[0]):
        for b, one in zip(batch, reference_frame(coeffs[p], *_frame_inputs()), strict=True):
            np.testing.assert_array_equal(b[p], one)


def test_reference_frame_agrees_with_the_closed_form_231_kinematics():
    """physics.reference's closed-form 2-3-1 rates: C identical, rates to rounding (not bit
    for bit)."""
    from aocs_lib.physics.reference import reference_frame_231

    rng = np.random.default_rng(14)
    coeffs = np.radians(rng.uniform(-5, 5, (6, 3, 4)))
    ours = reference_frame(coeffs, *_frame_inputs())
    theirs = reference_frame_231(coeffs, *_frame_inputs())
    np.testing.assert_array_equal(ours[0], theirs[0])
    for a, b in zip(ours[1:], theirs[1:], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * np.abs(b).max())
