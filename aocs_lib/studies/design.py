"""Design of the reference motion (P1 eq. 16) and of the tracking gains (P1 eq. 17).

Both searches use the particle swarm of :mod:`aocs_lib.pso`.

Reference motion
    Twelve coefficients of P1 eq. (15) in [-5 deg, 5 deg] minimise
    ``Phi = max_t |B_hat_R . M_ctrl(t)|``: the largest part of the torque needed to
    stay exactly on the reference that a magnetorquer cannot produce (it is
    along the field).  No ODE: the torque follows from the reference frame's
    own motion on a time grid (:func:`reference_objective`).

Gains
    ``(k_omega, k_d)`` minimise the largest modulus of the six Floquet
    multipliers of the magnetically actuated closed loop linearised about the
    (periodic-in-design) reference, from central finite differences of the
    batched simulator over one orbit (:func:`floquet_multipliers`, :func:`gains`).

:func:`design` runs both and writes ``data/designs/drobysheva2025.nc``, which
:func:`aocs_lib.scenario.load_scenario` reads for ``reference = "design"``.
Choices P1 leaves open are written down in ``docs/design.md``.

References
----------
P1: Drobysheva & Tkachev (2025), §8, eqs. (15)-(17); docs/conventions.md §2.3.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import provenance
from aocs_lib.methods.pso import minimize
from aocs_lib.parameters import INITIAL_STATE
from aocs_lib.physics.rotations import angles_231, dcm_231, dcm_from_quat
from aocs_lib.physics.torques import aerodynamic_torque, gravity_gradient_torque
from aocs_lib.profiles import profile as get_profile
from aocs_lib.sim.convergence import design_step, resolve_step
from aocs_lib.sim.design_file import design_name, design_remedy, read_design, seal_design
from aocs_lib.sim.scenario import AUTO_STEP, Scenario, apply_design, design_path, load_scenario
from aocs_lib.sim.simulate import build_track, converged, simulate

__all__ = [
    "COEFF_NAMES",
    "DIVERGED_PENALTY",
    "design",
    "floquet_multipliers",
    "gains",
    "gains_objective",
    "linearisation_scenario",
    "design_name",
    "load_designed",
    "rekey",
    "reference_motion",
    "reference_objective",
    "reference_torque",
    "nominal_psi",
    "nominal_scenario",
    "tuned_gains",
    "tuned_gains_objective",
]

#: P1 eq. (15) coefficient names, in the order of ``Scenario.reference_coeffs_deg``.
COEFF_NAMES = tuple(f"{c}{k}" for c in "abg" for k in range(1, 5))
#: Objective of a gain pair whose linearisation diverged or is not finite.
DIVERGED_PENALTY = 1e3
#: Largest max|lambda| kept in the graded penalty ``1 + max|lambda|`` of unstable pairs.
_UNSTABLE_CAP = 100.0

_E = np.eye(3)


# =========================================================================== eq. (16)
def _design_grid(scn: Scenario, n_grid: int, n_orbits: float):
    """Shared orbit, field and orbital-frame data on ``n_grid`` times over ``n_orbits``.

    Taken from the simulator's own track (:func:`aocs_lib.simulate.build_track`,
    Kepler + J2 orbit, tilted dipole rotating with the Earth), so the design
    sees exactly the orbit and design field the simulation uses.
    """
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


def _reference_frame_batch(coeffs, u, u_dot, w_O, w_O_dot):
    """Reference frame for a batch of coefficient sets (P1 eq. 15, 2-3-1).

    Closed-form 2-3-1 kinematics (independent of :func:`aocs_lib.control.reference_frame`,
    which the tests compare it with): with ``D = R1(g) R3(b) R2(a)``,
    ``w_rel = (a' sb + g', a' cb cg + b' sg, -a' cb sg + b' cg)`` in R axes.

    Parameters
    ----------
    coeffs : (P, 3, 4) array [rad]
    u : (n,) array [rad]; u_dot : float [rad/s]
    w_O, w_O_dot : (n, 3) arrays [rad/s], [rad/s^2]

    Returns
    -------
    C : (P, n, 3, 3) ``A_RO1``; w_R, w_R_dot : (P, n, 3) in R axes.
    """
    c = np.asarray(coeffs, dtype=float)
    s1, c1, s2, c2 = np.sin(u), np.cos(u), np.sin(2 * u), np.cos(2 * u)
    basis = np.stack([s1, c1, s2, c2], axis=-1)
    d1 = u_dot * np.stack([c1, -s1, 2 * c2, -2 * s2], axis=-1)
    d2 = u_dot**2 * np.stack([-s1, -c1, -4 * s2, -4 * c2], axis=-1)
    ang, dang, ddang = (np.einsum("nk,pik->ipn", b, c) for b in (basis, d1, d2))
    (a, b, g), (da, db, dg), (dda, ddb, ddg) = ang, dang, ddang
    sb, cb, sg, cg = np.sin(b), np.cos(b), np.sin(g), np.cos(g)
    w_rel = np.stack([da * sb + dg, da * cb * cg + db * sg, -da * cb * sg + db * cg], axis=-1)
    w_rel_dot = np.stack(
        [
            dda * sb + da * db * cb + ddg,
            dda * cb * cg - da * db * sb * cg - da * dg * cb * sg + ddb * sg + db * dg * cg,
            -dda * cb * sg + da * db * sb * sg - da * dg * cb * cg + ddb * cg - db * dg * sg,
        ],
        axis=-1,
    )
    C = dcm_231(a, b, g)
    Cw = np.einsum("pnij,nj->pni", C, w_O)
    w_R = Cw + w_rel
    w_R_dot = -np.cross(w_rel, Cw) + np.einsum("pnij,nj->pni", C, w_O_dot) + w_rel_dot
    return C, w_R, w_R_dot


def reference_torque(coeffs_deg, scenario: Scenario, n_grid: int = 720, n_orbits: float = 1.0):
    """Control torque that keeps the body exactly on the reference, and the field direction.

    On the reference (``D = E``, ``omega_rel = 0``) the tracking law (docs/conventions.md
    §2.2) reduces to ``M_ctrl = w_R x J w_R + J w_R' - M_grav(J) - M_aero(rho0)``, all in R axes.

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
    C, w_R, w_R_dot = _reference_frame_batch(
        np.radians(c).reshape(-1, 3, 4), n * g["t"], n, g["w_O"], g["w_O_dot"]
    )
    J = scenario.inertia
    Jm = lambda x: np.einsum("ij,...j->...i", J, x)  # noqa: E731
    rot = lambda x: np.einsum("pnij,nj->pni", C, x)  # noqa: E731  O1 -> R
    M = np.cross(w_R, Jm(w_R)) + Jm(w_R_dot)
    if scenario.gravity_gradient:
        M = M - gravity_gradient_torque(rot(g["r_O"]), J)
    if scenario.aerodynamic:
        fn, fa, frc = g["faces"]
        M = M - aerodynamic_torque(
            rot(g["v_rel_O"]),
            g["rho"],
            fn,
            fa,
            frc,
            scenario.specular_fraction,
            scenario.reemission_speed_ratio,
        )
    B = rot(g["B_O"])
    B_hat = B / np.linalg.norm(B, axis=-1, keepdims=True)
    return g["t"], M, B_hat


