"""Rotational-motion models whose Sun vector in body axes is fitted to telemetry.

Conventions (docs/conventions.md §1): ``A_BI`` maps inertial components to body components;
``omega`` is the absolute angular velocity in body axes [rad/s]; the Sun's
inertial direction ``s_I`` is taken as known at every measurement time.

Models
------
* **constant omega** (P2 §1): ``omega = const`` in body axes.  P2 writes the
  kinematics relative to the orbital frame O2, ``q' = 1/2 Omega(omega - omega_o) q``;
  composing with O2's own rotation, that is exactly a rigid rotation about
  the inertial axis ``omega`` (fixed in both body and inertial axes), so
  ``A_BI(t) = R(omega_hat, |omega| (t - t0)) A_BI(t0)`` in closed form -
  no integration error and cheap for a whole DE population at once.
* **torque-free Euler** (beyond P2): ``I omega' = -omega x I omega`` with
  principal inertia ``Ix = 1, Iy = mu + kappa, Iz = kappa`` (only ratios
  matter), so ``mu = (Iy - Iz)/Ix`` is a model parameter.  The attitude is
  split as ``A_BI = A_BH(t) A_HI`` with H the (inertially fixed) angular
  momentum: the body-frame direction of H gives two angles algebraically and
  only the precession angle about H is integrated,
  ``psi' = |H| (Ix wx^2 + Iz wz^2)/(Ix^2 wx^2 + Iz^2 wz^2)``, together with
  Euler's equations, by RK4 on a regular grid and cubic Hermite interpolation
  to the measurement times.  :func:`reference_euler_motion` integrates the same
  physics as quaternion + Euler equations with ``solve_ivp`` (used for the
  synthetic truth and to test this one).

Attitude parameters
-------------------
From Sun vectors alone a rotation of the initial attitude about the Sun line
is unobservable (it changes no ``S_B(t)`` for a torque-free body and a Sun
fixed over the interval).  Two gauges are used:

* P2's: ``A_BO2(t0) = R2(phi) R3(alpha) R2(psi)`` with ``phi = 0``;
* the Sun gauge: with the Sun frame Sigma (``Sigma_y`` = Sun, ``Sigma_x`` along
  ``s x n``, n the orbit normal), ``A_BI(t0) = R2(lam) R3(beta) A_Sigma,I``:
  ``beta`` is the angle between body Y and the Sun, ``lam`` the Sun's azimuth
  about body Y.  The Sun-line rotation is exactly the ``R2(psi_Sigma)`` that
  this gauge omits, so every observable attitude has one parametrisation.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from aocs_lib.physics.rotations import R2, R3, dcm_232, dcm_from_quat
from aocs_lib.physics.rotations import unit as _unit

__all__ = [
    "sun_frame",
    "attitude_sun_gauge",
    "attitude_p2",
    "rotate_passive",
    "constant_omega_attitude",
    "constant_omega_sun",
    "inertia_from_ratios",
    "euler_rates",
    "euler_motion",
    "euler_sun",
    "euler_attitude",
    "reference_euler_motion",
    "p2_reachable",
]


def sun_frame(s_I, n_I):
    """DCM ``A_Sigma,I`` of the Sun frame: rows ``(unit(s x n) , s, x x s)``.

    Parameters
    ----------
    s_I : (3,) array
        Sun direction, inertial.
    n_I : (3,) array
        Reference direction not along the Sun (the orbit normal).
    """
    sy = _unit(np.asarray(s_I, dtype=float))
    sx = _unit(np.cross(sy, n_I))
    sz = np.cross(sx, sy)
    return np.stack([sx, sy, sz], axis=-2)


def attitude_sun_gauge(beta, lam, A_SI):
    """``A_BI(t0) = R2(lam) R3(beta) A_Sigma,I``; beta, lam [rad], shape (P,)."""
    return R2(lam) @ R3(beta) @ A_SI


def attitude_p2(psi, alpha, A_O2I, phi=0.0):
    """``A_BI(t0) = R2(phi) R3(alpha) R2(psi) A_O2,I`` (P2's 2-3-2 angles) [rad]."""
    return dcm_232(psi, alpha, phi) @ A_O2I


def rotate_passive(u, axis, angle):
    """Components of fixed vectors ``u`` in a frame turned by ``angle`` about ``axis``.

    ``u cos a + (1 - cos a)(e.u) e - sin a (e x u)`` (passive Rodrigues).

    Parameters
    ----------
    u : (..., 3) array
    axis : (..., 3) unit array, broadcast against u
    angle : (...) array [rad]
    """
    c = np.cos(angle)[..., None]
    s = np.sin(angle)[..., None]
    eu = np.sum(axis * u, axis=-1, keepdims=True)
    return u * c + (1.0 - c) * eu * axis - s * np.cross(axis, u)


def constant_omega_attitude(omega, A0, t):
    """``A_BI(t)`` for constant body rate ``omega`` (P,3) [rad/s]; A0 (P,3,3); t (N,) [s].

    Returns (P, N, 3, 3).
    """
    omega = np.atleast_2d(omega)
    w = np.linalg.norm(omega, axis=-1)
    e = omega / np.where(w > 0, w, 1.0)[:, None]
    cols = []
    for k in range(3):  # rotate the columns of A0 (inertial unit vectors in body axes)
        u = np.broadcast_to(A0[:, None, :, k], (A0.shape[0], len(t), 3))
        cols.append(rotate_passive(u, e[:, None, :], w[:, None] * t[None, :]))
    return np.stack(cols, axis=-1)


def constant_omega_sun(omega, A0, s_I, t):
    """Modelled Sun vector in body axes, (P, N, 3), for the constant-omega model.

    Parameters
    ----------
    omega : (P, 3) array  [rad/s]
    A0 : (P, 3, 3) array  ``A_BI(t0)``
    s_I : (N, 3) array    Sun direction, inertial
    t : (N,) array        time since t0 [s]
    """
    omega = np.atleast_2d(omega)
    u0 = np.einsum("pij,nj->pni", A0, s_I)
    w = np.linalg.norm(omega, axis=-1)
    e = omega / np.where(w > 0, w, 1.0)[:, None]
    return rotate_passive(u0, e[:, None, :], w[:, None] * t[None, :])


def inertia_from_ratios(mu, kappa):
    """Principal moments ``(Ix, Iy, Iz) = (1, mu + kappa, kappa)``: ``mu = (Iy - Iz)/Ix``."""
    mu, kappa = np.broadcast_arrays(np.asarray(mu, float), np.asarray(kappa, float))
    return np.stack([np.ones_like(mu), mu + kappa, kappa], axis=-1)


def euler_rates(omega, inertia):
    """Torque-free Euler equations ``omega' = I^-1 (-omega x I omega)``, (..., 3)."""
    Ix, Iy, Iz = inertia[..., 0], inertia[..., 1], inertia[..., 2]
    wx, wy, wz = omega[..., 0], omega[..., 1], omega[..., 2]
    return np.stack(
        [(Iy - Iz) / Ix * wy * wz, (Iz - Ix) / Iy * wz * wx, (Ix - Iy) / Iz * wx * wy], axis=-1
    )


def _rhs(y, inertia):
    """State (omega_x, omega_y, omega_z, psi); psi is the precession angle about H."""
    w = y[..., :3]
    Iw = inertia * w
    H = np.linalg.norm(Iw, axis=-1)
    num = inertia[..., 0] * w[..., 0] ** 2 + inertia[..., 2] * w[..., 2] ** 2
    den = Iw[..., 0] ** 2 + Iw[..., 2] ** 2
    psidot = H * num / np.maximum(den, 1e-300)
    return np.concatenate([euler_rates(w, inertia), psidot[..., None]], axis=-1)


def _h_angles(w, inertia):
    """Nutation theta and azimuth phi of H in body axes: h_B = R2(phi) R3(theta) e_y."""
    h = _unit(inertia * w)
    theta = np.arccos(np.clip(h[..., 1], -1.0, 1.0))
    phi = np.arctan2(h[..., 2], h[..., 0])
    return theta, phi


def _rk4_nodes(y, inertia, h, m):
    """Plain NumPy RK4 of :func:`_rhs` on m steps: node values and derivatives (m+1, P, 4)."""
    ys = np.empty((m + 1,) + y.shape)
    fs = np.empty_like(ys)
    ys[0] = y
    for i in range(m):
        k1 = _rhs(y, inertia)
        fs[i] = k1
        k2 = _rhs(y + 0.5 * h * k1, inertia)
        k3 = _rhs(y + 0.5 * h * k2, inertia)
        k4 = _rhs(y + h * k3, inertia)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        ys[i + 1] = y
    fs[m] = _rhs(y, inertia)
    return ys, fs


def _make_numba_rk4():
    import numba

    @numba.njit(cache=True, inline="always")
    def rhs(w0, w1, w2, Ix, Iy, Iz, out):
        out[0] = (Iy - Iz) / Ix * w1 * w2
        out[1] = (Iz - Ix) / Iy * w2 * w0
        out[2] = (Ix - Iy) / Iz * w0 * w1
        H = np.sqrt((Ix * w0) ** 2 + (Iy * w1) ** 2 + (Iz * w2) ** 2)
        den = (Ix * w0) ** 2 + (Iz * w2) ** 2
        out[3] = H * (Ix * w0 * w0 + Iz * w2 * w2) / max(den, 1e-300)

    @numba.njit(cache=True)
    def rk4(y, inertia, h, m):
        P = y.shape[0]
        ys = np.empty((m + 1, P, 4))
        fs = np.empty((m + 1, P, 4))
        k1 = np.empty(4)
        k2 = np.empty(4)
        k3 = np.empty(4)
        k4 = np.empty(4)
        for p in range(P):
            Ix, Iy, Iz = inertia[p, 0], inertia[p, 1], inertia[p, 2]
            a0, a1, a2, a3 = y[p, 0], y[p, 1], y[p, 2], y[p, 3]
            for i in range(m + 1):
                ys[i, p, 0], ys[i, p, 1], ys[i, p, 2], ys[i, p, 3] = a0, a1, a2, a3
                rhs(a0, a1, a2, Ix, Iy, Iz, k1)
                for j in range(4):
                    fs[i, p, j] = k1[j]
                if i == m:
                    break
                rhs(
                    a0 + 0.5 * h * k1[0], a1 + 0.5 * h * k1[1], a2 + 0.5 * h * k1[2], Ix, Iy, Iz, k2
                )
                rhs(
                    a0 + 0.5 * h * k2[0], a1 + 0.5 * h * k2[1], a2 + 0.5 * h * k2[2], Ix, Iy, Iz, k3
                )
                rhs(a0 + h * k3[0], a1 + h * k3[1], a2 + h * k3[2], Ix, Iy, Iz, k4)
                a0 += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                a1 += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
                a2 += h / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
                a3 += h / 6.0 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
        return ys, fs

    return rk4


_NUMBA_RK4 = None


def _rk4_nodes_numba(y, inertia, h, m):
    """Compiled twin of :func:`_rk4_nodes` (tested against it)."""
    global _NUMBA_RK4
    if _NUMBA_RK4 is None:
        _NUMBA_RK4 = _make_numba_rk4()
    return _NUMBA_RK4(y, inertia, float(h), int(m))


def euler_motion(omega0, inertia, t, step_s=10.0, use_numba=True):
    """Torque-free motion from ``t0``: rates and the H-frame angles at times ``t``.

    Parameters
    ----------
    omega0 : (P, 3) array
        Body rate at t0 [rad/s].
    inertia : (P, 3) array
        Principal moments (any scale).
    t : (N,) array
        Times since t0, all >= 0 [s].
    step_s : float
        RK4 step; 10 s keeps the Sun-vector error below 0.01 deg at 2 deg/s (tested).
    use_numba : bool
        Compiled RK4 kernel (default) or the plain NumPy reference.

    Returns
    -------
    omega : (P, N, 3) [rad/s]
    theta, phi, psi : (P, N) [rad]
        ``A_BH(t) = R2(phi) R3(theta) R2(psi)``, with ``psi(t0) = 0``.
    """
    omega0 = np.atleast_2d(np.asarray(omega0, dtype=float))
    inertia = np.ascontiguousarray(np.broadcast_to(np.asarray(inertia, dtype=float), omega0.shape))
    t = np.asarray(t, dtype=float)
    if np.any(t < 0):
        raise ValueError("euler_motion needs t >= 0 (times since the fit epoch)")
    tmax = max(float(t.max()), step_s) if t.size else step_s
    m = int(np.ceil(tmax / step_s))
    h = tmax / m
    y = np.concatenate([omega0, np.zeros(omega0.shape[:-1] + (1,))], axis=-1)
    if use_numba:
        ys, fs = _rk4_nodes_numba(np.ascontiguousarray(y), np.ascontiguousarray(inertia), h, m)
    else:
        ys, fs = _rk4_nodes(y, inertia, h, m)
    # cubic Hermite between nodes (values and derivatives known at every node)
    i = np.minimum((t / h).astype(int), m - 1)
    s = (t / h - i)[:, None, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    yt = h00 * ys[i] + h10 * h * fs[i] + h01 * ys[i + 1] + h11 * h * fs[i + 1]  # (N, P, 4)
    yt = np.moveaxis(yt, 0, 1)
    w = yt[..., :3]
    theta, phi = _h_angles(w, inertia[:, None, :])
    return w, theta, phi, yt[..., 3]


def _apply_232(u, phi, theta, psi):
    """``R2(phi) R3(theta) R2(psi) u`` for u (..., 3) with angle arrays (...)."""

    def r2(a, v):
        c, s = np.cos(a), np.sin(a)
        return np.stack(
            [c * v[..., 0] - s * v[..., 2], v[..., 1], s * v[..., 0] + c * v[..., 2]], -1
        )

    def r3(a, v):
        c, s = np.cos(a), np.sin(a)
        return np.stack(
            [c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], -1
        )

    return r2(phi, r3(theta, r2(psi, u)))


def euler_sun(omega0, inertia, A0, s_I, t, step_s=10.0):
    """Modelled Sun vector in body axes, (P, N, 3), for the torque-free Euler model.

    Parameters
    ----------
    omega0 : (P, 3) [rad/s]; inertia : (P, 3); A0 : (P, 3, 3) ``A_BI(t0)``;
    s_I : (N, 3); t : (N,) [s] since t0.
    """
    w, theta, phi, psi = euler_motion(omega0, inertia, t, step_s)
    theta0, phi0 = _h_angles(np.atleast_2d(omega0), np.broadcast_to(inertia, np.shape(omega0)))
    A_HI = np.swapaxes(R2(phi0) @ R3(theta0), -1, -2) @ A0  # psi(t0) = 0
    u = np.einsum("pij,nj->pni", A_HI, s_I)
    return _apply_232(u, phi, theta, psi)


def euler_attitude(omega0, inertia, A0, t, step_s=10.0):
    """``A_BI(t)`` (P, N, 3, 3) and ``omega(t)`` (P, N, 3) of the Euler model."""
    w, theta, phi, psi = euler_motion(omega0, inertia, t, step_s)
    theta0, phi0 = _h_angles(np.atleast_2d(omega0), np.broadcast_to(inertia, np.shape(omega0)))
    A_HI = np.swapaxes(R2(phi0) @ R3(theta0), -1, -2) @ A0
    return dcm_232(psi, theta, phi) @ A_HI[:, None], w


def reference_euler_motion(omega0, inertia, A0, t, rtol=1e-11, atol=1e-13):
    """Quaternion + Euler equations by ``solve_ivp`` (DOP853): the slow reference.

    ``q' = 1/2 q * (0, omega)`` (scalar first; with passive DCMs
    ``dcm(q * dq) = dcm(dq) dcm(q)``), renormalised at the output.

    Parameters
    ----------
    omega0 : (3,) [rad/s]; inertia : (3,); A0 : (3, 3) ``A_BI(t0)``; t : (N,) [s], t >= 0.

    Returns
    -------
    A_BI : (N, 3, 3); omega : (N, 3) [rad/s]
    """
    from aocs_lib.physics.rotations import quat_from_dcm

    inertia = np.asarray(inertia, dtype=float)
    q0 = quat_from_dcm(A0)

    def rhs(_, y):
        q, w = y[:4], y[4:]
        qd = 0.5 * np.array(
            [
                -q[1] * w[0] - q[2] * w[1] - q[3] * w[2],
                q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
                q[0] * w[1] + q[3] * w[0] - q[1] * w[2],
                q[0] * w[2] + q[1] * w[1] - q[2] * w[0],
            ]
        )
        return np.concatenate([qd, euler_rates(w, inertia)])

    t = np.asarray(t, dtype=float)
    if t.max() <= 0.0:
        return np.repeat(np.asarray(A0, float)[None], len(t), 0), np.tile(omega0, (len(t), 1))
    sol = solve_ivp(
        rhs,
        (0.0, float(t.max())),
        np.concatenate([q0, omega0]),
        method="DOP853",
        t_eval=t,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:  # pragma: no cover
        raise RuntimeError(sol.message)
    q = sol.y[:4].T
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return dcm_from_quat(q), sol.y[4:].T


def p2_reachable(sun_O2, sun_B, alpha_max=np.pi / 2):
    """Is body Sun vector ``sun_B`` reachable as ``R3(alpha) R2(psi) sun_O2``?

    P2 fixes ``phi(t0) = 0``; then the body Z axis stays in the Xo-Zo plane and
    ``S_Bz = sin(psi) S_x + cos(psi) S_z`` limits ``|S_Bz| <= sqrt(Sx^2 + Sz^2)``;
    ``alpha`` then follows from the x-y components.

    Returns
    -------
    ok : bool
        A solution with alpha in [0, alpha_max] exists.
    solutions : list of (psi, alpha) [rad], alpha in (-pi, pi]
    """
    sx, sy, sz = sun_O2
    rho = np.hypot(sx, sz)
    bz = sun_B[2]
    if rho < 1e-12 or abs(bz) > rho:
        return False, []
    base = np.arctan2(sx, sz)  # sin(psi) sx + cos(psi) sz = rho cos(psi - base)
    d = np.arccos(np.clip(bz / rho, -1, 1))
    sols = []
    for psi in (base + d, base - d):
        ux = np.cos(psi) * sx - np.sin(psi) * sz  # (R2(psi) S)_x
        # R3(alpha) (ux, sy) = (bx, by): alpha = angle from (ux, sy) to (bx, by), clockwise
        alpha = np.arctan2(ux * sun_B[1] - sy * sun_B[0], ux * sun_B[0] + sy * sun_B[1])
        sols.append((float(np.mod(psi, 2 * np.pi)), float(-alpha)))
    ok = any(0.0 <= a <= alpha_max for _, a in sols)
    return ok, sols
