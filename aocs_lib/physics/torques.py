"""External torques on the spacecraft, body axes, plain NumPy (the reference physics).

The compiled kernel in :mod:`aocs_lib.simulate` re-implements these formulas
in scalar form; ``tests/test_simulate.py`` checks it against this module.
"""

from __future__ import annotations

import numpy as np

from aocs_lib.physics.orbit import MU_EARTH

__all__ = [
    "aerodynamic_force_torque",
    "aerodynamic_torque",
    "gravity_gradient_torque",
    "magnetic_torque",
    "noise_realisation",
]


def gravity_gradient_torque(r_body, J, mu=MU_EARTH):
    """Gravity-gradient torque ``M = 3 mu / r^5 (r x J r)``.

    Parameters
    ----------
    r_body : (..., 3) array
        Position of the spacecraft in body axes [m].
    J : (..., 3, 3) array
        Inertia tensor [kg m^2].

    Returns
    -------
    (..., 3) array
        Gravity-gradient torque [N m].

    References
    ----------
    P1 eq. (1); Wertz (1978) §17.2.
    """
    r = np.asarray(r_body, dtype=float)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    Jr = np.einsum("...ij,...j->...i", J, r)
    return 3.0 * mu / rn**5 * np.cross(r, Jr)


def aerodynamic_force_torque(v_rel_body, rho, normals, areas, centres, eps, v_ratio):
    """Free-molecular force and torque on flat faces (P1 eqs. 18-19, physical signs).

    For each face with outward normal ``n``, area ``sigma`` and centre ``r_c``
    (relative to the CoM), lit by the flow when ``e . n > 0`` where ``e`` is the
    unit velocity of the spacecraft relative to the atmosphere:

    ``F = -rho V^2 sigma (e.n) [ (1-eps) e + 2 eps (e.n) n + (1-eps) (v/V) n ]``,
    ``M = sum r_c x F``.

    P1 prints the torque with the opposite sign (its ``n`` behaves as an inward
    normal with the incident-flow direction); this form is weathervane-stable
    for a CoM ahead of the centre of pressure (test in ``tests/test_torques.py``).

    Parameters
    ----------
    v_rel_body : (..., 3) array
        Velocity of the spacecraft relative to the atmosphere, body axes [m/s].
    rho : array_like
        Density [kg/m^3].
    normals, centres : (F, 3) arrays; areas : (F,) array [m^2]
    eps : float
        Specular fraction (P1: 0.1).
    v_ratio : float
        Re-emission speed over incident speed ``v/V0`` (P1: 0.1).

    Returns
    -------
    F, M : (..., 3) arrays [N], [N m]
    """
    v = np.asarray(v_rel_body, dtype=float)
    V = np.linalg.norm(v, axis=-1, keepdims=True)
    e = v / V
    en = e @ np.asarray(normals).T  # (..., F)
    lit = np.maximum(en, 0.0)
    rho = np.asarray(rho, dtype=float)[..., None, None]
    bracket = (
        (1 - eps) * e[..., None, :]
        + 2 * eps * en[..., :, None] * normals
        + (1 - eps) * v_ratio * normals
    )
    Ff = -rho * (V**2)[..., None] * (areas * lit)[..., :, None] * bracket
    return Ff.sum(axis=-2), np.cross(centres, Ff).sum(axis=-2)


def aerodynamic_torque(v_rel_body, rho, normals, areas, centres, eps, v_ratio):
    """Aerodynamic torque [N m]; see :func:`aerodynamic_force_torque`."""
    return aerodynamic_force_torque(v_rel_body, rho, normals, areas, centres, eps, v_ratio)[1]


def magnetic_torque(m, B_body):
    """Torque of a magnetic dipole ``m`` [A m^2] in a field ``B`` [T]: ``M = m x B`` [N m]."""
    return np.cross(m, B_body)


def noise_realisation(seed, realisation, n_hold, fraction, residual_A_m2):
    """One realisation of the random inputs: residual dipole and held torque factors.

    The residual dipole has components ``U(-d, d)`` [A m^2], constant over the run;
    the random torque is ``M_dist = u_k |M_grav(t)|`` on hold interval ``k`` with
    ``u_k ~ U(-f, f)`` per component (SPEC §4.1).  The stream is keyed by
    ``SeedSequence([seed, realisation])``, so every realisation is reproducible on
    its own, serially or in parallel.

    Returns
    -------
    m_res : (3,) array [A m^2]
    u : (n_hold, 3) array [1]
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(realisation)]))
    m_res = rng.uniform(-1.0, 1.0, 3) * residual_A_m2
    u = rng.uniform(-1.0, 1.0, (n_hold, 3)) * fraction
    return m_res, u