def reference_objective(coeffs_deg, scenario: Scenario, n_grid: int = 720, n_orbits: float = 1.0):
    """P1 eq. (16): ``Phi = max_t |B_hat_R(t) . M_ctrl(t)|`` for each coefficient set.

    ``|B_hat (B_hat . M)|`` is the torque a magnetorquer cannot give (P1 §8,
    ``delta M = M_ctrl - M_magn``), so Phi is the worst torque error of the
    reference motion when flown without any attitude error.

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
    return np.max(np.abs(np.sum(B_hat * M, axis=-1)), axis=-1)


def _history(res, prefix: str, names, units: str, value_units: str) -> xr.Dataset:
    """PSO history with prefixed dimensions and variables (no clashes in one Dataset)."""
    h = res.history.rename(
        {d: f"{prefix}_{d}" for d in ("iteration", "particle", "parameter")}
    ).rename({v: f"{prefix}_{v}" for v in res.history.data_vars})
    h = h.assign_coords({f"{prefix}_parameter": list(names)})
    for v in ("position", "best_position", "lower", "upper"):
        h[f"{prefix}_{v}"].attrs["units"] = units
    for v in ("c_in", "c_cog", "c_soc"):
        h[f"{prefix}_{v}"].attrs["units"] = "1"
    for v in ("value", "best_value"):
        h[f"{prefix}_{v}"].attrs["units"] = value_units
    for d in ("iteration", "particle"):
        h[f"{prefix}_{d}"].attrs.update(units="1", long_name=f"PSO {d} ({prefix} search)")
    h.attrs = {}
    return h


def reference_motion(
    scenario: Scenario,
    *,
    n_particles: int = 24,
    max_iter: int = 150,
    seed: int = 0,
    progress: bool = False,
    n_grid: int = 720,
    n_orbits: float = 1.0,
) -> xr.Dataset:
    """Search the reference-motion coefficients by PSO (P1 eq. 16).

    Parameters
    ----------
    scenario : Scenario
        Its ``reference_bound_deg`` is the half-width of the coefficient box.
    n_particles, max_iter, seed, progress : PSO settings.
    n_grid, n_orbits : time grid of the objective (see :func:`reference_objective`).

    Returns
    -------
    xarray.Dataset
        ``reference_coeffs`` (coeff) [deg], ``phi`` and ``phi_zero`` [N m] (designed and
        zero reference), ``ref_*`` PSO history, provenance attrs.
    """
    bounds = [(-scenario.reference_bound_deg, scenario.reference_bound_deg)] * 12
    t0 = time.perf_counter()
    res = minimize(
        lambda x: reference_objective(x, scenario, n_grid, n_orbits),
        bounds,
        n_particles=n_particles,
        max_iter=max_iter,
        seed=seed,
        names=COEFF_NAMES,
        progress=progress,
    )
    wall = time.perf_counter() - t0
    phi_zero = float(reference_objective(np.zeros((1, 12)), scenario, n_grid, n_orbits)[0])
    ds = xr.Dataset(coords={"coeff": list(COEFF_NAMES)})
    ds["coeff"].attrs["long_name"] = "P1 eq. (15) coefficient (a: alpha, b: beta, g: gamma)"
    ds["reference_coeffs"] = (
        "coeff",
        res.x,
        {"units": "deg", "long_name": "designed reference-motion coefficients (P1 eq. 15)"},
    )
    ds["phi"] = ((), res.fun, {"units": "N m", "long_name": "P1 eq. (16) Phi of the design"})
    ds["phi_zero"] = (
        (),
        phi_zero,
        {"units": "N m", "long_name": "P1 eq. (16) Phi of the zero reference (orbital frame)"},
    )
    ds = ds.merge(_history(res, "ref", COEFF_NAMES, "deg", "N m"))
    ds.attrs.update(
        provenance(
            scenario,
            seed=seed,
            objective="P1 eq. (16): max_t |B_hat_R . M_ctrl| [N m]",
            ref_n_grid=int(n_grid),
            ref_n_orbits=float(n_orbits),
            ref_n_particles=int(n_particles),
            ref_max_iter=int(max_iter),
            ref_nit=res.nit,
            ref_nfev=res.n_simulations,
            ref_stop_reason=res.stop_reason,
            ref_wall_s=round(wall, 2),
        )
    )
    return ds


# =========================================================================== eq. (17)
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


_PERTURBED = tuple(INITIAL_STATE)  # three 2-3-1 angles [deg], three rates [rad/s]


def _monodromy_batch(scn: Scenario, k_omega, k_d, delta_rad: float):
    """Finite-difference monodromy matrices for many gain pairs in one simulator batch.

    Each pair gets 13 members: the unperturbed one and +-delta on the three 2-3-1 angles
    of B relative to R [rad] and the three rates relative to R (``delta * n`` [rad/s]).

    Returns
    -------
    Mono : (P, 6, 6) in coordinates scaled by (delta, ..., delta n) [1]
    ok : (P,) bool, all 13 members finite and not diverged
    nonlinearity : (P,) ``max |dx+ + dx-| / max |dx+ - dx-|`` (second-order residue)
    psi0 : (P,) psi of the unperturbed member over the orbit [deg]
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
    return Mono, ok, nonlin, psi0


