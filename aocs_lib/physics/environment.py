"""The spacecraft's environment: time, Earth rotation, geomagnetic field, density, Sun.

Everything astronomical goes through skyfield with the files shipped by
skyfield-data (de421.bsp) and skyfield's built-in time scale, so nothing is
downloaded.  The geomagnetic field comes from ppigrf's IGRF-14 coefficients.

Frames: I is GCRS (~J2000); E is ITRS (Earth-fixed).  Field vectors are
returned in I [T].
"""

from __future__ import annotations

import datetime as _dt
import functools
import warnings

import numpy as np

__all__ = [
    "timescale",
    "ephemeris",
    "skyfield_times",
    "eci_to_ecef",
    "sun_position_eci",
    "sun_direction_eci",
    "dipole_coefficients",
    "dipole_field_eci",
    "igrf_field_eci",
    "exponential_density",
    "R_IGRF",
]

R_IGRF = 6371.2e3  # IGRF reference radius [m]


@functools.lru_cache(maxsize=1)
def _loader():
    from skyfield.api import Loader
    from skyfield_data import get_skyfield_data_path

    with warnings.catch_warnings():
        # skyfield-data warns that its Earth-orientation file has expired; we use
        # skyfield's built-in UT1 table instead, and de421 does not expire.
        warnings.simplefilter("ignore", RuntimeWarning)
        path = get_skyfield_data_path()
    return Loader(path, verbose=False)


@functools.lru_cache(maxsize=1)
def timescale():
    """skyfield ``Timescale`` from skyfield's built-in leap-second and Delta-T tables."""
    return _loader().timescale(builtin=True)


@functools.lru_cache(maxsize=1)
def ephemeris():
    """JPL DE421 from skyfield-data (offline)."""
    return _loader()("de421.bsp")


def _as_utc(epoch):
    if isinstance(epoch, str):
        epoch = _dt.datetime.fromisoformat(epoch.replace("Z", "+00:00"))
    if epoch.tzinfo is None:
        raise ValueError(f"epoch {epoch!r} has no time zone; give UTC, e.g. '2024-01-01T00:00:00Z'")
    return epoch.astimezone(_dt.timezone.utc)


def skyfield_times(epoch, t):
    """skyfield ``Time`` array for ``epoch`` (UTC datetime or ISO string) + ``t`` [s]."""
    epoch = _as_utc(epoch)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    ts = timescale()
    sec = epoch.second + epoch.microsecond * 1e-6 + t
    return ts.utc(epoch.year, epoch.month, epoch.day, epoch.hour, epoch.minute, sec)


EARTH_ROTATION_RATE = 7.292115146706979e-5  # [rad/s] relative to the precessing equinox


def eci_to_ecef(epoch, t, node_spacing_s=3600.0):
    """Rotation matrices ``A_EI`` from GCRS to ITRS at ``epoch + t``, shape (n, 3, 3).

    skyfield's ``itrs.rotation_at`` (precession, nutation, Earth rotation angle)
    is evaluated on nodes every ``node_spacing_s``; between nodes the rotation is
    carried on about the Earth's axis, ``A(t) = R3(w_E (t - t_k)) A(t_k)``.  The
    precession-nutation change within an hour is below 1e-8 rad, and skyfield is
    about 100x slower per call than this (it would dominate a scenario build).
    """
    from skyfield.framelib import itrs

    from aocs_lib.physics.rotations import R3

    t = np.atleast_1d(np.asarray(t, dtype=float))
    k = np.floor((t - t.min()) / node_spacing_s).astype(int)
    t_nodes = t.min() + node_spacing_s * np.arange(k.max() + 1)
    R = np.asarray(itrs.rotation_at(skyfield_times(epoch, t_nodes)))
    R = np.moveaxis(R, -1, 0) if R.ndim == 3 else R[None]
    return R3(EARTH_ROTATION_RATE * (t - t_nodes[k])) @ R[k]


def sun_position_eci(epoch, t):
    """Geocentric Sun position in GCRS [m], shape (n, 3), from DE421."""
    eph = ephemeris()
    pos = (eph["sun"] - eph["earth"]).at(skyfield_times(epoch, t)).position.m
    return np.atleast_2d(pos.T)


