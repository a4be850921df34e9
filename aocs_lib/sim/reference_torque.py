"""The torque that flies a scenario's reference motion exactly, and P1 eq. (16)'s Phi.

No ODE: the torque follows from the reference frame's own motion
(:mod:`aocs_lib.physics.reference`) on a time grid sampled from the simulator's track
(:func:`aocs_lib.sim.track.build_track`: Kepler + J2 orbit, tilted dipole rotating with
the Earth), so the design sees exactly the orbit and design field the simulation uses.

References
----------
P1: Drobysheva & Tkachev (2025), §8, eqs. (15)-(16); docs/conventions.md §2.2-2.3.
"""

from __future__ import annotations

import numpy as np

from aocs_lib.physics.reference import (
    field_aligned_torque_max,
    reference_control_torque,
    reference_frame_231,
    to_reference_axes,
)
from aocs_lib.physics.torques import aerodynamic_torque, gravity_gradient_torque
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.track import build_track

__all__ = ["reference_objective", "reference_torque"]


def _design_grid(scn: Scenario, n_grid: int, n_orbits: float):
    """Shared orbit, field and orbital-frame data on ``n_grid`` times over ``n_orbits``,
    taken from the simulator's own track (vectors in O1 axes)."""
    track = build_track(
        scn.replace(duration_orbits=n_orbits, reference="zero", settle_s=0.0, settle_orbits=0.0)
    )
    K = track.t.size
    w_O_dot = np.gradient(track.w_O, track.t, axis=0, edge_order=2)
    idx = np.unique(np.round(np.linspace(0, K - 1, int(n_grid))).astype(int))
    A = track.A_O1I[idx]
    o1 = lambda x: np.einsum("nij,nj->ni", A, x[idx])  # noqa: E731  inertial -> O1
    return {
        "t": track.t[idx],
        "r_O": o1(track.r),
        "v_rel_O": o1(track.v_rel),
        "B_O": o1(track.B_design),
        "w_O": track.w_O[idx],
        "w_O_dot": w_O_dot[idx],
        "rho": track.rho[idx],
        "faces": (track.faces_n, track.faces_area, track.faces_rc),
    }


def reference_torque(coeffs_deg, scenario: Scenario, n_grid: int = 720, n_orbits: float = 1.0):
    """Control torque that keeps the body exactly on the reference, and the field direction.

    ``M_ctrl = w_R x J w_R + J w_R' - M_grav(J) - M_aero(rho0)`` in R axes
    (:func:`aocs_lib.physics.reference.reference_control_torque`), the reference of each
    coefficient set from :func:`aocs_lib.physics.reference.reference_frame_231`.

    Parameters
    ----------
    coeffs_deg : (P, 12) or (12,) array
        P1 eq. (15) coefficients ``a1..a4, b1..b4, g1..g4`` [deg].
    scenario : Scenario
        Orbit, inertia, geometry, density and torque switches (``gravity_gradient``,
        ``aerodynamic``); the field is always the design field (tilted dipole).
    n_grid : int
        Number of times on ``[0, n_orbits T_orb]`` (both ends included).
    n_orbits : float
        Length of the grid in orbital periods (P1: 1).

    Returns
    -------
    t : (n,) array [s]
    M_ctrl : (P, n, 3) array [N m], R axes
    B_hat : (P, n, 3) array [1], design-field direction in R axes

    References
    ----------
    P1 §8 (reference-motion control law), docs/conventions.md §2.2-2.3.
    """
    c = np.atleast_2d(np.asarray(coeffs_deg, dtype=float))
    if c.shape[-1] != 12:
        raise ValueError(f"coeffs_deg has shape {c.shape}; expected (n_particles, 12)")
    g = _design_grid(scenario, n_grid, n_orbits)
    n = scenario.orbital_rate
    C, w_R, w_R_dot = reference_frame_231(
        np.radians(c).reshape(-1, 3, 4), n * g["t"], n, g["w_O"], g["w_O_dot"]
    )
    J = scenario.inertia
    M_grav = M_aero = 0.0
    if scenario.gravity_gradient:
        M_grav = gravity_gradient_torque(to_reference_axes(C, g["r_O"]), J)
    if scenario.aerodynamic:
        fn, fa, frc = g["faces"]
        M_aero = aerodynamic_torque(
            to_reference_axes(C, g["v_rel_O"]),
            g["rho"],
            fn,
            fa,
            frc,
            scenario.specular_fraction,
            scenario.reemission_speed_ratio,
        )
    M = reference_control_torque(w_R, w_R_dot, J, M_grav, M_aero)
    B = to_reference_axes(C, g["B_O"])
    B_hat = B / np.linalg.norm(B, axis=-1, keepdims=True)
    return g["t"], M, B_hat


def reference_objective(coeffs_deg, scenario: Scenario, n_grid: int = 720, n_orbits: float = 1.0):
    """P1 eq. (16): ``Phi = max_t |B_hat_R(t) . M_ctrl(t)|`` for each coefficient set
    (:func:`aocs_lib.physics.reference.field_aligned_torque_max`).

    Parameters
    ----------
    coeffs_deg : (n_particles, 12) array [deg]
    scenario : Scenario
    n_grid, n_orbits : see :func:`reference_torque`.  The default grid (720 points
        per orbit, 8 s apart) resolves the twice-per-orbit harmonics and the
        field's variation; Phi changes by < 0.1 % against 4x finer (tests).

    Returns
    -------
    (n_particles,) array [N m]
    """
    _, M, B_hat = reference_torque(coeffs_deg, scenario, n_grid, n_orbits)
    return field_aligned_torque_max(M, B_hat)