def _multipliers(Mono, ok):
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
    Mono, ok, nonlin, psi0 = _monodromy_batch(scn, [k_omega], [k_d], delta)
    lam = _multipliers(Mono, ok)[0]
    return _multiplier_dataset(scn, lam, Mono[0], bool(ok[0]), nonlin[0], psi0[0], delta)


_STATES = ["alpha", "beta", "gamma", "omega_rel_1", "omega_rel_2", "omega_rel_3"]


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


#: the ``multiplier`` coordinate of every design Dataset
MULTIPLIER_ATTRS = {"units": "1", "long_name": "Floquet multiplier, largest modulus first"}


def _multiplier_dataset(scn, lam, Mono, ok, nonlin, psi0, delta):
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
        Mono,
        {"units": "1", "long_name": "monodromy over one orbit, states scaled by delta"},
    )
    ds["ok"] = ((), int(ok), {"units": "1", "long_name": "1 if all 13 members stayed finite"})
    ds["nonlinearity"] = ((), nonlin, {"units": "1", "long_name": "|dx+ + dx-| / |dx+ - dx-|"})
    ds["psi_unperturbed"] = ((), psi0, {"units": "deg", "long_name": "psi of unperturbed member"})
    ds.attrs.update(provenance(scn, delta_rad=delta, delta_rate_rad_s=_delta_rate(scn, delta)))
    return ds


