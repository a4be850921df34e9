"""Floquet multipliers of the closed loop linearised about the reference (P1 eq. 17).

The loop is periodic with the orbit; its monodromy matrix ``Phi(T)`` maps a small
deviation at ``t = 0`` to the deviation one orbit later, and its eigenvalues (the
Floquet multipliers) say whether small deviations decay (all ``|lambda| < 1``). The
monodromy comes from central finite differences of the batched simulator over one orbit
of the track: 13 members per gain pair (unperturbed, ``+-delta`` on each of six states),
column ``j`` of ``Phi(T)`` being ``(x(T; +delta e_j) - x(T; -delta e_j)) / (2 delta)``.

References
----------
P1: Drobysheva & Tkachev (2025), §8, eq. (17); docs/conventions.md §2.3; docs/design.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.parameters import INITIAL_STATE
from aocs_lib.physics.rotations import angles_231, dcm_from_quat
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.sim.track import build_track

__all__ = [
    "MULTIPLIER_ATTRS",
    "Monodromy",
    "floquet_multipliers",
    "linearisation_scenario",
    "monodromy",
    "multipliers",
]

#: the ``multiplier`` coordinate of every design Dataset
MULTIPLIER_ATTRS = {"units": "1", "long_name": "Floquet multiplier, largest modulus first"}

_PERTURBED = tuple(INITIAL_STATE)  # three 2-3-1 angles [deg], three rates [rad/s]
_STATES = ["alpha", "beta", "gamma", "omega_rel_1", "omega_rel_2", "omega_rel_3"]


def linearisation_scenario(scenario: Scenario) -> Scenario:
    """The scenario the Floquet multipliers are computed in (P1 eq. 17, docs/conventions.md §2.3).

    One orbit, nominal spacecraft, design field acting and measured
    (``truth_field = "dipole"``, ``measured_field = "design"``), no random torque and
    no residual dipole; gravity gradient, aerodynamics, actuator and saturation as in
    ``scenario``.
    """
    return scenario.replace(
        duration_orbits=1.0,
        settle_s=0.0,
        settle_orbits=0.0,  # psi_unperturbed over the whole orbit the monodromy covers
        truth_field="dipole",
        measured_field="design",
        random_torque=False,
        residual_dipole=False,
    )


def _delta_rate(scn: Scenario, delta_rad: float) -> float:
    # rates scaled by the orbital rate: an angle delta and a rate delta*n move the
    # state by comparable amounts over an orbit
    return delta_rad * scn.orbital_rate


@dataclass(frozen=True, eq=False)
class Monodromy:
    """Finite-difference monodromy of P gain pairs (:func:`monodromy`)."""

    matrix: np.ndarray  # (P, 6, 6) in coordinates scaled by (delta, ..., delta n) [1]
    ok: np.ndarray  # (P,) bool: all 13 members finite and not diverged
    nonlinearity: np.ndarray  # (P,) max |dx+ + dx-| / max |dx+ - dx-| (second-order residue)
    psi_unperturbed: np.ndarray  # (P,) psi of the unperturbed member over the orbit [deg]


def monodromy(scn: Scenario, k_omega, k_d, delta_rad: float) -> Monodromy:
    """Finite-difference monodromy matrices for many gain pairs in one simulator batch.

    Each pair gets 13 members: the unperturbed one and +-delta on the three 2-3-1 angles
    of B relative to R [rad] and the three rates relative to R (``delta * n`` [rad/s]);
    the state at the end of the run is taken relative to the unperturbed member.

    Parameters
    ----------
    scn : Scenario
        The scenario flown as it is (see :func:`linearisation_scenario`).
    k_omega, k_d : (P,) arrays
        Gains [N m s], [N m].
    delta_rad : float
        Angle perturbation [rad].

    Returns
    -------
    Monodromy
    """
    kw = np.atleast_1d(np.asarray(k_omega, dtype=float))
    kd = np.atleast_1d(np.asarray(k_d, dtype=float))
    P = kw.size
    d_w = _delta_rate(scn, delta_rad)
    scale = np.array([delta_rad] * 3 + [d_w] * 3)
    init = np.zeros((13, 6))
    for j in range(6):
        init[1 + 2 * j, j] = scale[j]
        init[2 + 2 * j, j] = -scale[j]
    init_units = init.copy()
    init_units[:, :3] = np.degrees(init[:, :3])
    cols = {k: np.tile(init_units[:, j], P) for j, k in enumerate(_PERTURBED)}
    params = pd.DataFrame({"k_omega": np.repeat(kw, 13), "k_d": np.repeat(kd, 13), **cols})
    out = simulate(scn, params, return_final=True)
    track = build_track(scn)
    q = out["q_final"].to_numpy()
    w = out["omega_final"].to_numpy()
    status = out["status"].to_numpy()
    with np.errstate(all="ignore"):
        D = dcm_from_quat(q) @ track.A_RI[-1].T
        x = np.concatenate(
            [np.stack(angles_231(D), axis=-1), w - np.einsum("mij,j->mi", D, track.w_R[-1])],
            axis=-1,
        ).reshape(P, 13, 6)
        dx = x[:, 1:, :] - x[:, :1, :]  # deviation from the unperturbed member
        dx[..., :3] = (dx[..., :3] + np.pi) % (2 * np.pi) - np.pi
        dx = dx / scale  # scaled coordinates
        plus, minus = dx[:, 0::2, :], dx[:, 1::2, :]  # (P, 6 perturbations, 6 states)
        Mono = np.swapaxes(plus - minus, 1, 2) / 2.0  # column j = response to e_j
        num = np.max(np.abs(plus + minus), axis=(1, 2))
        den = np.max(np.abs(plus - minus), axis=(1, 2))
        nonlin = num / np.where(den > 0, den, np.nan)
    ok = (status.reshape(P, 13) == 0).all(axis=1) & np.isfinite(Mono).all(axis=(1, 2))
    psi0 = out["psi"].to_numpy().reshape(P, 13)[:, 0]
    return Monodromy(Mono, ok, nonlin, psi0)


def multipliers(mono: Monodromy) -> np.ndarray:
    """(P, 6) complex: the eigenvalues of each monodromy matrix, largest modulus first
    (NaN where :attr:`Monodromy.ok` is False)."""
    Mono, ok = mono.matrix, mono.ok
    lam = np.full(Mono.shape[:2], np.nan + 1j * np.nan)
    if ok.any():
        ev = np.linalg.eigvals(Mono[ok])
        order = np.argsort(-np.abs(ev), axis=-1)  # largest modulus first
        lam[ok] = np.take_along_axis(ev, order, axis=-1)
    return lam


def floquet_multipliers(
    scenario: Scenario,
    k_omega: float,
    k_d: float,
    delta: float = 1e-4,
    *,
    linearise: bool = True,
) -> xr.Dataset:
    """Floquet multipliers of the closed loop linearised about the reference, one gain pair.

    Monodromy over one orbit by central finite differences of the batched simulator
    (13 members: unperturbed, +-delta on each state); state = 2-3-1 angles of B
    relative to R [rad] and ``omega_rel`` [rad/s] at the end of the orbit, relative to
    the unperturbed member.

    Parameters
    ----------
    scenario : Scenario
        Reference, actuator, torque switches; with ``linearise=True`` it is first
        passed through :func:`linearisation_scenario` (design field, no noise, 1 orbit).
    k_omega, k_d : float
        Gains [N m s], [N m].
    delta : float
        Angle perturbation [rad]; rates are perturbed by ``delta * omega_orb`` [rad/s].
        The default 1e-4 rad (0.006 deg) is small against the loop's nonlinearity and
        large against round-off; the multipliers agree to < 1e-3 over 1e-5..1e-3 (tests).

    Returns
    -------
    xarray.Dataset
        ``multiplier_real``, ``multiplier_imag``, ``multiplier_abs``,
        ``multiplier_arg`` (dim ``multiplier``, largest modulus first), ``max_abs``,
        ``monodromy`` (state, state_in; scaled coordinates), ``ok``, ``nonlinearity``,
        ``psi_unperturbed``, provenance attrs.
    """
    scn = linearisation_scenario(scenario) if linearise else scenario
    mono = monodromy(scn, [k_omega], [k_d], delta)
    lam = multipliers(mono)[0]
    ds = xr.Dataset(
        _multiplier_vars(lam),
        coords={
            "multiplier": ("multiplier", np.arange(6), MULTIPLIER_ATTRS),
            "state": ("state", _STATES, {"units": "1", "long_name": "linearised state"}),
            "state_in": (
                "state_in",
                _STATES,
                {"units": "1", "long_name": "linearised state perturbed at t = 0"},
            ),
        },
    )
    ds["monodromy"] = (
        ("state", "state_in"),
        mono.matrix[0],
        {"units": "1", "long_name": "monodromy over one orbit, states scaled by delta"},
    )
    ds["ok"] = (
        (),
        int(mono.ok[0]),
        {"units": "1", "long_name": "1 if all 13 members stayed finite"},
    )
    ds["nonlinearity"] = (
        (),
        mono.nonlinearity[0],
        {"units": "1", "long_name": "|dx+ + dx-| / |dx+ - dx-|"},
    )
    ds["psi_unperturbed"] = (
        (),
        mono.psi_unperturbed[0],
        {"units": "deg", "long_name": "psi of unperturbed member"},
    )
    ds.attrs.update(provenance(scn, delta_rad=delta, delta_rate_rad_s=_delta_rate(scn, delta)))
    return ds


def _multiplier_vars(lam):
    a = np.abs(lam)
    return {
        "multiplier_real": ("multiplier", lam.real, {"units": "1", "long_name": "Re lambda"}),
        "multiplier_imag": ("multiplier", lam.imag, {"units": "1", "long_name": "Im lambda"}),
        "multiplier_abs": ("multiplier", a, {"units": "1", "long_name": "|lambda|"}),
        "multiplier_arg": (
            "multiplier",
            np.degrees(np.angle(lam)),
            {"units": "deg", "long_name": "arg lambda"},
        ),
        "max_abs_multiplier": (
            (),
            float(np.max(a)) if np.all(np.isfinite(a)) else np.nan,
            {"units": "1", "long_name": "largest Floquet-multiplier modulus (P1 eq. 17)"},
        ),
    }
