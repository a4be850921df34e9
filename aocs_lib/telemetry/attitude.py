"""Two-vector attitude (TRIAD, q-method/QUEST) and the spin angle P2 could not observe.

With the Sun alone the attitude is known up to a rotation about the Sun line.
BugSat-1's beacon also carries a magnetometer; against IGRF-14 it is a second
reference direction, which fixes that rotation (docs/conventions.md §4 step 8):
:func:`magnetometer_fit` does it for one fitted interval and returns a
:class:`MagnetometerFit`.

Conventions: ``A_BI`` maps inertial (reference) to body components, as
everywhere; ``b`` are body-frame observations, ``r`` the same directions in
the reference frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aocs_lib.physics.rotations import dcm_from_quat
from aocs_lib.physics.rotations import unit as _unit

__all__ = [
    "MagnetometerFit",
    "magnetometer_fit",
    "triad",
    "quest",
    "sun_line_rotation",
    "rotation_about",
    "angle_between_dcms",
]


def triad(b1, b2, r1, r2):
    """TRIAD attitude ``A_BI`` from two observed directions (Shuster & Oh 1981).

    ``b1`` (the more accurate one, here the Sun) is matched exactly; ``b2``
    only fixes the rotation about it.

    Parameters
    ----------
    b1, b2 : (..., 3) arrays   body-frame observations
    r1, r2 : (..., 3) arrays   the same directions in the reference frame

    Returns
    -------
    (..., 3, 3) array ``A_BI`` with ``b1 = A r1``.
    """

    def frame(v1, v2):
        t1 = _unit(np.asarray(v1, float))
        t2 = _unit(np.cross(t1, v2))
        t3 = np.cross(t1, t2)
        return np.stack([t1, t2, t3], axis=-1)  # columns

    Mb = frame(b1, b2)
    Mr = frame(r1, r2)
    return Mb @ np.swapaxes(Mr, -1, -2)


def quest(b, r, weights=None):
    """Optimal ``A_BI`` for many weighted vector pairs (Wahba's problem, Davenport's q-method).

    The quaternion is the eigenvector of the largest eigenvalue of Davenport's
    K matrix; for two or more non-parallel pairs this is what QUEST computes
    iteratively (Shuster & Oh 1981), done here by a direct eigen-decomposition.

    Parameters
    ----------
    b, r : (N, 3) arrays; weights : (N,) array, optional
    """
    b = _unit(np.asarray(b, float))
    r = _unit(np.asarray(r, float))
    w = np.ones(len(b)) if weights is None else np.asarray(weights, float)
    B = np.einsum("n,ni,nj->ij", w, b, r)
    S = B + B.T
    sigma = np.trace(B)
    z = np.array([B[1, 2] - B[2, 1], B[2, 0] - B[0, 2], B[0, 1] - B[1, 0]])
    K = np.zeros((4, 4))
    K[0, 0] = sigma
    K[0, 1:] = K[1:, 0] = z
    K[1:, 1:] = S - sigma * np.eye(3)
    vals, vecs = np.linalg.eigh(K)
    q = vecs[:, -1]
    return dcm_from_quat(q if q[0] >= 0 else -q)


def rotation_about(axis, angle):
    """Active rotation matrix by ``angle`` [rad] about unit ``axis`` (Rodrigues)."""
    e = _unit(np.asarray(axis, float))
    K = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def sun_line_rotation(A_fit, b_meas, r_ref, sun_I):
    """Angle chi about the inertial Sun line that best maps a Sun-only fit onto a second vector.

    A Sun-only fit ``A_fit(t)`` equals the truth up to ``A(t) = A_fit(t) R(s, chi)``
    with ``R`` a rotation about the (fixed) Sun direction ``s``; with body
    observations ``b`` of reference directions ``r`` this is the 1-D Wahba
    problem ``min sum |A_fit^T b - R r|^2``, solved in closed form:
    ``chi = atan2(sum (s x r) . u, sum r_perp . u)``, ``u = A_fit^T b``.

    Parameters
    ----------
    A_fit : (N, 3, 3) ``A_BI`` of the Sun-only fit at the observation times
    b_meas : (N, 3) body-frame observations (e.g. magnetometer)
    r_ref : (N, 3) reference directions (e.g. IGRF in inertial axes)
    sun_I : (3,) the Sun direction

    Returns
    -------
    chi [rad], and the residual RMS angle [rad] after the rotation
    """
    s = _unit(np.asarray(sun_I, float))
    u = _unit(np.einsum("nji,nj->ni", A_fit, b_meas))
    r = _unit(np.asarray(r_ref, float))
    r_perp = r - np.outer(r @ s, s)
    chi = np.arctan2(np.sum(np.cross(s, r) * u), np.sum(r_perp * u))
    R = rotation_about(s, chi)
    c = np.clip(np.sum((r @ R.T) * u, axis=1), -1, 1)
    return float(chi), float(np.sqrt(np.mean(np.arccos(c) ** 2)))


def angle_between_dcms(A, B):
    """Rotation angle of ``A B^T`` [rad], shape (...)."""
    C = np.asarray(A) @ np.swapaxes(np.asarray(B), -1, -2)
    tr = np.trace(C, axis1=-2, axis2=-1)
    return np.arccos(np.clip((tr - 1) / 2, -1, 1))


@dataclass(frozen=True)
class MagnetometerFit:
    """The full attitude of one interval: a Sun-only fit turned about the Sun line so that
    the magnetometer matches IGRF-14.

    Attributes
    ----------
    chi_deg : float
        Rotation about the inertial Sun line applied to the Sun-only fit [deg].
    mag_rms_deg : float
        RMS angle magnetometer vs IGRF after that rotation [deg].
    psi_full_deg, alpha_full_deg, phi_full_deg : float
        P2's 2-3-2 angles of ``A_BO2(t0)`` of the full attitude [deg] (phi now observed).
    A_BI_t0 : (3, 3) array
        Full attitude ``A_BI`` at t0.
    triad_vs_model_median_deg : float
        Median angle between TRIAD per beacon (Sun exact, field for the rest) and the
        rotated model [deg]: the independent check.
    n_mag : int
        Beacons used (Sun valid, magnetometer finite, at or after t0).
    """

    chi_deg: float
    mag_rms_deg: float
    psi_full_deg: float
    alpha_full_deg: float
    phi_full_deg: float
    A_BI_t0: np.ndarray
    triad_vs_model_median_deg: float
    n_mag: int


def magnetometer_fit(fit, min_beacons=3):
    """Fix the Sun-line rotation of a fitted interval with its magnetometer (1-D Wahba).

    Parameters
    ----------
    fit : IntervalFit
        From :func:`aocs_lib.telemetry.fit.fit_interval`; its telemetry needs
        ``mag_body`` (any unit: only directions are used).
    min_beacons : int
        Fewer usable beacons give None.

    Returns
    -------
    MagnetometerFit or None
        None without a magnetometer or with fewer than ``min_beacons`` beacons.
    """
    from aocs_lib.physics.environment import eci_to_ecef, igrf_field_eci
    from aocs_lib.physics.rotations import angles_232
    from aocs_lib.telemetry.fit import attitude_series
    from aocs_lib.telemetry.geometry import geometry

    data, prob, x = fit.data, fit.problem, fit.result.x
    tel = data.telemetry
    if "mag_body" not in tel:
        return None
    t_all = (
        tel["time"].values - np.datetime64(data.t0.replace(tzinfo=None), "ns")
    ) / np.timedelta64(1, "s")
    use = (
        (t_all >= 0) & tel["sun_valid"].values & np.all(np.isfinite(tel["mag_body"].values), axis=1)
    )
    if use.sum() < min_beacons:
        return None
    t = t_all[use]
    geo = geometry(data.tle.lines, data.t0, t)
    B_I = igrf_field_eci(geo.r, eci_to_ecef(data.t0, t), data.t0)
    b = tel["mag_body"].values[use]
    A_fit = attitude_series(prob, x, t)
    chi, rms = sun_line_rotation(A_fit, b, B_I, geo.sun_I[0])
    R = rotation_about(geo.sun_I[0], chi)
    A_full_t0 = attitude_series(prob, x, np.zeros(1))[0] @ R
    A_BO2 = A_full_t0 @ data.A_O2I[0].T
    psi, alpha, phi = (float(np.degrees(a)) for a in angles_232(A_BO2))
    s_meas = tel["sun_body"].values[use]
    A_triad = triad(s_meas, b, geo.sun_I, B_I)
    err = np.degrees(angle_between_dcms(A_triad, A_fit @ R))
    return MagnetometerFit(
        chi_deg=float(np.degrees(chi)),
        mag_rms_deg=float(np.degrees(rms)),
        psi_full_deg=psi % 360.0,
        alpha_full_deg=alpha,
        phi_full_deg=phi % 360.0,
        A_BI_t0=A_full_t0,
        triad_vs_model_median_deg=float(np.median(err)),
        n_mag=int(use.sum()),
    )