def gains_objective(log_gains, scenario: Scenario, delta: float = 1e-4) -> np.ndarray:
    """P1 eq. (17) objective for a swarm of gain pairs in log10 space.

    Parameters
    ----------
    log_gains : (n_particles, 2) array
        ``log10 k_omega`` [log10 N m s], ``log10 k_d`` [log10 N m].
    scenario : Scenario
        Already a :func:`linearisation_scenario`.

    Returns
    -------
    (n_particles,) array [1]
        ``max |lambda|`` where all ``|lambda| < 1``; ``1 + min(max|lambda|, 100)`` for an
        unstable (inadmissible) pair; :data:`DIVERGED_PENALTY` where a member diverged or
        a value is not finite.  Never raises for a bad pair.
    """
    x = np.asarray(log_gains, dtype=float)
    Mono, ok, _, _ = _monodromy_batch(scenario, 10 ** x[:, 0], 10 ** x[:, 1], delta)
    lam = _multipliers(Mono, ok)
    m = np.max(np.abs(lam), axis=-1)
    val = np.where(m < 1.0, m, 1.0 + np.minimum(m, _UNSTABLE_CAP))
    return np.where(ok & np.isfinite(m), val, DIVERGED_PENALTY)


GAIN_NAMES = ("log10_k_omega", "log10_k_d")


def _log_gain_search(objective, gain_bounds, n_particles, max_iter, seed, progress):
    """PSO over (log10 k_omega, log10 k_d) in the box ``gain_bounds`` (P1 eq. 17's search,
    :attr:`aocs_lib.sim.scenario.Scenario.gain_bounds`); returns (res, wall, kw, kd)."""
    bounds = [tuple(np.log10(gain_bounds[k])) for k in ("k_omega", "k_d")]
    t0 = time.perf_counter()
    res = minimize(
        objective,
        bounds,
        n_particles=n_particles,
        max_iter=max_iter,
        seed=seed,
        names=GAIN_NAMES,
        progress=progress,
    )
    kw, kd = (float(v) for v in 10**res.x)
    return res, time.perf_counter() - t0, kw, kd


