"""Is the RK4 step fine enough for a member's closed loop?  (status 3, "step too coarse")

A member whose gains are large for its inertia has a fast closed-loop mode; beyond RK4's
stability region the integration of that mode grows step by step, and ψ becomes a number
of the integrator, not of the spacecraft (P1's 6U with both gains x 1e4 at 2 s: ψ = 48.0°
with status 0, 86.7° at 1 s, 88.3° at 0.5 s). This module says so before anyone reads ψ.

The loop (docs/convergence.md, "Step too coarse")
-------------------------------------------------
Near the reference (small angles θ, ``S_d ≈ 2 θ``, ``ω_rel = θ'``) the tracking law of
P1 eq. (7) with its model terms gives, on the principal axes of the truth inertia J~
(moments ``J_i``), ``J_i θ'' + k_ω θ' + 2 k_d θ = 0``
(:func:`aocs_lib.physics.control.closed_loop_eigenvalues`). The magnetorquer produces
only the part of the wanted torque across the field, and its dipole limit scales the
dipole down when it is reached: both *lower* the loop's gain, so the unsaturated loop with
the whole torque is the stiffest case, and the check uses it (a conservative test). The
gyroscopic and model-mismatch terms are of the order of the orbital rate, far slower.

RK4 is stable for a mode ``λ`` when its amplification ``|R(λ h)| <= 1``,
``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`` (real axis: ``h |λ| <= 2.785``; imaginary axis:
``2.828``). A member is *too coarse* when a mode lies outside the region scaled by
:data:`STABILITY_FRACTION`, i.e. ``|R(λ h / STABILITY_FRACTION)| > 1``: its step is more
than that fraction of the largest stable step.
"""

from __future__ import annotations

import numpy as np

from aocs_lib.physics.control import closed_loop_eigenvalues

__all__ = [
    "STABILITY_FRACTION",
    "largest_stable_step",
    "rk4_amplification",
    "step_too_coarse",
]

#: a member's step may be at most this fraction of the largest step RK4 integrates its
#: fastest closed-loop mode stably with (the rest is margin for what the linear loop leaves
#: out: large angles, the field's direction changing within a step)
STABILITY_FRACTION = 0.8


def rk4_amplification(z):
    """RK4's amplification factor ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`` of ``y' = λ y``
    over one step, ``z = λ h`` (complex array); stable where ``|R(z)| <= 1``.

    References
    ----------
    Hairer & Wanner, *Solving Ordinary Differential Equations II* (1996), §IV.2.
    """
    z = np.asarray(z, dtype=complex)
    return 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))


def _unstable(lam, h):
    """(...) bool: some mode of ``lam`` (..., 3, 2) is outside the scaled region at ``h``."""
    z = np.asarray(lam) * (np.asarray(h, dtype=float)[..., None, None] / STABILITY_FRACTION)
    return np.any(np.abs(rk4_amplification(z)) > 1.0, axis=(-2, -1))


def step_too_coarse(J, k_omega, k_d, h, actuator: str = "magnetorquer") -> np.ndarray:
    """Members whose RK4 step ``h`` is too coarse for their closed loop (status 3).

    Parameters
    ----------
    J : (M, 3, 3) array
        Truth inertia J~ of each member [kg m^2].
    k_omega, k_d : (M,) arrays
        Rate gain [N m s] and attitude gain [N m].
    h : float
        RK4 step [s].
    actuator : str
        The scenario's actuator; ``"none"`` (a passive body) has no loop and nothing to
        check.

    Returns
    -------
    (M,) bool array
        True where the fastest mode of ``J_i θ'' + k_ω θ' + 2 k_d θ = 0`` lies outside
        :data:`STABILITY_FRACTION` of RK4's stability region at ``h`` (module docstring).
    """
    J = np.asarray(J, dtype=float)
    if actuator == "none":
        return np.zeros(J.shape[0], dtype=bool)
    lam = closed_loop_eigenvalues(J, k_omega, k_d)
    return _unstable(lam, np.full(J.shape[0], float(h)))


def largest_stable_step(J, k_omega, k_d) -> np.ndarray:
    """The largest step [s] per member that :func:`step_too_coarse` accepts (M,) (inf for a
    loop without gains), by bisection on the stability region (relative accuracy 1e-9)."""
    lam = closed_loop_eigenvalues(np.asarray(J, dtype=float), k_omega, k_d)
    rate = np.max(np.abs(lam), axis=(-2, -1))
    out = np.full(rate.shape, np.inf)
    live = rate > 0
    lo = np.zeros(rate.shape)
    # |z| = 4 lies outside RK4's region in every direction
    hi = np.where(live, 4.0 * STABILITY_FRACTION / np.where(live, rate, 1.0), 0.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        bad = _unstable(lam, mid)
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
    out[live] = lo[live]
    return out
