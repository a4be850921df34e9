"""The reference motion of P1 eq. (15) in closed form, and the torque that flies it exactly.

Plain NumPy over a batch of coefficient sets (a particle swarm) on a time grid. The
kinematics are written out for the 2-3-1 sequence, independent of the axis-by-axis
composition of :func:`aocs_lib.physics.control.reference_frame` (which the track flies
and the tests compare this with); the torque is the tracking law of
:mod:`aocs_lib.physics.control` on the reference itself (``D = E``, ``omega_rel = 0``).

References
----------
P1: Drobysheva & Tkachev (2025), §8, eqs. (15)-(16); docs/conventions.md §2.2-2.3.
"""

from __future__ import annotations

import numpy as np

from aocs_lib.physics.rotations import dcm_231

__all__ = [
    "field_aligned_torque_max",
    "reference_control_torque",
    "reference_frame_231",
    "to_reference_axes",
]


def reference_frame_231(coeffs, u, u_dot, w_O, w_O_dot):
    """Reference frame for a batch of coefficient sets (P1 eq. 15, 2-3-1), in closed form.

    ``alpha = a1 sin u + a2 cos u + a3 sin 2u + a4 cos 2u`` (beta with b_k, gamma with
    g_k); with ``D = R1(g) R3(b) R2(a)``, the rate relative to O1 in R axes is
    ``w_rel = (a' sb + g', a' cb cg + b' sg, -a' cb sg + b' cg)``, the absolute one
    ``w_R = C w_O + w_rel`` and its component derivative
    ``w_R' = -w_rel x C w_O + C w_O' + w_rel'``.

    Parameters
    ----------
    coeffs : (P, 3, 4) array
        Rows (a, b, g), columns k = 1..4 [rad].
    u : (n,) array
        Argument of latitude ``omega_orb t`` [rad].
    u_dot : float
        ``omega_orb`` [rad/s].
    w_O, w_O_dot : (n, 3) arrays
        Angular velocity of O1 in O1 axes [rad/s] and its component derivative [rad/s^2].

    Returns
    -------
    C : (P, n, 3, 3) array
        ``A_RO1``.
    w_R, w_R_dot : (P, n, 3) arrays
        Angular velocity of R in R axes [rad/s] and its derivative [rad/s^2].

    References
    ----------
    P1 eq. (15); docs/conventions.md §2.3.
    """
    c = np.asarray(coeffs, dtype=float)
    s1, c1, s2, c2 = np.sin(u), np.cos(u), np.sin(2 * u), np.cos(2 * u)
    basis = np.stack([s1, c1, s2, c2], axis=-1)
    d1 = u_dot * np.stack([c1, -s1, 2 * c2, -2 * s2], axis=-1)
    d2 = u_dot**2 * np.stack([-s1, -c1, -4 * s2, -4 * c2], axis=-1)
    ang, dang, ddang = (np.einsum("nk,pik->ipn", b, c) for b in (basis, d1, d2))
    (a, b, g), (da, db, dg), (dda, ddb, ddg) = ang, dang, ddang
    sb, cb, sg, cg = np.sin(b), np.cos(b), np.sin(g), np.cos(g)
    w_rel = np.stack([da * sb + dg, da * cb * cg + db * sg, -da * cb * sg + db * cg], axis=-1)
    w_rel_dot = np.stack(
        [
            dda * sb + da * db * cb + ddg,
            dda * cb * cg - da * db * sb * cg - da * dg * cb * sg + ddb * sg + db * dg * cg,
            -dda * cb * sg + da * db * sb * sg - da * dg * cb * cg + ddb * cg - db * dg * sg,
        ],
        axis=-1,
    )
    C = dcm_231(a, b, g)
    Cw = np.einsum("pnij,nj->pni", C, w_O)
    w_R = Cw + w_rel
    w_R_dot = -np.cross(w_rel, Cw) + np.einsum("pnij,nj->pni", C, w_O_dot) + w_rel_dot
    return C, w_R, w_R_dot


def to_reference_axes(C, x_O):
    """``x_R = A_RO1 x_O``: vectors on the grid (n, 3) in O1 axes into each set's R axes.

    Parameters
    ----------
    C : (P, n, 3, 3) array
        ``A_RO1`` of :func:`reference_frame_231`.
    x_O : (n, 3) array
        Vectors in O1 axes (any unit).

    Returns
    -------
    (P, n, 3) array, same unit.
    """
    return np.einsum("pnij,nj->pni", C, x_O)


def reference_control_torque(w_R, w_R_dot, J, M_grav=0.0, M_aero=0.0):
    """Control torque that keeps the body exactly on the reference, in R axes.

    On the reference (``D = E``, ``omega_rel = 0``) the tracking law (P1 eq. 7,
    docs/conventions.md §2.2) reduces to
    ``M_ctrl = w_R x J w_R + J w_R' - M_grav - M_aero``.

    Parameters
    ----------
    w_R, w_R_dot : (..., 3) arrays
        Reference angular velocity [rad/s] and its derivative [rad/s^2], R axes.
    J : (3, 3) array
        Inertia [kg m^2].
    M_grav, M_aero : (..., 3) arrays or 0.0
        Gravity-gradient and aerodynamic torques on the reference [N m] (0.0: off).

    Returns
    -------
    (..., 3) array [N m]
    """
    Jm = lambda x: np.einsum("ij,...j->...i", J, x)  # noqa: E731
    M = np.cross(w_R, Jm(w_R)) + Jm(w_R_dot)
    return M - M_grav - M_aero


def field_aligned_torque_max(M_ctrl, B_hat):
    """P1 eq. (16): ``Phi = max_t |B_hat . M_ctrl|`` over the last-but-one axis (time).

    ``|B_hat (B_hat . M)|`` is the torque a magnetorquer cannot give (P1 §8,
    ``delta M = M_ctrl - M_magn``), so Phi is the worst torque error of the reference
    motion when flown without any attitude error.

    Parameters
    ----------
    M_ctrl : (..., n, 3) array
        Control torque on the reference [N m].
    B_hat : (..., n, 3) array
        Field direction [1], same axes.

    Returns
    -------
    (...) array [N m]
    """
    return np.max(np.abs(np.sum(B_hat * M_ctrl, axis=-1)), axis=-1)