def gains(
    scenario: Scenario,
    *,
    n_particles: int = 24,
    max_iter: int = 150,
    seed: int = 0,
    progress: bool = False,
    delta: float = 1e-4,
) -> xr.Dataset:
    """Search the tracking gains by PSO (P1 eq. 17), in log10 space.

    The box spans 2.3 decades in ``k_omega`` and 3.7 in ``k_d``; a uniform swarm in the
    gains themselves would put almost every particle in the top decade, so the search
    runs in ``(log10 k_omega, log10 k_d)``.

    Parameters
    ----------
    scenario : Scenario
        Reference motion (coefficients) and spacecraft; converted with
        :func:`linearisation_scenario`.
    n_particles, max_iter, seed, progress : PSO settings.
    delta : float
        Finite-difference step, see :func:`floquet_multipliers`.

    Returns
    -------
    xarray.Dataset
        ``k_omega``, ``k_d``, the six multipliers, ``max_abs_multiplier``, ``gain_*`` PSO
        history (positions in log10), provenance attrs.
    """
    scn = linearisation_scenario(scenario)
    res, wall, kw, kd = _log_gain_search(
        lambda x: gains_objective(x, scn, delta),
        scenario.gain_bounds,
        n_particles,
        max_iter,
        seed,
        progress,
    )
    fm = floquet_multipliers(scn, kw, kd, delta, linearise=False)
    ds = fm.drop_vars(["monodromy", "state", "state_in"])
    ds = ds.rename({"ok": "multipliers_ok", "nonlinearity": "floquet_nonlinearity"})
    ds["k_omega"] = ((), kw, {"units": "N m s", "long_name": "designed rate gain k_omega"})
    ds["k_d"] = ((), kd, {"units": "N m", "long_name": "designed attitude gain k_d"})
    ds["gain_objective"] = (
        (),
        res.fun,
        {"units": "1", "long_name": "P1 eq. (17) objective at the design (penalised)"},
    )
    ds = ds.merge(_history(res, "gain", GAIN_NAMES, "log10", "1"))
    ds.attrs = provenance(
        scn,
        seed=seed,
        objective="P1 eq. (17): max |Floquet multiplier| over one orbit, log10 gains",
        gain_delta_rad=delta,
        gain_n_particles=int(n_particles),
        gain_max_iter=int(max_iter),
        gain_nit=res.nit,
        gain_nfev=res.n_simulations,
        gain_stop_reason=res.stop_reason,
        gain_n_penalised=int(np.sum(res.history["value"].to_numpy() >= 1.0)),
        gain_wall_s=round(wall, 2),
    )
    return ds


# =========================================================================== secondary
def nominal_scenario(scenario: Scenario) -> Scenario:
    """P1's unperturbed case (fig. 4): design field acting and measured, no random torque
    or residual dipole, the whole run; the only error is the lost torque along B."""
    return scenario.replace(
        truth_field="dipole", measured_field="design", random_torque=False, residual_dipole=False
    )


def tuned_gains_objective(log_gains, scenario: Scenario, delta: float = 1e-4) -> np.ndarray:
    """Secondary gain objective: nominal psi [deg] over admissible pairs.

    ``psi`` of :func:`nominal_scenario` where every Floquet multiplier has ``|lambda| < 1``
    (P1 eq. 17's admissible set); ``180 + objective of eq. 17`` otherwise (worse than
    any admissible pair, graded so the swarm is led back to the admissible set).
    """
    x = np.asarray(log_gains, dtype=float)
    floq = gains_objective(x, linearisation_scenario(scenario), delta)
    kw, kd = 10 ** x[:, 0], 10 ** x[:, 1]
    out = simulate(nominal_scenario(scenario), pd.DataFrame({"k_omega": kw, "k_d": kd}))
    psi = np.where(converged(out), out["psi"].to_numpy(), 180.0)
    return np.where(floq < 1.0, psi, 180.0 + floq)


