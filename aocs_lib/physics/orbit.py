"""Orbits and orbital frames: circular Kepler, Kepler + J2, SGP4 (skyfield).

Positions are in the inertial frame I (GCRS ~ J2000) [m], velocities [m/s],
time ``t`` in seconds since the scenario epoch.

Orbital frames
--------------
* **O1** (P1): ``X3`` along the radius vector, ``X2`` along the orbit normal
  ``r x v``, ``X1 = X2 x X3`` (close to the velocity).
* **O2** (P2): ``Xo`` along the radius vector, ``Zo`` along the orbit normal,
  ``Yo = Zo x Xo``.

Both are returned as DCMs ``A_OI`` (rows are the frame's axes in I).
"""

from __future__ import annotations

import datetime as _dt

import numpy as np
from scipy.integrate import solve_ivp

from aocs_lib.physics.rotations import unit as _unit

__all__ = [
    "MU_EARTH",
    "R_EARTH",
    "EPS_J2_EARTH",
    "J2_EARTH",
    "circular_orbit_state",
    "kepler_j2_state",
    "j2_acceleration",
    "frame_o1",
    "frame_o2",
    "omega_o1",
    "orbital_rate",
    "sgp4_state",
]

MU_EARTH = 3.986004418e14  # [m^3/s^2], EGM96 / WGS-84
R_EARTH = 6378137.0  # [m], WGS-84 equatorial radius
J2_EARTH = 1.08262668e-3  # [1], EGM96 second zonal harmonic
#: the J2 parameter of the equations of motion, ``3/2 J2 mu R^2`` [m^5/s^2]
EPS_J2_EARTH = 1.5 * J2_EARTH * MU_EARTH * R_EARTH**2


def orbital_rate(radius_m, mu=MU_EARTH):
    """Circular orbital angular rate ``sqrt(mu / r^3)`` [rad/s] (``mu`` [m^3/s^2])."""
    return np.sqrt(mu / np.asarray(radius_m, dtype=float) ** 3)