def sun_direction_eci(epoch, t, r_sat=None):
    """Unit vector to the Sun in GCRS, shape (n, 3).

    Parameters
    ----------
    r_sat : (n, 3) array, optional
        Spacecraft position [m]; if given, the direction is from the spacecraft
        (parallax ~ 4e-5 rad at LEO).
    """
    s = sun_position_eci(epoch, t)
    if r_sat is not None:
        s = s - np.asarray(r_sat, dtype=float)
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def dipole_coefficients(epoch):
    """IGRF-14 degree-1 Gauss coefficients ``(g10, g11, h11)`` [T] at ``epoch``.

    Linear interpolation in time of ppigrf's IGRF-14 coefficient file.
    """
    import pandas as pd
    import ppigrf

    g, h = ppigrf.ppigrf.read_shc(ppigrf.ppigrf.shc_fn_igrf14)
    date = pd.Timestamp(_as_utc(epoch).replace(tzinfo=None))
    idx = g.index.union([date])
    g = g.reindex(idx).interpolate(method="time").loc[date]
    h = h.reindex(idx).interpolate(method="time").loc[date]
    return float(g[(1, 0)]) * 1e-9, float(g[(1, 1)]) * 1e-9, float(h[(1, 1)]) * 1e-9


def dipole_field_eci(r_eci, A_EI, coeffs):
    """Tilted-dipole field (IGRF degree 1) in inertial axes [T].

    ``B_E = (a/r)^3 [3 (g . r_hat) r_hat - g]`` with ``g = (g11, h11, g10)`` in
    Earth-fixed axes and ``a`` = 6371.2 km; the dipole rotates with the Earth
    through ``A_EI``.

    Parameters
    ----------
    r_eci : (n, 3) array
        Position in I [m].
    A_EI : (n, 3, 3) array
        Rotation I -> E at the same times.
    coeffs : (g10, g11, h11) [T]
    """
    g10, g11, h11 = coeffs
    gvec = np.array([g11, h11, g10])
    r_e = np.einsum("nij,nj->ni", A_EI, r_eci)
    rn = np.linalg.norm(r_e, axis=-1, keepdims=True)
    rh = r_e / rn
    b_e = (R_IGRF / rn) ** 3 * (3 * (rh @ gvec)[:, None] * rh - gvec)
    return np.einsum("nji,nj->ni", A_EI, b_e)


def igrf_field_eci(r_eci, A_EI, epoch, max_degree=13):
    """IGRF-14 field (ppigrf, geocentric) in inertial axes [T].

    Parameters
    ----------
    r_eci : (n, 3) array
        Position in I [m].
    A_EI : (n, 3, 3) array
        Rotation I -> E at the same times.
    epoch : datetime or str
        Date of the coefficients (secular variation over a day is negligible).
    max_degree : int
        Truncation degree (13 = full IGRF).
    """
    import ppigrf

    r_e = np.einsum("nij,nj->ni", A_EI, r_eci)
    rn = np.linalg.norm(r_e, axis=-1)
    theta = np.arccos(np.clip(r_e[:, 2] / rn, -1, 1))
    phi = np.arctan2(r_e[:, 1], r_e[:, 0])
    date = _as_utc(epoch).replace(tzinfo=None)
    br, bth, bph = ppigrf.igrf_gc(
        rn / 1e3,
        np.degrees(theta),
        np.degrees(phi),
        date,
        coeff_fn=ppigrf.ppigrf.shc_fn_igrf14,
        max_degree=max_degree,
    )
    br, bth, bph = br[0], bth[0], bph[0]
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    e_r = np.stack([st * cp, st * sp, ct], axis=-1)
    e_th = np.stack([ct * cp, ct * sp, -st], axis=-1)
    e_ph = np.stack([-sp, cp, np.zeros_like(sp)], axis=-1)
    b_e = (br[:, None] * e_r + bth[:, None] * e_th + bph[:, None] * e_ph) * 1e-9
    return np.einsum("nji,nj->ni", A_EI, b_e)


def exponential_density(altitude_m, rho0, h0_m, scale_height_m):
    """Exponential atmosphere ``rho = rho0 exp(-(h - h0)/H)`` [kg/m^3]."""
    return rho0 * np.exp(-(np.asarray(altitude_m, dtype=float) - h0_m) / scale_height_m)