def tuned_gains(
    scenario: Scenario,
    *,
    n_particles: int = 24,
    max_iter: int = 150,
    seed: int = 0,
    progress: bool = False,
    delta: float = 1e-4,
) -> xr.Dataset:
    """Gains with the best nominal psi among P1 eq. (17)'s admissible pairs (log10 PSO).

    The Floquet objective rewards the fastest decay of small deviations, not the
    smallest forced error: the lost torque along B drives the attitude by about
    ``Phi / (2 k_d)``, so a stiffer loop tracks better until it turns unstable.
    This search keeps P1's admissibility condition (all ``|lambda| < 1``) and
    minimises the nominal (unperturbed, design-field) psi over the whole run.

    Returns
    -------
    xarray.Dataset
        ``k_omega_tuned``, ``k_d_tuned``, ``psi_tuned``, ``tuned_*`` PSO history, attrs.
    """
    res, wall, kw, kd = _log_gain_search(
        lambda x: tuned_gains_objective(x, scenario, delta),
        scenario.gain_bounds,
        n_particles,
        max_iter,
        seed,
        progress,
    )
    ds = xr.Dataset()
    ds["k_omega_tuned"] = ((), kw, {"units": "N m s", "long_name": "k_omega, best nominal psi"})
    ds["k_d_tuned"] = ((), kd, {"units": "N m", "long_name": "k_d, best nominal psi"})
    ds["psi_tuned"] = (
        (),
        res.fun,
        {"units": "deg", "long_name": "nominal psi (design field, no noise) of the tuned pair"},
    )
    ds = ds.merge(_history(res, "tuned", GAIN_NAMES, "log10", "deg"))
    ds.attrs = provenance(
        nominal_scenario(scenario),
        seed=seed,
        objective="nominal psi over pairs with all |Floquet multipliers| < 1",
        tuned_nit=res.nit,
        tuned_nfev=res.n_simulations,
        tuned_stop_reason=res.stop_reason,
        tuned_wall_s=round(wall, 2),
    )
    return ds


def nominal_psi(scenario: Scenario, k_omega: float, k_d: float) -> dict:
    """psi [deg] of one gain pair: P1's unperturbed case, dipole truth with all
    disturbances, and IGRF truth with all disturbances (the scenario as loaded)."""
    p = pd.DataFrame({"k_omega": [k_omega], "k_d": [k_d]})
    cases = {
        "unperturbed": nominal_scenario(scenario),
        "dipole": scenario.replace(truth_field="dipole"),
        "igrf": scenario.replace(truth_field="igrf"),
    }
    return {k: float(simulate(s, p)["psi"].values[0]) for k, s in cases.items()}


# =========================================================================== both
#: the gain pairs a design computes (``Scenario.design_gains`` picks the one it flies)
GAIN_CHOICES = ("tuned", "floquet")


