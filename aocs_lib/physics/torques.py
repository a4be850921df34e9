"""External torques on the spacecraft, body axes, plain NumPy (the reference physics).

Each model has its scalar, compiled twin beside it (``*_jit``, see
:mod:`aocs_lib.physics._jit`), which the batched kernel (:mod:`aocs_lib.sim.kernel`)
composes; ``tests/test_torques.py`` checks every twin against its NumPy model and
``tests/test_simulate.py`` the whole right-hand side.
"""

from __future__ import annotations

import math

import numpy as np

from aocs_lib.physics._jit import cross, dot, mat_vec, scalar_jit
from aocs_lib.physics.orbit import MU_EARTH

__all__ = [
    "aerodynamic_face_force_torque_jit",
    "aerodynamic_force_torque",
    "aerodynamic_torque",
    "gravity_gradient_coefficient_jit",
    "gravity_gradient_torque",
    "gravity_gradient_torque_jit",
    "magnetic_torque",
    "magnetic_torque_jit",
    "noise_realisation",
    "random_torque_jit",
    "relative_flow_jit",
]


def gravity_gradient_torque(r_body, J, mu=MU_EARTH):
    """Gravity-gradient torque ``M = 3 mu / r^5 (r x J r)``.

    Parameters
    ----------
    r_body : (..., 3) array
        Position of the spacecraft in body axes [m].
    J : (..., 3, 3) array
        Inertia tensor [kg m^2].
    mu : float
        Gravitational parameter [m^3/s^2] (default: the Earth's, ``MU_EARTH``).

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


@scalar_jit
def gravity_gradient_coefficient_jit(r2, mu):
    """``3 mu / r^5`` from ``r^2`` [m^2] and ``mu`` [m^3/s^2]: the factor of
    :func:`gravity_gradient_torque`, the same for every member at one time."""
    return 3.0 * mu / (r2 * r2 * math.sqrt(r2))


@scalar_jit
def gravity_gradient_torque_jit(c, r_body, J):
    """Twin of :func:`gravity_gradient_torque`: ``c (r x J r)`` with ``c = 3 mu / r^5``.

    Parameters
    ----------
    c : float
        :func:`gravity_gradient_coefficient_jit` [s^-2 m^-2]; 0 switches the torque off.
    r_body : 3-tuple
        Position in body axes [m].
    J : 9-tuple
        Inertia tensor, row-major [kg m^2].
    """
    x = cross(r_body, mat_vec(J, r_body))
    return (c * x[0], c * x[1], c * x[2])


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


@scalar_jit
def relative_flow_jit(v_rel_body):
    """Unit velocity ``e`` (3-tuple) and ``V^2`` [m^2/s^2] of the spacecraft relative to
    the atmosphere (body axes), the inputs of :func:`aerodynamic_face_force_torque_jit`."""
    V2 = dot(v_rel_body, v_rel_body)
    iV = 1.0 / math.sqrt(V2)
    return (v_rel_body[0] * iV, v_rel_body[1] * iV, v_rel_body[2] * iV), V2


@scalar_jit
def aerodynamic_face_force_torque_jit(e, V2, rho, normal, area, centre, eps, v_ratio):
    """Twin of :func:`aerodynamic_force_torque` for one face: ``(F, M)`` as 3-tuples.

    ``F = -rho V^2 sigma max(e.n, 0) [(1-eps) e + (2 eps (e.n) + (1-eps) v/V) n]``,
    ``M = r_c x F`` (P1 eqs. 18-19, physical signs); a face facing away from the flow
    gets zero (branch-free). The torque of the body is the sum over its faces.

    Parameters
    ----------
    e : 3-tuple; V2 : float
        From :func:`relative_flow_jit` [1], [m^2/s^2].
    rho : float
        Density [kg/m^3].
    normal, centre : 3-tuples; area : float
        Outward normal [1], centre relative to the CoM [m], area [m^2].
    eps, v_ratio : float
        Specular fraction, re-emission speed ratio [1].
    """
    en = max(dot(e, normal), 0.0)
    cf = -rho * V2 * area * en
    cn = 2.0 * eps * en + (1.0 - eps) * v_ratio
    F = (
        cf * ((1.0 - eps) * e[0] + cn * normal[0]),
        cf * ((1.0 - eps) * e[1] + cn * normal[1]),
        cf * ((1.0 - eps) * e[2] + cn * normal[2]),
    )
    return F, cross(centre, F)


def aerodynamic_torque(v_rel_body, rho, normals, areas, centres, eps, v_ratio):
    """Aerodynamic torque [N m]; see :func:`aerodynamic_force_torque`."""
    return aerodynamic_force_torque(v_rel_body, rho, normals, areas, centres, eps, v_ratio)[1]


def magnetic_torque(m, B_body):
    """Torque of a magnetic dipole ``m`` [A m^2] in a field ``B`` [T]: ``M = m x B`` [N m]."""
    return np.cross(m, B_body)


@scalar_jit
def magnetic_torque_jit(m, B_body):
    """Twin of :func:`magnetic_torque` for 3-tuples: ``m x B`` [N m]."""
    return cross(m, B_body)


@scalar_jit
def random_torque_jit(u, M_grav, on):
    """Random disturbance torque ``M_dist = u |M_grav|`` (docs/conventions.md §2.1) for 3-tuples.

    ``u`` holds the held factors of :func:`noise_realisation` for the current hold
    interval, ``M_grav`` the truth gravity-gradient torque [N m]; ``on`` is 1.0 or 0.0
    (the scenario switch as a factor, so the kernel does not branch).
    """
    g = on * math.sqrt(dot(M_grav, M_grav))
    return (u[0] * g, u[1] * g, u[2] * g)


def noise_realisation(seed, realisation, n_hold, fraction, residual_A_m2):
    """One realisation of the random inputs: residual dipole and held torque factors.

    The residual dipole has components ``U(-d, d)`` [A m^2], constant over the run;
    the random torque is ``M_dist = u_k |M_grav(t)|`` on hold interval ``k`` with
    ``u_k ~ U(-f, f)`` per component (docs/conventions.md §2.1).  The stream is keyed by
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
