"""Orbit, Sun and the O2 frame at measurement times (docs/conventions.md §4 step 3)."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from aocs_lib.physics.environment import sun_direction_eci, sun_position_eci
from aocs_lib.physics.orbit import R_EARTH, frame_o2, orbital_rate, sgp4_state

__all__ = ["Geometry", "geometry", "in_eclipse", "utc_datetimes"]


def utc_datetimes(epoch, t_s):
    """``epoch + t_s`` as a list of tz-aware UTC datetimes."""
    return [epoch + _dt.timedelta(seconds=float(x)) for x in np.atleast_1d(t_s)]


def in_eclipse(r, sun_pos):
    """Cylindrical Earth shadow: behind the Earth and within one Earth radius of the axis."""
    s = sun_pos / np.linalg.norm(sun_pos, axis=-1, keepdims=True)
    along = np.sum(r * s, axis=-1)
    perp = np.linalg.norm(r - along[:, None] * s, axis=-1)
    return (along < 0) & (perp < R_EARTH)


@dataclass(frozen=True)
class Geometry:
    """Everything the attitude models need at the measurement times.

    Attributes
    ----------
    epoch : datetime           UTC of ``t = 0``
    t : (N,) array             seconds since epoch
    r, v : (N, 3)              GCRS position [m] / velocity [m/s] (SGP4)
    sun_I : (N, 3)             unit Sun direction from the spacecraft, GCRS
    A_O2I : (N, 3, 3)          O2 frame (rows Xo, Yo, Zo in GCRS)
    eclipse : (N,) bool
    orbital_rate : (N,)        sqrt(mu/r^3) [rad/s]
    """

    epoch: _dt.datetime
    t: np.ndarray
    r: np.ndarray
    v: np.ndarray
    sun_I: np.ndarray
    A_O2I: np.ndarray
    eclipse: np.ndarray
    orbital_rate: np.ndarray

    @property
    def sun_O2(self):
        """Sun direction in O2 axes, (N, 3)."""
        return np.einsum("nij,nj->ni", self.A_O2I, self.sun_I)


def geometry(tle_lines, epoch, t_s):
    """SGP4 orbit, DE421 Sun and O2 frame at ``epoch + t_s``.

    Parameters
    ----------
    tle_lines : (str, str)
    epoch : datetime (UTC)
    t_s : (N,) array [s]
    """
    t_s = np.atleast_1d(np.asarray(t_s, dtype=float))
    r, v = sgp4_state(tle_lines, utc_datetimes(epoch, t_s))
    sun_pos = sun_position_eci(epoch, t_s)
    sun_I = sun_direction_eci(epoch, t_s, r_sat=r)
    return Geometry(
        epoch,
        t_s,
        r,
        v,
        sun_I,
        frame_o2(r, v),
        in_eclipse(r, sun_pos),
        orbital_rate(np.linalg.norm(r, axis=1)),
    )