def design(
    scenario: Scenario,
    *,
    profile="paper",
    seed: int = 0,
    progress: bool = False,
    gain_sets=GAIN_CHOICES,
):
    """Design the reference motion, then the gains on it (P1 eqs. 16-17).

    Steps: (1) :func:`reference_motion` (eq. 16) on a grid over
    ``scenario.design_phi_orbits`` orbits in the box ``±reference_bound_deg``;
    (2) :func:`gains` (eq. 17, Floquet optimum) and (3) :func:`tuned_gains` (the
    admissible pair with the best nominal psi), both in ``scenario.gain_bounds``;
    (4) nominal psi of both pairs. ``scenario.design_gains`` names the pair written as
    ``k_omega``/``k_d``; both are stored.

    Parameters
    ----------
    scenario : Scenario
        Spacecraft, orbit and the design's settings (its own reference and gains are
        ignored; it need not have a design). With ``step_s = "auto"`` the design's runs
        take :func:`aocs_lib.sim.convergence.design_step` (the largest hold fraction at
        which the top of the gain box is stable for RK4), recorded in ``design_step_s``.
    profile : str or Profile
        Swarm sizes (``profile.design``): ``"paper"`` or ``"quick"``.
    seed : int
        Seed of the first swarm (the gain searches use ``seed + 1`` and ``seed + 2``).
    progress : bool
        Progress bars of the swarms.
    gain_sets : sequence of {"tuned", "floquet"}
        The gain searches to run (default both); must include ``design_gains``.

    Returns
    -------
    xarray.Dataset
        ``reference_coeffs`` [deg], ``k_omega`` [N m s], ``k_d`` [N m] (what
        :func:`aocs_lib.sim.scenario.apply_design` reads), ``phi``, ``phi_zero``, both
        gain pairs with multipliers and nominal psi, the searches' histories; attrs
        ``design_key`` (:meth:`Scenario.design_key`, which the design fits) and
        provenance. Write it with :func:`aocs_lib.io.write_netcdf`.
    """
    gain_sets = tuple(g for g in GAIN_CHOICES if g in gain_sets)
    if scenario.step_s == AUTO_STEP:  # no gains yet to check a step on: the gain box's top
        scenario = scenario.replace(step_s=design_step(scenario))
    if scenario.design_gains not in gain_sets:
        raise ValueError(
            f"gain_sets = {gain_sets} lacks the pair the scenario flies ({scenario.design_gains!r})"
        )
    sizes = get_profile(profile).design
    kw_pso = dict(n_particles=sizes.n_particles, seed=seed, progress=progress)
    n_orbits = float(scenario.design_phi_orbits)
    n_grid = int(round(720 * n_orbits)) + 1
    ref = reference_motion(
        scenario, max_iter=sizes.max_iter, n_grid=n_grid, n_orbits=n_orbits, **kw_pso
    )
    coeffs = ref["reference_coeffs"].values
    designed = scenario.replace(
        reference="given", reference_coeffs_deg=tuple(float(v) for v in coeffs)
    )
    for name, c in (("phi_first_orbit", coeffs), ("phi_zero_first_orbit", np.zeros(12))):
        ref[name] = (
            (),
            float(reference_objective(c[None], scenario, 721, 1.0)[0]),
            {"units": "N m", "long_name": f"P1 eq. (16) {name.replace('_', ' ')} only"},
        )
    parts, prefixes, pairs = [ref], ["ref_"], {}
    if "floquet" in gain_sets:
        kw_pso["seed"] = seed + 1
        gn = gains(designed, max_iter=sizes.max_iter, **kw_pso)
        gn = gn.rename({"k_omega": "k_omega_floquet", "k_d": "k_d_floquet"})
        pairs["floquet"] = (float(gn["k_omega_floquet"]), float(gn["k_d_floquet"]))
        parts.append(gn)
        prefixes.append("gain_")
    if "tuned" in gain_sets:
        kw_pso["seed"] = seed + 2
        tn = tuned_gains(designed, max_iter=sizes.max_iter, **kw_pso)
        ftn = floquet_multipliers(designed, float(tn["k_omega_tuned"]), float(tn["k_d_tuned"]))
        for v in ("multiplier_real", "multiplier_imag", "multiplier_abs", "multiplier_arg"):
            tn[f"tuned_{v}"] = ftn[v].assign_attrs(ftn[v].attrs)
        tn["tuned_max_abs_multiplier"] = ftn["max_abs_multiplier"]
        pairs["tuned"] = (float(tn["k_omega_tuned"]), float(tn["k_d_tuned"]))
        parts.append(tn)
        prefixes.append("tuned_")
    cases = ("unperturbed", "dipole", "igrf")
    psi = np.array([[nominal_psi(designed, *pairs[g])[c] for c in cases] for g in gain_sets])
    ds = xr.merge(parts, combine_attrs="override")  # keeps variable attrs
    ds = ds.assign_coords(
        gain_set=("gain_set", list(gain_sets), {"long_name": "gain pair"}),
        case=(
            "case",
            list(cases),
            {
                "long_name": "unperturbed: dipole truth, no noise; "
                "dipole / igrf: that truth field with all disturbances"
            },
        ),
    )
    ds["psi_nominal"] = (
        ("gain_set", "case"),
        psi,
        {"units": "deg", "long_name": "nominal psi over the run, nominal spacecraft"},
    )
    choice = scenario.design_gains
    kw, kd = pairs[choice]
    ds["k_omega"] = ((), kw, {"units": "N m s", "long_name": f"rate gain k_omega ({choice})"})
    ds["k_d"] = ((), kd, {"units": "N m", "long_name": f"attitude gain k_d ({choice})"})
    keep = {}
    for part, prefix in zip(parts, prefixes, strict=True):
        keep.update({k: v for k, v in part.attrs.items() if k.startswith(prefix)})
    ds.attrs = provenance(
        scenario,
        seed=seed,
        title=f"reference motion (eq. 16) and gains (eq. 17) of scenario {scenario.name!r}",
        design_key=scenario.design_key(),
        design_step_s=float(scenario.step_s),
        gain_choice=choice,
        profile=get_profile(profile).name,
        **keep,
    )
    return seal_design(ds)  # the checksum of its values, checked when it is read


