"""Direction cosine matrices, Euler sequences 2-3-1 (P1) and 2-3-2 (P2), quaternions.

Conventions (docs/conventions.md §1)
---------------------
* A DCM ``A_XY`` maps components in frame Y to frame X: ``v_X = A_XY @ v_Y``.
* ``R1, R2, R3`` are the elementary *frame* (passive) rotations about axes 1, 2, 3,
  e.g. ``R3(t) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]``.
* P1 sequence 2-3-1: ``D = R1(gamma) @ R3(beta) @ R2(alpha)``, which is P1 eq. (3).
* P2 sequence 2-3-2 (precession psi about 2, nutation alpha about 3, spin phi
  about 2): ``A = R2(phi) @ R3(alpha) @ R2(psi)``.
* Quaternions are scalar first ``(q0, q1, q2, q3)``; ``dcm_from_quat`` is the
  standard passive formula (the orthonormal matrix that P2 prints with a sign typo).

Every function is vectorised over leading axes; angles are in radians.
The ``*_jit`` functions are the kernel's scalar twins (see :mod:`aocs_lib.physics._jit`).
"""

from __future__ import annotations

import math

import numpy as np

from aocs_lib.physics._jit import scalar_jit

__all__ = [
    "skew",
    "R1",
    "R2",
    "R3",
    "dcm_231",
    "angles_231",
    "angles_231_reach",
    "dcm_232",
    "angles_232",
    "dcm_from_quat",
    "rotation_from_quat",
    "quat_from_dcm",
    "quat_multiply",
    "quat_normalize",
    "orthonormality_error",
    "unit",
    "angles_231_jit",
    "angles_231_reach_jit",
    "angle_bound_jit",
    "dcm_from_quat_jit",
    "quat_rate_jit",
    "rotation_from_quat_jit",
]


def unit(x):
    """``x / |x|`` along the last axis."""
    x = np.asarray(x, dtype=float)
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def skew(v):
    """Cross-product matrix ``[v]x`` with ``[v]x @ w == v x w``.

    Parameters
    ----------
    v : (..., 3) array

    Returns
    -------
    (..., 3, 3) array
    """
    v = np.asarray(v, dtype=float)
    z = np.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [
            np.stack([z, -w, y], axis=-1),
            np.stack([w, z, -x], axis=-1),
            np.stack([-y, x, z], axis=-1),
        ],
        axis=-2,
    )