def circular_orbit_state(t, radius_m, inclination, raan, u0=0.0, mu=MU_EARTH):
    """Position and velocity on a circular Kepler orbit.

    Parameters
    ----------
    t : (n,) array
        Time since epoch [s].
    radius_m : float
        Orbit radius [m].
    inclination, raan, u0 : float
        Inclination, right ascension of the ascending node, argument of latitude
        at ``t = 0`` [rad].
    mu : float
        Gravitational parameter [m^3/s^2] (default: the Earth's).

    Returns
    -------
    r, v : (n, 3) arrays
        Inertial position [m] and velocity [m/s].
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    n = orbital_rate(radius_m, mu)
    u = u0 + n * t
    # perifocal-like in-plane basis: node line and its in-plane normal
    cO, sO, ci, si = np.cos(raan), np.sin(raan), np.cos(inclination), np.sin(inclination)
    p_hat = np.array([cO, sO, 0.0])
    q_hat = np.array([-sO * ci, cO * ci, si])
    cu, su = np.cos(u)[:, None], np.sin(u)[:, None]
    r = radius_m * (cu * p_hat + su * q_hat)
    v = radius_m * n * (-su * p_hat + cu * q_hat)
    return r, v


def j2_acceleration(r, eps_j2):
    """J2 perturbing acceleration.

    ``a = -eps_j2 / r^5 * [ (1 - 5 z^2/r^2) x, (1 - 5 z^2/r^2) y, (3 - 5 z^2/r^2) z ]``
    with ``eps_j2 = 3/2 J2 mu R^2`` [m^5/s^2] (P1 table 2: 2.63326922072e25).

    Parameters
    ----------
    r : (..., 3) array
        Inertial position [m].
    eps_j2 : float
        ``3/2 J2 mu R^2`` [m^5/s^2].

    Returns
    -------
    (..., 3) array [m/s^2]
    """
    r = np.asarray(r, dtype=float)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    z2 = (r[..., 2:3] / rn) ** 2
    k = -eps_j2 / rn**5
    return k * np.concatenate(
        [(1 - 5 * z2) * r[..., 0:1], (1 - 5 * z2) * r[..., 1:2], (3 - 5 * z2) * r[..., 2:3]],
        axis=-1,
    )


def kepler_j2_state(t, r0, v0, eps_j2, rtol=1e-12, atol=1e-6, mu=MU_EARTH):
    """Integrate the two-body + J2 problem once on the grid ``t``.

    Parameters
    ----------
    t : (n,) array
        Increasing times since epoch [s], ``t[0]`` the time of ``r0, v0``.
    r0, v0 : (3,) arrays
        Initial inertial state [m], [m/s].
    eps_j2 : float
        ``3/2 J2 mu R^2`` [m^5/s^2]; 0 gives the Kepler orbit.
    mu : float
        Gravitational parameter of the central term [m^3/s^2] (default: the Earth's).

    Returns
    -------
    r, v, a : (n, 3) arrays
        Position [m], velocity [m/s] and total acceleration [m/s^2].
    """
    t = np.asarray(t, dtype=float)

    def rhs(_, y):
        r = y[:3]
        acc = -mu * r / np.linalg.norm(r) ** 3 + j2_acceleration(r, eps_j2)
        return np.concatenate([y[3:], acc])

    sol = solve_ivp(
        rhs,
        (t[0], t[-1]),
        np.concatenate([r0, v0]),
        method="DOP853",
        t_eval=t,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:  # pragma: no cover - DOP853 on a smooth problem
        raise RuntimeError(f"orbit integration failed: {sol.message}")
    r, v = sol.y[:3].T, sol.y[3:].T
    a = -mu * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3 + j2_acceleration(r, eps_j2)
    return r, v, a


def frame_o1(r, v):
    """DCM ``A_O1,I`` of P1's orbital frame (rows X1, X2, X3 in inertial axes).

    ``X3 = r/|r|``, ``X2 = (r x v)/|r x v|``, ``X1 = X2 x X3``.
    """
    x3 = _unit(np.asarray(r, dtype=float))
    x2 = _unit(np.cross(r, v))
    x1 = np.cross(x2, x3)
    return np.stack([x1, x2, x3], axis=-2)


def frame_o2(r, v):
    """DCM ``A_O2,I`` of P2's orbital frame (rows Xo, Yo, Zo in inertial axes).

    ``Xo = r/|r|``, ``Zo = (r x v)/|r x v|``, ``Yo = Zo x Xo``.
    """
    xo = _unit(np.asarray(r, dtype=float))
    zo = _unit(np.cross(r, v))
    yo = np.cross(zo, xo)
    return np.stack([xo, yo, zo], axis=-2)


def omega_o1(r, v, a):
    """Absolute angular velocity of O1, in O1 axes [rad/s].

    For axes ``(e1, e2, e3) = (X2 x X3, h/|h|, r/|r|)``:
    ``omega = (0, |h|/r^2, r (a . e2)/|h|)``, ``h = r x v``.  For a Kepler circle
    this is ``(0, omega_orb, 0)``.

    Parameters
    ----------
    r, v, a : (..., 3) arrays
        Inertial position [m], velocity [m/s], acceleration [m/s^2].
    """
    r = np.asarray(r, dtype=float)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=-1)
    rn = np.linalg.norm(r, axis=-1)
    e2 = h / hn[..., None]
    w2 = hn / rn**2
    w3 = rn * np.sum(np.asarray(a) * e2, axis=-1) / hn
    return np.stack([np.zeros_like(w2), w2, w3], axis=-1)


def sgp4_state(tle_lines, times_utc):
    """SGP4 position and velocity from a TLE, via skyfield.

    Parameters
    ----------
    tle_lines : (str, str)
        The two TLE lines.
    times_utc : sequence of datetime (tz-aware UTC) or a skyfield ``Time``.

    Returns
    -------
    r, v : (n, 3) arrays
        GCRS position [m] and velocity [m/s].
    """
    from skyfield.api import EarthSatellite

    from aocs_lib.physics.environment import timescale

    ts = timescale()
    sat = EarthSatellite(tle_lines[0], tle_lines[1], "sat", ts)
    if (
        isinstance(times_utc, (list, tuple, np.ndarray))
        and len(times_utc)
        and isinstance(times_utc[0], _dt.datetime)
    ):
        times = ts.from_datetimes(list(times_utc))
    else:
        times = times_utc
    geo = sat.at(times)
    r = np.atleast_2d(geo.position.m.T)
    v = np.atleast_2d(geo.velocity.m_per_s.T)
    return r, v