def load_designed(
    source,
    *,
    variant=None,
    design=None,
    results_dir=None,
    profile=None,
    nominal=False,
    redesign=False,
    **changes,
):
    """A scenario with its design applied, and that design.

    The design is, in this order: ``design`` (a path or Dataset), the
    ``<results_dir>/design[-<variant>].nc`` a run made earlier, the scenario file's
    ``design_file``. With none (or ``redesign``) the scenario is returned undesigned
    (simulating it raises :class:`~aocs_lib.sim.scenario.DesignMissingError`) and the
    design is None. A design file is checked (:func:`~aocs_lib.sim.scenario.read_design`);
    one made for another scenario (the scenario changed since: stale) is refused naming
    the file and the commands that remake it.

    Parameters
    ----------
    source : str or Path
        A shipped scenario's name or the path of a TOML (see
        :func:`~aocs_lib.sim.scenario.load_scenario`).
    variant : str, optional
    design : path or Dataset, optional
    results_dir : path, optional
    profile : str or Profile, optional
        Its run length is applied (:meth:`aocs_lib.profiles.Profile.scenario_changes`;
        ``nominal``: the nominal run's).
    redesign : bool
        Ignore every existing design (the caller makes a new one: ``study --redesign``).
    **changes : what-ifs applied after the design

    Returns
    -------
    scenario : Scenario
        With a numeric step: an ``"auto"`` one is resolved for the run it flies
        (:func:`aocs_lib.sim.convergence.resolve_step`), unless it has no design yet.
    design : xarray.Dataset or None
    """
    base = load_scenario(source, variant=variant, design=False)
    if profile is not None:
        changes = {**get_profile(profile).scenario_changes(base, nominal=nominal), **changes}
    local = None if results_dir is None else Path(results_dir) / design_name(variant)
    remedy = None
    if design is None and local is not None and local.is_file():
        design = local
        opt = f" --variant {variant}" if variant else ""
        opt += "" if Path(results_dir).name == "quick" else " --profile paper"  # its folder
        remedy = (  # the study's own design: the study remakes it
            f"rerun `python -m aocs_lib study {base.source or base.name}{opt} --redesign`, "
            f"or {design_remedy(base, local).removeprefix('remake it with ')}"
        )
    if design is None and base.reference == "design":
        design = design_path(base)
    if redesign or design is None or base.reference != "design":
        scn = base.replace(**changes)  # undesigned (reference "design"): nothing flies yet
        return (scn if scn.reference == "design" else resolve_step(scn)), None
    if not isinstance(design, xr.Dataset):
        design = read_design(design, base, remedy)
    return resolve_step(apply_design(base, design, remedy=remedy).replace(**changes)), design


def rekey(design_ds: xr.Dataset, scenario: Scenario) -> xr.Dataset:
    """The design re-keyed for ``scenario`` after the scenario gained fields.

    Allowed only when nothing the design depends on changed: every design-relevant
    field the design recorded (attr ``scenario``) has the same value in ``scenario``,
    and every field it does not know takes its default (the behaviour the design was
    made with). Values are untouched; attrs ``design_key``, ``scenario`` and
    ``scenario_digest`` are renewed. For a maintainer adding a field to
    :class:`~aocs_lib.sim.scenario.Scenario`.

    Raises
    ------
    ValueError
        Naming the fields that differ or the new fields away from their defaults.
    """
    import dataclasses
    import json

    from aocs_lib.sim.scenario import DESIGN_INDEPENDENT

    made = json.loads(design_ds.attrs["scenario"])
    now = json.loads(scenario.to_json())
    defaults = {f.name: f.default for f in dataclasses.fields(scenario)}
    relevant = [k for k in now if k not in DESIGN_INDEPENDENT]
    differ = [k for k in relevant if k in made and made[k] != now[k]]
    moved = [
        k for k in relevant if k not in made and json.loads(json.dumps(defaults.get(k))) != now[k]
    ]
    if differ or moved:
        raise ValueError(
            f"cannot re-key: fields that differ {differ}, new fields off their defaults {moved}"
        )
    out = design_ds.copy()
    out.attrs.update(
        design_key=scenario.design_key(),
        scenario=scenario.to_json(),
        scenario_digest=scenario.digest(),
    )
    return seal_design(out)
