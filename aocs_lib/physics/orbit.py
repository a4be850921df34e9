"""Orbits and orbital frames: circular Kepler, Kepler + J2, SGP4 (skyfield).

A TLE gives the truth track by SGP4 (:func:`sgp4_track`) and the mean circular orbit a
design assumes (:func:`tle_circular_elements`); docs/orbit.md.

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
import functools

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
    "sgp4_track",
    "tle_circular_elements",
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


def _earth_satellite(tle_lines):
    from skyfield.api import EarthSatellite

    from aocs_lib.physics.environment import timescale

    return EarthSatellite(tle_lines[0], tle_lines[1], None, timescale())


def _sgp4_gcrs(sat, epoch, t):
    """GCRS position [m] and velocity [m/s] of ``sat`` at ``epoch + t``; an SGP4 failure
    (decayed orbit, eccentricity out of range) raises naming the time."""
    from aocs_lib.physics.environment import skyfield_times

    t = np.atleast_1d(np.asarray(t, dtype=float))
    geo = sat.at(skyfield_times(epoch, t))
    r = np.atleast_2d(geo.position.m.T)
    v = np.atleast_2d(geo.velocity.m_per_s.T)
    bad = ~(np.isfinite(r).all(axis=-1) & np.isfinite(v).all(axis=-1))
    if bad.any():
        k = int(np.argmax(bad))
        msg = geo.message[k] if isinstance(geo.message, list) else geo.message
        raise ValueError(
            f"SGP4 fails {t[k]:.0f} s after {epoch} (the TLE's epoch is "
            f"{sat.epoch.utc_iso()}): {msg}"
        )
    return r, v


def sgp4_track(tle_lines, epoch, t):
    """The truth orbit of a TLE: SGP4 position, velocity and acceleration in GCRS.

    skyfield's ``EarthSatellite`` (SGP4 with WGS-72 constants: the zonal harmonics J2,
    J3, J4, the TLE's drag term ``B*``, its mean elements with their eccentricity; the
    scenario's altitude range keeps it near-Earth, periods under 225 min) gives the TEME state,
    turned to GCRS by skyfield's ``TEME.rotation_at`` (precession, nutation and the
    equation of the equinoxes: ``r_I = R(t)^T r_TEME``, ``v_I = R(t)^T v_TEME``; the
    rotation's own rate, about 1e-11 rad/s, is left out of ``v``, 1e-4 m/s). The
    acceleration is the derivative of the velocity on the grid,
    ``a = dv/dt`` (second-order central differences, ``numpy.gradient``), so that the
    orbital frame's angular velocity (:func:`omega_o1`) is that of this very track.

    Parameters
    ----------
    tle_lines : (str, str)
        The two TLE lines (validated by the caller:
        :func:`aocs_lib.physics.tle.validate_tle_lines`).
    epoch : str or datetime
        UTC of ``t = 0`` (ISO string or tz-aware datetime).
    t : (n,) array
        Increasing times since ``epoch`` [s], ``n >= 3``.

    Returns
    -------
    r, v, a : (n, 3) arrays
        Position [m], velocity [m/s], acceleration [m/s^2] in GCRS.

    Raises
    ------
    ValueError
        SGP4 fails at one of the times (the message names it and SGP4's reason).
    """
    t = np.asarray(t, dtype=float)
    r, v = _sgp4_gcrs(_earth_satellite(tle_lines), epoch, t)
    a = np.gradient(v, t, axis=0, edge_order=2)
    return r, v, a


#: samples of the orbit over which :func:`tle_circular_elements` averages the plane
PLANE_SAMPLES = 360


def tle_circular_elements(tle_lines, epoch, mu=MU_EARTH, earth_radius_m=R_EARTH) -> dict:
    """The mean circular orbit a TLE implies at ``epoch``: what a design assumes.

    * radius from the mean motion of the argument of latitude,
      ``n = dM/dt + domega/dt`` (SGP4's secular rates at the TLE's epoch, ``mdot`` and
      ``argpdot``): ``a = (mu / n^2)^(1/3)``, so that the design's orbital rate
      ``sqrt(mu / a^3)`` is the rate at which the orbital frame turns on average (the
      nodal period); ``altitude = a - earth_radius_m``. For BugSat-1 (97.9 deg) this
      ``n`` is 6e-4 below the TLE's (Kozai) mean motion, 3 km of altitude
      (docs/orbit.md);
    * inclination and RAAN of the mean orbit normal ``h = mean(r x v / |r x v|)`` over
      one mean period centred on ``epoch`` (:data:`PLANE_SAMPLES` SGP4 samples in GCRS;
      the average removes J2's short-period wobble of the osculating plane):
      ``i = arccos(h_z)``, ``Omega = atan2(h_x, -h_y)``;
    * argument of latitude ``u0``: the angle in that plane from the ascending node
      ``(cos Omega, sin Omega, 0)`` to the SGP4 position at ``epoch``.

    Parameters
    ----------
    tle_lines : (str, str)
    epoch : str or datetime
        UTC of ``t = 0``.
    mu, earth_radius_m : float
        The scenario's gravitational parameter [m^3/s^2] and Earth radius [m].

    Returns
    -------
    dict
        ``altitude_km`` [km], ``inclination_deg``, ``raan_deg`` (in [0, 360)),
        ``u0_deg`` (in [0, 360)) [deg].
    """
    keys = ("altitude_km", "inclination_deg", "raan_deg", "u0_deg")
    values = _tle_circle(tuple(tle_lines), epoch, float(mu), float(earth_radius_m))
    return dict(zip(keys, values, strict=True))


@functools.lru_cache(maxsize=64)
def _tle_circle(tle_lines, epoch, mu, earth_radius_m) -> tuple:
    """:func:`tle_circular_elements` as a tuple, cached (a scenario is validated again at
    each ``replace``)."""
    sat = _earth_satellite(tle_lines)
    n = (sat.model.mdot + sat.model.argpdot) / 60.0  # [rad/min] -> [rad/s]
    radius = (mu / n**2) ** (1.0 / 3.0)
    period = 2.0 * np.pi / n
    t = period * (np.arange(PLANE_SAMPLES) / PLANE_SAMPLES - 0.5)
    r, v = _sgp4_gcrs(sat, epoch, np.concatenate([[0.0], t]))
    h = _unit(np.cross(r[1:], v[1:])).mean(axis=0)
    h = h / np.linalg.norm(h)
    inc = np.arccos(np.clip(h[2], -1.0, 1.0))
    raan = np.arctan2(h[0], -h[1])
    node = np.array([np.cos(raan), np.sin(raan), 0.0])
    q = np.cross(h, node)
    u0 = np.arctan2(r[0] @ q, r[0] @ node)
    return (
        float((radius - earth_radius_m) / 1e3),
        float(np.degrees(inc)),
        float(np.degrees(raan) % 360.0),
        float(np.degrees(u0) % 360.0),
    )