def _elementary(axis: int, t):
    t = np.asarray(t, dtype=float)
    c, s = np.cos(t), np.sin(t)
    one, zero = np.ones_like(t), np.zeros_like(t)
    if axis == 1:
        rows = [[one, zero, zero], [zero, c, s], [zero, -s, c]]
    elif axis == 2:
        rows = [[c, zero, -s], [zero, one, zero], [s, zero, c]]
    else:
        rows = [[c, s, zero], [-s, c, zero], [zero, zero, one]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def R1(t):
    """Elementary frame rotation by angle ``t`` [rad] about axis 1."""
    return _elementary(1, t)


def R2(t):
    """Elementary frame rotation by angle ``t`` [rad] about axis 2."""
    return _elementary(2, t)


def R3(t):
    """Elementary frame rotation by angle ``t`` [rad] about axis 3."""
    return _elementary(3, t)


def dcm_231(alpha, beta, gamma):
    """DCM of the 2-3-1 sequence: ``D = R1(gamma) R3(beta) R2(alpha)``.

    Parameters
    ----------
    alpha, beta, gamma : array_like
        Rotation angles about axis 2, then the new axis 3, then the new axis 1 [rad].

    Returns
    -------
    (..., 3, 3) array
        ``D`` with elements as printed in P1 eq. (3), e.g. ``d11 = cos(alpha) cos(beta)``,
        ``d12 = sin(beta)``, ``d13 = -sin(alpha) cos(beta)``.

    References
    ----------
    P1 eq. (3); docs/conventions.md §1.
    """
    a, b, g = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (alpha, beta, gamma)))
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    rows = [
        [ca * cb, sb, -sa * cb],
        [-ca * sb * cg + sa * sg, cb * cg, sa * sb * cg + ca * sg],
        [ca * sb * sg + sa * cg, -cb * sg, -sa * sb * sg + ca * cg],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def angles_231(D):
    """Inverse of :func:`dcm_231`.

    ``beta = asin d12``, ``alpha = atan2(-d13, d11)``, ``gamma = atan2(-d32, d22)``.

    Parameters
    ----------
    D : (..., 3, 3) array

    Returns
    -------
    alpha, beta, gamma : arrays [rad]; ``beta`` in [-pi/2, pi/2].
    """
    D = np.asarray(D, dtype=float)
    beta = np.arcsin(np.clip(D[..., 0, 1], -1.0, 1.0))
    alpha = np.arctan2(-D[..., 0, 2], D[..., 0, 0])
    gamma = np.arctan2(-D[..., 2, 1], D[..., 1, 1])
    return alpha, beta, gamma


def angles_231_reach(D, bound):
    """Whether ``max(|alpha|, |beta|, |gamma|) >= bound`` for the 2-3-1 angles of ``D``.

    The reference of :func:`angles_231_reach_jit` (which decides it without inverse
    trigonometric functions).

    Parameters
    ----------
    D : (..., 3, 3) array
    bound : float or array broadcasting with ``D[..., 0, 0]`` [rad], in [0, pi]

    Returns
    -------
    (...) bool array
    """
    a, b, g = angles_231(D)
    return np.maximum(np.maximum(np.abs(a), np.abs(b)), np.abs(g)) >= bound


def dcm_232(psi, alpha, phi):
    """DCM of P2's 2-3-2 sequence: ``A = R2(phi) R3(alpha) R2(psi)``.

    Parameters
    ----------
    psi : array_like
        Precession about the orbital ``Yo`` axis [rad].
    alpha : array_like
        Nutation about the new Z axis [rad].
    phi : array_like
        Spin about the new Y axis [rad].

    Returns
    -------
    (..., 3, 3) array
        ``A_BO2``, maps O2 components to body components.

    References
    ----------
    P2 §1; docs/conventions.md §1.
    """
    return R2(phi) @ R3(alpha) @ R2(psi)


def angles_232(A):
    """Inverse of :func:`dcm_232` with ``alpha`` in [0, pi].

    From ``A = R2(phi) R3(alpha) R2(psi)`` the second row and column are
    ``a21 = -sin(alpha) cos(psi)``, ``a22 = cos(alpha)``, ``a23 = sin(alpha) sin(psi)``,
    ``a12 = sin(alpha) cos(phi)``, ``a32 = sin(alpha) sin(phi)``.

    Returns
    -------
    psi, alpha, phi : arrays [rad]
    """
    A = np.asarray(A, dtype=float)
    alpha = np.arccos(np.clip(A[..., 1, 1], -1.0, 1.0))
    psi = np.arctan2(A[..., 1, 2], -A[..., 1, 0])
    phi = np.arctan2(A[..., 2, 1], A[..., 0, 1])
    return psi, alpha, phi


def quat_normalize(q):
    """Unit quaternion with non-negative scalar part, shape (..., 4)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def dcm_from_quat(q):
    """Passive DCM of a scalar-first unit quaternion.

    ``A = (q0^2 - |qv|^2) E + 2 qv qv^T - 2 q0 [qv]x``, so that for a rotation by
    angle t about axis 3, ``A == R3(t)`` with ``q = (cos t/2, 0, 0, sin t/2)``.

    References
    ----------
    Wertz (1978) eq. (12-13b); P2 eq. (1.1) prints the off-diagonal signs wrongly.
    """
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2)],
        [2 * (q1 * q2 - q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 + q0 * q1)],
        [2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), q0**2 - q1**2 - q2**2 + q3**2],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def rotation_from_quat(q):
    """The rotation a quaternion of any non-zero length stands for: ``A(q) / |q|^2``.

    :func:`dcm_from_quat` is quadratic in ``q``, so for ``|q| != 1`` it returns ``|q|^2``
    times the DCM of ``q / |q|``; dividing by ``|q|^2`` gives that DCM exactly, without a
    square root. RK4's stage quaternions are not unit (by ``O((h |w|)^2)``); with this
    matrix every body-frame vector of the right-hand side keeps its length, so e.g. the
    gravity gradient scales as ``|q|^0`` in the kernel and in
    :func:`~aocs_lib.physics.torques.gravity_gradient_torque` alike.

    Parameters
    ----------
    q : (..., 4) array
        Scalar-first quaternion, not necessarily unit.

    Returns
    -------
    (..., 3, 3) array
        Orthonormal passive DCM.
    """
    q = np.asarray(q, dtype=float)
    n2 = np.sum(q * q, axis=-1)[..., None, None]
    return dcm_from_quat(q) / n2


def quat_from_dcm(A):
    """Scalar-first unit quaternion (q0 >= 0) of a passive DCM (Shepperd's method)."""
    A = np.asarray(A, dtype=float)
    tr = np.trace(A, axis1=-2, axis2=-1)
    cand = np.stack(
        [
            np.stack(
                [
                    1 + tr,
                    A[..., 1, 2] - A[..., 2, 1],
                    A[..., 2, 0] - A[..., 0, 2],
                    A[..., 0, 1] - A[..., 1, 0],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    A[..., 1, 2] - A[..., 2, 1],
                    1 + 2 * A[..., 0, 0] - tr,
                    A[..., 0, 1] + A[..., 1, 0],
                    A[..., 2, 0] + A[..., 0, 2],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    A[..., 2, 0] - A[..., 0, 2],
                    A[..., 0, 1] + A[..., 1, 0],
                    1 + 2 * A[..., 1, 1] - tr,
                    A[..., 1, 2] + A[..., 2, 1],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    A[..., 0, 1] - A[..., 1, 0],
                    A[..., 2, 0] + A[..., 0, 2],
                    A[..., 1, 2] + A[..., 2, 1],
                    1 + 2 * A[..., 2, 2] - tr,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    diag = np.stack([tr, A[..., 0, 0], A[..., 1, 1], A[..., 2, 2]], axis=-1)
    k = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    return quat_normalize(q)


def quat_multiply(p, q):
    """Hamilton product ``p * q`` (scalar first).

    With passive DCMs, ``dcm_from_quat(p * q) == dcm_from_quat(q) @ dcm_from_quat(p)``:
    ``p * q`` is the rotation "first p, then q".
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    s = p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True)
    v = p0 * qv + q0 * pv + np.cross(pv, qv)
    return np.concatenate([s, v], axis=-1)


def orthonormality_error(A):
    """``max |A A^T - E|`` over the matrix, shape (...)."""
    A = np.asarray(A, dtype=float)
    return np.max(np.abs(A @ np.swapaxes(A, -1, -2) - np.eye(3)), axis=(-2, -1))


# --------------------------------------------------------------------------- kernel twins
@scalar_jit
def dcm_from_quat_jit(q):
    """Scalar twin of :func:`dcm_from_quat`: ``A(q)`` as a row-major 9-tuple.

    Parameters
    ----------
    q : 4-tuple
        Scalar-first unit quaternion.
    """
    q0, q1, q2, q3 = q
    return (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
        2.0 * (q1 * q2 + q0 * q3),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q1 * q2 - q0 * q3),
        q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
        2.0 * (q2 * q3 + q0 * q1),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q2 * q3 - q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )


@scalar_jit
def rotation_from_quat_jit(q):
    """Scalar twin of :func:`rotation_from_quat`: ``A(q) / |q|^2`` as a row-major 9-tuple,
    orthonormal for any non-zero 4-tuple ``q`` (one division, no square root)."""
    q0, q1, q2, q3 = q
    inv = 1.0 / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    A = dcm_from_quat_jit(q)
    return (
        A[0] * inv,
        A[1] * inv,
        A[2] * inv,
        A[3] * inv,
        A[4] * inv,
        A[5] * inv,
        A[6] * inv,
        A[7] * inv,
        A[8] * inv,
    )


@scalar_jit
def angles_231_jit(D):
    """Scalar twin of :func:`angles_231` for a row-major 9-tuple ``D``: ``(alpha, beta, gamma)``."""
    beta = math.asin(min(1.0, max(-1.0, D[1])))
    alpha = math.atan2(-D[2], D[0])
    gamma = math.atan2(-D[7], D[4])
    return alpha, beta, gamma


@scalar_jit
def angle_bound_jit(bound):
    """``(cos E, sin E, sin E if E <= pi/2 else 2)`` of a bound ``E`` [rad] in [0, pi], the
    constants with which :func:`angles_231_reach_jit` compares."""
    s = math.sin(bound)
    return math.cos(bound), s, s if bound <= 0.5 * math.pi else 2.0


@scalar_jit
def angles_231_reach_jit(D, c, s, sb):
    """Twin of :func:`angles_231_reach` without inverse trigonometric functions.

    With ``alpha = atan2(-d13, d11)`` the point ``(d11, |d13|)`` lies at angle ``|alpha|``
    in the upper half-plane, so ``|alpha| >= E`` (``E`` in [0, pi]) exactly when it lies
    counter-clockwise of ``(cos E, sin E)``: ``|d13| cos E - d11 sin E >= 0``; the same for
    ``gamma`` with ``(d22, |d32|)``; ``|beta| = asin |d12| >= E`` exactly when
    ``|d12| >= sin E`` (never for ``E > pi/2``). ``(c, s, sb)`` come from
    :func:`angle_bound_jit`. In exact arithmetic this equals :func:`angles_231_reach`; in
    floating point the two can disagree only for angles within rounding (~1e-16 rad) of
    ``E``.
    """
    return (
        abs(D[2]) * c >= D[0] * s
        or abs(D[1]) >= sb
        or abs(D[7]) * c >= D[4] * s
    )


@scalar_jit
def quat_rate_jit(q, w):
    """Quaternion kinematics ``q' = 1/2 q (x) (0, w)`` (docs/conventions.md §1) for 4-tuple
    ``q``, 3-tuple ``w``.

    ``w`` is the body rate in body axes [rad/s]; equal to
    ``0.5 * quat_multiply(q, (0, w))``.
    """
    q0, q1, q2, q3 = q
    w0, w1, w2 = w
    return (
        -0.5 * (q1 * w0 + q2 * w1 + q3 * w2),
        0.5 * (q0 * w0 + q2 * w2 - q3 * w1),
        0.5 * (q0 * w1 + q3 * w0 - q1 * w2),
        0.5 * (q0 * w2 + q1 * w1 - q2 * w0),
    )
