"""The per-scenario track: everything shared by all members, on the half-step grid.

:func:`build_track` computes, once per scenario (cached by its JSON) and on the RK4
half-step grid ``t_k = k h/2``: the orbit (Kepler + J2 or a Kepler circle, with the
scenario's ``mu_m3_s2``), the velocity relative to the atmosphere, the truth and
design fields (inertial), the reference frame ``A_RI`` with ``w_R`` and ``w_R'``, and
the density (docs/conventions.md §2.4).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

from aocs_lib.physics.control import reference_frame
from aocs_lib.physics.environment import (
    EARTH_ROTATION_RATE,
    dipole_coefficients,
    dipole_field_eci,
    eci_to_ecef,
    exponential_density,
    igrf_field_eci,
)
from aocs_lib.physics.orbit import (
    circular_orbit_state,
    frame_o1,
    kepler_j2_state,
    omega_o1,
    sgp4_track,
)
from aocs_lib.physics.spacecraft import BoxGeometry
from aocs_lib.sim.scenario import Scenario

__all__ = ["Track", "build_track"]


@dataclass(frozen=True, eq=False)
class Track:
    """Per-scenario data on the half-step grid ``t[k] = k h / 2`` (k = 0..2N).

    All vectors are in inertial axes (I) unless named otherwise.
    """

    t: np.ndarray  # (K,) [s]
    r: np.ndarray  # (K, 3) position [m]
    v: np.ndarray  # (K, 3) inertial velocity [m/s]
    v_rel: np.ndarray  # (K, 3) velocity relative to the atmosphere [m/s]
    B_truth: np.ndarray  # (K, 3) field acting on the spacecraft [T]
    B_design: np.ndarray  # (K, 3) tilted dipole [T]
    A_O1I: np.ndarray  # (K, 3, 3)
    A_RO1: np.ndarray  # (K, 3, 3)
    A_RI: np.ndarray  # (K, 3, 3)
    w_R: np.ndarray  # (K, 3) reference angular velocity, R axes [rad/s]
    w_R_dot: np.ndarray  # (K, 3) [rad/s^2]
    w_O: np.ndarray  # (K, 3) O1 angular velocity, O1 axes [rad/s]
    rho: np.ndarray  # (K,) nominal density [kg/m^3]
    faces_n: np.ndarray  # (6, 3)
    faces_area: np.ndarray  # (6,)
    faces_rc: np.ndarray  # (6, 3)


def _scenario_key(scn: Scenario):
    return scn.to_json()


@functools.lru_cache(maxsize=8)
def _build_track_cached(key: str) -> Track:
    return _build_track(Scenario(**json.loads(key)))


def build_track(scn: Scenario) -> Track:
    """Everything shared by all members, computed once per scenario (cached)."""
    return _build_track_cached(_scenario_key(scn))


def _build_track(scn: Scenario) -> Track:
    h = scn.step_s
    t = 0.5 * h * np.arange(2 * scn.n_steps + 1)
    inc, raan, u0 = np.radians([scn.inclination_deg, scn.raan_deg, scn.u0_deg])
    mu = scn.mu_m3_s2
    r0, v0 = circular_orbit_state([0.0], scn.radius_m, inc, raan, u0, mu=mu)
    if scn.tle:  # the real orbit: SGP4 of the scenario's TLE (docs/orbit.md)
        r, v, a = sgp4_track(scn.tle, scn.epoch, t)
    elif scn.j2 and scn.eps_j2_m5_s2 > 0:
        r, v, a = kepler_j2_state(t, r0[0], v0[0], scn.eps_j2_m5_s2, mu=mu)
    else:
        r, v = circular_orbit_state(t, scn.radius_m, inc, raan, u0, mu=mu)
        a = -mu * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3
    A_O1I = frame_o1(r, v)
    w_O = omega_o1(r, v, a)
    w_O_dot = np.gradient(w_O, t, axis=0, edge_order=2)
    n = scn.orbital_rate
    A_RO1, w_R, w_R_dot = reference_frame(scn.reference_coeffs, n * t, n, w_O, w_O_dot)
    A_RI = A_RO1 @ A_O1I
    A_EI = eci_to_ecef(scn.epoch, t)
    coeffs = dipole_coefficients(scn.epoch)
    B_design = dipole_field_eci(r, A_EI, coeffs)
    if scn.truth_field == "igrf":
        B_truth = igrf_field_eci(r, A_EI, scn.epoch, max_degree=int(scn.igrf_degree))
    else:
        B_truth = B_design
    if scn.corotating_atmosphere:
        v_rel = v - np.cross([0.0, 0.0, EARTH_ROTATION_RATE], r)
    else:
        v_rel = v.copy()
    if scn.density_model == "constant":
        rho = np.full(t.shape, scn.density_kg_m3)
    else:
        alt = np.linalg.norm(r, axis=-1) - scn.earth_radius_m
        rho = exponential_density(
            alt, scn.density_kg_m3, 1e3 * scn.altitude_km, 1e3 * scn.scale_height_km
        )
    faces = BoxGeometry(scn.size_m, scn.com_offset_m).faces()
    c = lambda x: np.ascontiguousarray(x, dtype=np.float64)  # noqa: E731
    return Track(
        t=c(t),
        r=c(r),
        v=c(v),
        v_rel=c(v_rel),
        B_truth=c(B_truth),
        B_design=c(B_design),
        A_O1I=c(A_O1I),
        A_RO1=c(A_RO1),
        A_RI=c(A_RI),
        w_R=c(w_R),
        w_R_dot=c(w_R_dot),
        w_O=c(w_O),
        rho=c(rho),
        faces_n=c(faces.normals),
        faces_area=c(faces.areas_m2),
        # -1: the opposite torque (P1's printed sign), by mirroring each face's moment arm
        faces_rc=c(scn.aero_torque_sign * faces.centres_m),
    )
