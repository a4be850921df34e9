"""The batched simulator: a scenario and a table of parameter sets -> an xarray Dataset.

Structure (docs/conventions.md §2.4)
---------------------
1. :func:`~aocs_lib.sim.track.build_track` computes, once per scenario and on the RK4
   half-step grid ``t_k = k h/2``, everything that is the same for every member: orbit,
   velocity relative to the atmosphere, truth and design fields (inertial), the
   reference frame ``A_RI`` with ``w_R`` and ``w_R'``, and the density.
2. :func:`aocs_lib.sim.kernel.integrate` (numba, parallel, cached) integrates the
   truth dynamics ``J~ w' = -w x J~w + M_grav(J~) + M_aero(drho rho) + M_ctrl-actual
   + M_res + M_dist`` and the kinematics ``q' = 1/2 q (x) (0, w)`` (``A_BI = A(q)``,
   ``A' = -[w]x A``) with fixed-step RK4, renormalising ``q`` after every step.
3. :func:`simulate` wraps it: parameters in (DataFrame or Dataset), Dataset out.

:func:`rhs_reference` is the same right-hand side in plain NumPy for one member,
composed of the NumPy models whose scalar twins the kernel composes; the tests check
the kernel against it.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib import limits
from aocs_lib.io import provenance
from aocs_lib.parameters import (
    CONTROL,
    INERTIA_ERRORS,
    INERTIAL_STATE,
    INITIAL_STATE,
    INPUTS,
    MISALIGNMENTS,
    PARAMETERS,
)
from aocs_lib.physics.rotations import angle_bound_jit, dcm_231, quat_from_dcm
from aocs_lib.physics.spacecraft import perturbed_inertia
from aocs_lib.physics.torques import noise_realisation
from aocs_lib.sim import kernel
from aocs_lib.sim.scenario import AUTO_STEP, Scenario
from aocs_lib.sim.stability import step_too_coarse
from aocs_lib.sim.track import Track, _scenario_key, build_track

__all__ = [
    "DEFAULT_TIMESERIES",
    "ENGINES",
    "STATUS_LONG_NAME",
    "TIMESERIES_VARIABLES",
    "Track",
    "build_track",
    "converged",
    "member_inputs",
    "psi_or_nan",
    "rhs_reference",
    "simulate",
]

#: columns a member may have: the registry's inputs and its noise realisation
_INPUT_COLUMNS = frozenset(INPUTS) | {"noise_member"}
#: a given quaternion must have |q| = 1 within this (it is used as given, not normalised)
UNIT_QUATERNION_TOL = 1e-9


@dataclass(frozen=True)
class _Series:
    """One time-series variable of :func:`simulate`: kernel column, axis, attrs."""

    column: str  # field of kernel.SERIES_FIELDS
    axis: str  # name of its last dimension
    units: str
    long_name: str
    degrees: bool = False  # stored in degrees, computed in radians


#: every time series :func:`simulate` can return, by Dataset variable name
TIMESERIES_VARIABLES = {
    "angles": _Series("angles", "angle", "deg", "2-3-1 angles of B relative to R", True),
    "torque_ideal": _Series("M_ctrl", "axis", "N m", "wanted control torque (tracking law)"),
    "torque_magnetic": _Series(
        "M_act", "axis", "N m", "control torque produced by the actuator"
    ),
    "omega_rel": _Series("w_rel", "axis", "rad/s", "body rate relative to R"),
    "quaternion": _Series(
        "q", "quat", "1", "attitude quaternion q_BI, body <- inertial (GCRS), scalar first"
    ),
    "omega": _Series("omega", "axis", "rad/s", "absolute body rate, body axes"),
}
#: what ``timeseries=`` returns unless ``timeseries_vars`` says otherwise
DEFAULT_TIMESERIES = ("angles", "torque_ideal", "torque_magnetic", "omega_rel")
#: what the ``status`` codes of :func:`simulate` mean
STATUS_LONG_NAME = (
    "0 ok, 1 diverged (non-finite or |omega_i| >= 1 rad/s), 2 lost tracking (principal "
    "angle of B relative to R beyond the scenario's lost_tracking_deg), 3 RK4 step too "
    "coarse for the member's closed loop (its psi is the integrator's, not the spacecraft's)"
)
_AXIS_LABELS = {
    "axis": (["1", "2", "3"], "body axis"),
    "angle": (["alpha", "beta", "gamma"], "2-3-1 angle of B relative to R"),
    "quat": (["q0", "q1", "q2", "q3"], "quaternion component, scalar first"),
}


def converged(ds: xr.Dataset) -> np.ndarray:
    """True for the members that converged: ``status == 0`` (:data:`kernel.STATUS_OK`)
    and a finite ψ; every table, probability, figure and search reads this one rule.

    A member that diverged (status 1) or lost tracking (status 2: its attitude ran away
    from the reference) has a ψ that covers the run only up to where it stopped, and one
    whose RK4 step is too coarse for its loop (status 3) a ψ of the integrator. Without
    a ``status`` variable a finite ψ converged.
    """
    ok = np.isfinite(ds["psi"].to_numpy())
    if "status" in ds:
        ok &= ds["status"].to_numpy() == kernel.STATUS_OK
    return ok


def psi_or_nan(ds: xr.Dataset) -> np.ndarray:
    """ψ [deg] of each member, NaN unless it :func:`converged`: what tables, histograms
    and every search take (and count: ``n_diverged``, ``n_lost``, ``n_coarse`` of
    :func:`aocs_lib.methods.statistics.worst_member`; the swarm's ``n_nonfinite``)."""
    return np.where(converged(ds), ds["psi"].to_numpy(), np.nan)


# --------------------------------------------------------------------------- members
class UnphysicalInertiaWarning(UserWarning):
    """Members whose truth inertia no real mass distribution has (triangle inequality)."""


#: variables a Dataset given as ``params`` may carry besides the inputs: what
#: :func:`simulate` and the ensemble runner write (a stored member reruns from its row)
_OUTPUT_VARIABLES = frozenset(
    {"psi", "psi_alpha", "psi_beta", "psi_gamma", "status", "q_final", "omega_final"}
    | set(TIMESERIES_VARIABLES)
)
#: scenarios already warned about (one warning per scenario and process, not per call)
_WARNED_UNPHYSICAL: set = set()


def _unknown(names, allowed) -> str:
    import difflib

    parts = []
    for c in names:
        near = difflib.get_close_matches(str(c), sorted(allowed), n=1)
        parts.append(f"{c!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    return ", ".join(parts)


def _params_frame(params, scenario=None) -> pd.DataFrame:
    """The members as a DataFrame, every input checked (the column and row named).

    Checks: known columns only (a misspelt one is refused, with the nearest name);
    numbers, finite (NaN allowed where it means "not given": the initial state);
    ``dJ > -1`` (the axis scales by ``sqrt(1 + dJ)``); ``drho >= 0``; gains ``>= 0``;
    ``noise_member`` a non-negative integer. With ``scenario``, members whose truth
    inertia breaks the triangle inequality get an :class:`UnphysicalInertiaWarning`.
    """
    if params is None or (isinstance(params, dict) and not params):
        params = pd.DataFrame(index=[0])
    if isinstance(params, xr.Dataset):
        extra = [
            k for k in params.data_vars if k not in _INPUT_COLUMNS and k not in _OUTPUT_VARIABLES
        ]
        if extra:
            raise ValueError(
                f"params Dataset has unknown variable(s) {_unknown(extra, _INPUT_COLUMNS)}; "
                f"expected some of {sorted(_INPUT_COLUMNS)} (and simulate's outputs)"
            )
        keep = [k for k in params.data_vars if k in _INPUT_COLUMNS]
        sub = params[keep]
        params = (
            sub.to_dataframe()[keep]
            if sub.sizes
            else pd.DataFrame([{k: float(sub[k]) for k in keep}])
        )
    elif isinstance(params, dict):
        params = pd.DataFrame(params, index=None if np.ndim(next(iter(params.values()))) else [0])
    if not isinstance(params, pd.DataFrame):
        raise TypeError(f"params must be a DataFrame, Dataset or dict, got {type(params)}")
    allowed = _INPUT_COLUMNS
    unknown = [c for c in params.columns if c not in allowed]
    if unknown:
        raise ValueError(
            f"unknown parameter column(s) {_unknown(unknown, allowed)}; expected some of "
            f"{sorted(allowed)}"
        )
    if len(params) < 1:
        raise ValueError("params has no rows; give at least one member")
    out = params.reset_index(drop=True).copy()
    for c in out.columns:
        if out[c].dtype.kind not in "iuf":
            raise ValueError(
                f"params column {c!r} holds {out[c].dtype} values (e.g. {out[c].iloc[0]!r}); "
                "expected numbers"
            )
    for k, par in PARAMETERS.items():
        if k not in out:
            out[k] = par.nominal
    vals = out[list(PARAMETERS)].to_numpy(float)
    if not np.all(np.isfinite(vals)):
        col, row = _first(~np.isfinite(vals), list(PARAMETERS))
        raise ValueError(
            f"params contain NaN or infinite values (column {col!r}, member {row}: "
            f"{out[col].iloc[row]!r})"
        )
    for k, par in INPUTS.items():  # each input's physical domain, as the registry declares it
        if par.domain is not None and k in out:
            _bound(out, (k,), par.domain.holds, par.domain.why)
    if "noise_member" in out:
        v = out["noise_member"].to_numpy(float)
        bad = ~(np.isfinite(v) & (v >= 0) & (v == np.round(v)))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"params column 'noise_member', member {i}: {float(v[i])!r}; expected an "
                "integer >= 0"
            )
    if scenario is not None:
        _warn_unphysical(scenario, out)
    return out


def _first(mask: np.ndarray, cols) -> tuple[str, int]:
    row, j = np.argwhere(mask)[0]
    return cols[j], int(row)


def _bound(out: pd.DataFrame, cols, ok, why: str) -> None:
    """Refuse the first member of ``cols`` where ``ok`` fails, saying ``why``."""
    for c in cols:
        v = out[c].to_numpy(float)
        bad = ~ok(v)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"params column {c!r}, member {i}: {float(v[i])!r}; {why} ({int(bad.sum())} such "
                "member(s))"
            )


def _warn_unphysical(scn: Scenario, p: pd.DataFrame) -> None:
    import warnings

    _, Jt = perturbed_inertia(
        scn.inertia, p[list(INERTIA_ERRORS)].to_numpy(float), p[list(MISALIGNMENTS)].to_numpy(float)
    )
    m = np.linalg.eigvalsh(Jt)
    bad = m[:, 0] + m[:, 1] < m[:, 2] * (1.0 - 1e-9)
    key = scn.digest()
    if bad.any() and key not in _WARNED_UNPHYSICAL:
        _WARNED_UNPHYSICAL.add(key)
        i = int(np.flatnonzero(bad)[0])
        warnings.warn(
            f"simulate: {int(bad.sum())} of {len(p)} member(s) of scenario {scn.name!r} have a "
            f"truth inertia that breaks the triangle inequality J1 + J2 >= J3 (member {i}: "
            f"principal moments {np.round(m[i], 6).tolist()} kg m^2), which no real mass "
            "distribution has; they are integrated as given. Narrow the scenario's dJ bounds "
            "to keep every member physical (warned once per scenario)",
            UnphysicalInertiaWarning,
            stacklevel=3,
        )


@dataclass(frozen=True, eq=False)
class MemberInputs:
    J: np.ndarray  # (M, 3, 3) truth inertia
    J_inv: np.ndarray
    drho: np.ndarray
    k_omega: np.ndarray
    k_d: np.ndarray
    q0: np.ndarray  # (M, 4)
    w0: np.ndarray  # (M, 3)
    noise_index: np.ndarray  # (M,) int64 index into the noise arrays
    dist_u: np.ndarray  # (R, n_hold, 3)
    m_res: np.ndarray  # (R, 3)


def _given(params: pd.DataFrame, names) -> np.ndarray:
    """(M, len(names)) bool: the column exists and the member's value is not NaN."""
    M = len(params)
    return np.stack(
        [params[k].notna().to_numpy() if k in params else np.zeros(M, bool) for k in names],
        axis=1,
    )


def _initial_state(params: pd.DataFrame, track: Track):
    """Initial ``q_BI`` (M, 4) and absolute body rate (M, 3) [rad/s] of every member.

    A member gives its initial state relative to R (:data:`INITIAL_STATE`: 2-3-1 angles
    of B relative to R [deg] and the rate relative to R [rad/s], zero when not given),
    or in inertial terms (:data:`INERTIAL_STATE`: all of ``init_q0..init_q3`` and
    ``init_omega_x..init_omega_z``), never both; NaN means "not given".
    """
    rel, inr = list(INITIAL_STATE), list(INERTIAL_STATE)
    rel_given, inr_given = _given(params, rel), _given(params, inr)
    inertial = inr_given.any(axis=1)
    members = lambda mask: np.flatnonzero(mask).tolist()  # noqa: E731
    partial = inertial & ~inr_given.all(axis=1)
    if partial.any():
        m = members(partial)
        missing = [k for j, k in enumerate(inr) if not inr_given[m[0], j]]
        raise ValueError(
            f"member(s) {m} give only part of the inertial initial state (member {m[0]} "
            f"lacks {missing}); give all of {inr} or none"
        )
    mixed = inertial & rel_given.any(axis=1)
    if mixed.any():
        m = members(mixed)
        both = [k for j, k in enumerate(rel) if rel_given[m[0], j]]
        raise ValueError(
            f"member(s) {m} give the initial state both relative to R ({both}) and in "
            f"inertial terms ({inr[:4]}, {inr[4:]}); give one form per member"
        )
    # relative form: B = D0 R with D0 the 2-3-1 matrix of the angles, w = D0 w_R + w_rel
    angles, rates = rel[:3], rel[3:]
    M = len(params)
    init = np.zeros((M, 3))
    for i, k in enumerate(angles):
        if k in params:
            init[:, i] = np.radians(np.where(rel_given[:, i], params[k].to_numpy(float), 0.0))
    D0 = dcm_231(init[:, 0], init[:, 1], init[:, 2])
    A0 = D0 @ track.A_RI[0]
    q0 = quat_from_dcm(A0)
    w0 = np.einsum("mij,j->mi", D0, track.w_R[0])
    for i, k in enumerate(rates):
        if k in params:
            w0[:, i] += np.where(rel_given[:, 3 + i], params[k].to_numpy(float), 0.0)
    if inertial.any():
        q = params[inr[:4]].to_numpy(float)[inertial]
        w = params[inr[4:]].to_numpy(float)[inertial]
        norm = np.linalg.norm(q, axis=1)
        bad = ~(np.abs(norm - 1.0) <= UNIT_QUATERNION_TOL) | ~np.isfinite(w).all(axis=1)
        if bad.any():
            m = np.flatnonzero(inertial)[bad].tolist()
            raise ValueError(
                f"member(s) {m}: {inr[:4]} must be a unit quaternion (|q| = 1 within "
                f"{UNIT_QUATERNION_TOL:g}; member {m[0]} has |q| = {norm[bad][0]!r}) and "
                f"{inr[4:]} finite; the state is used as given, not normalised"
            )
        q0[inertial] = q
        w0[inertial] = w
    return q0, w0


def member_inputs(scn: Scenario, params: pd.DataFrame, track: Track, seed=None) -> MemberInputs:
    """Per-member arrays: truth inertia, gains, initial state, noise realisations.

    The initial state comes relative to R or in inertial terms (:func:`_initial_state`).

    Noise (docs/conventions.md §2.4): realisation ``j`` is drawn from ``SeedSequence([seed, j])``;
    by default every member uses realisation 0 (common random numbers), with
    ``noise="per_member"`` member ``i`` uses realisation ``noise_member`` (default
    its row number), so a member reruns alone from its stored parameters.
    """
    seed = scn.seed if seed is None else int(seed)
    M = len(params)
    dJd = params[list(INERTIA_ERRORS)].to_numpy(float)
    dphi = params[list(MISALIGNMENTS)].to_numpy(float)
    _, Jt = perturbed_inertia(scn.inertia, dJd, dphi)
    Jt = np.ascontiguousarray(Jt)
    kw = params["k_omega"].to_numpy(float) if "k_omega" in params else np.full(M, scn.k_omega_N_m_s)
    kd = params["k_d"].to_numpy(float) if "k_d" in params else np.full(M, scn.k_d_N_m)
    q0, w0 = _initial_state(params, track)
    hold = int(round(scn.disturbance_hold_s / scn.step_s))
    n_hold = -(-scn.n_steps // hold)
    if scn.noise == "common":
        real = np.zeros(1, dtype=np.int64)
        noise_index = np.zeros(M, dtype=np.int64)
    else:
        ids = (
            params["noise_member"].to_numpy(np.int64)
            if "noise_member" in params
            else np.arange(M, dtype=np.int64)
        )
        real, noise_index = np.unique(ids, return_inverse=True)
        noise_index = noise_index.astype(np.int64)
    dist_u = np.zeros((len(real), n_hold, 3))
    m_res = np.zeros((len(real), 3))
    for j, rid in enumerate(real):
        m_res[j], dist_u[j] = noise_realisation(
            seed, rid, n_hold, scn.random_torque_fraction, scn.residual_dipole_A_m2
        )
    return MemberInputs(
        J=Jt,
        J_inv=np.ascontiguousarray(np.linalg.inv(Jt)),
        # writable C-contiguous copies, so every call hits one compiled signature
        drho=np.array(params["drho"].to_numpy(float)),
        k_omega=np.array(kw, dtype=float),
        k_d=np.array(kd, dtype=float),
        q0=np.ascontiguousarray(q0),
        w0=np.ascontiguousarray(w0),
        noise_index=noise_index,
        dist_u=np.ascontiguousarray(dist_u),
        m_res=np.ascontiguousarray(m_res),
    )


# --------------------------------------------------------------------------- kernel
def _flags(scn: Scenario) -> int:
    return (
        kernel.FLAG_GRAV * scn.gravity_gradient
        + kernel.FLAG_AERO * scn.aerodynamic
        + kernel.FLAG_DIST * scn.random_torque
        + kernel.FLAG_RES * scn.residual_dipole
        + kernel.FLAG_IDEAL * (scn.actuator == "ideal")
        + kernel.FLAG_CLIP * (scn.saturation == "clip")
        + kernel.FLAG_NONE * (scn.actuator == "none")
    )


@functools.lru_cache(maxsize=8)
def _packed(key: str):
    """Kernel-layout shared array and model constants of a scenario (cached with the track)."""
    scn = Scenario(**json.loads(key))
    track = build_track(scn)
    K = track.t.shape[0]
    shared = kernel.pack_shared(
        r=track.r,
        v_rel=track.v_rel,
        B_truth=track.B_truth,
        B_measured=track.B_truth if scn.measured_field == "truth" else track.B_design,
        A_RI=track.A_RI.reshape(K, 9),
        w_R=track.w_R,
        w_R_dot=track.w_R_dot,
        rho=track.rho,
    )
    model = kernel.Model(
        flags=int(_flags(scn)),
        mu=float(scn.mu_m3_s2),
        J=np.ascontiguousarray(scn.inertia.ravel(), dtype=float),
        eps=float(scn.specular_fraction),
        v_ratio=float(scn.reemission_speed_ratio),
        m_max=float(scn.dipole_limit_A_m2),
        faces=kernel.pack_faces(
            normal=track.faces_n, area=track.faces_area, centre=track.faces_rc
        ),
    )
    return shared, model


def histogram_bins(bin_deg: float) -> np.ndarray:
    """Lower edges [deg] of the error histogram: ``0, w, 2w, ...`` below 180 deg.

    The last bin ``[edge, 180]`` is closed (the error never exceeds 180 deg).
    """
    if not (math.isfinite(bin_deg) and 0 < bin_deg <= 180):
        raise ValueError(f"angle_histogram_deg = {bin_deg}; expected 0 < width <= 180 [deg]")
    return bin_deg * np.arange(limits.check_histogram_bins(bin_deg))


def _check_sizes(scn: Scenario, members: int, timeseries, angle_histogram_deg) -> None:
    """Refuse outputs too large for memory before anything is built (aocs_lib.limits)."""
    if timeseries is not None:
        limits.check_timeseries(timeseries, scn.step_s, scn.n_steps, members)
    if angle_histogram_deg is not None:
        histogram_bins(angle_histogram_deg)


#: where :func:`simulate` integrates: numba on the CPU cores, or a CUDA GPU
ENGINES = ("cpu", "cuda")


def _run_kernel(
    scn: Scenario, track: Track, mi: MemberInputs, decimate_s=None, bins_deg=None, engine="cpu"
):
    """Pack the members, run :func:`kernel.integrate`, return its outputs for M members."""
    M = mi.J.shape[0]
    h = scn.step_s
    dec, n_out = 1, 0
    if decimate_s is not None:
        dec = max(1, int(round(decimate_s / h)))
        n_out = scn.n_steps // dec + 1
    shared, model = _packed(_scenario_key(scn))
    idx = kernel.pad_members(M)  # the tail block repeats the last member
    Mp = idx.size
    stepping = kernel.Stepping(
        h=float(h),
        n_steps=int(scn.n_steps),
        settle_step=scn.settle_step,
        decimate=int(dec),
        hold=int(round(scn.disturbance_hold_s / h)),
        trace_lost=1.0 + 2.0 * math.cos(math.radians(scn.lost_tracking_deg)),
        bins=np.array(
            [angle_bound_jit(e) for e in np.radians(() if bins_deg is None else bins_deg)],
            dtype=float,
        ).reshape(-1, 3),
    )
    members = kernel.Members(
        params=kernel.pack_members(
            J=mi.J[idx], J_inv=mi.J_inv[idx], drho=mi.drho[idx], k_omega=mi.k_omega[idx],
            k_d=mi.k_d[idx],
        ),
        q0=np.ascontiguousarray(mi.q0[idx], dtype=float),
        w0=np.ascontiguousarray(mi.w0[idx], dtype=float),
        noise_index=np.ascontiguousarray(mi.noise_index[idx], dtype=np.int64),
    )
    noise = kernel.Noise(u_dist=mi.dist_u, m_res=mi.m_res)
    out = kernel.Outputs(
        max_angles=np.zeros((Mp, 3)),
        status=np.zeros(Mp, dtype=np.int8),
        q=np.zeros((Mp, 4)),
        omega=np.zeros((Mp, 3)),
        series=np.full((Mp, n_out, kernel.N_SERIES), np.nan),
        histogram=np.zeros((Mp, stepping.bins.shape[0]), dtype=np.int32),
    )
    if engine == "cuda":
        from aocs_lib.sim import gpu

        gpu.integrate(stepping, model, shared, members, noise, out)
    else:
        kernel.integrate(stepping, model, shared, members, noise, out)
    return kernel.Outputs(*(a[:M] for a in out)), dec


def _timeseries_names(timeseries_vars):
    if timeseries_vars is None:
        return DEFAULT_TIMESERIES
    names = tuple(TIMESERIES_VARIABLES) if timeseries_vars == "all" else tuple(timeseries_vars)
    unknown = [n for n in names if n not in TIMESERIES_VARIABLES]
    if unknown:
        raise ValueError(
            f"unknown time series {unknown}; expected some of {list(TIMESERIES_VARIABLES)} "
            "or 'all'"
        )
    return names


def _time_coords(scn: Scenario, t: np.ndarray) -> dict:
    """``time`` [s since epoch] and ``utc`` (datetime64[ns]) coordinates for times ``t``."""
    epoch = pd.Timestamp(scn.epoch).tz_convert("UTC").tz_localize(None).to_datetime64()
    utc = epoch.astype("datetime64[ns]") + np.round(t * 1e9).astype("timedelta64[ns]")
    return {
        "time": ("time", t, {"units": "s", "long_name": "time since epoch"}),
        # no units attr: a datetime64's unit is its dtype (and CF encoding writes its own)
        "utc": ("time", utc, {"long_name": f"UTC (epoch {scn.epoch} + time)"}),
    }


def simulate(
    scenario: Scenario,
    params=None,
    *,
    timeseries=None,
    timeseries_vars=None,
    seed=None,
    return_final=False,
    angle_histogram_deg=None,
    engine="cpu",
) -> xr.Dataset:
    """Integrate every member (row of ``params``) over the scenario.

    Parameters
    ----------
    scenario : Scenario
    params : DataFrame, Dataset or dict, optional
        One row per member with columns of :data:`aocs_lib.parameters.PARAMETERS`
        (missing columns take nominal values), optionally ``k_omega``, ``k_d`` (per-member
        gains), the initial state and ``noise_member``. ``None`` runs the nominal
        spacecraft once. The initial state is either relative to the reference frame R
        (:data:`~aocs_lib.parameters.INITIAL_STATE`: ``init_alpha_deg`` ..
        ``init_gamma_deg`` [deg], 2-3-1 angles of B relative to R, and ``init_wx`` ..
        ``init_wz`` [rad/s], body rate relative to R; zero when not given), or inertial
        (:data:`~aocs_lib.parameters.INERTIAL_STATE`: ``init_q0`` .. ``init_q3``, the
        unit quaternion ``q_BI`` body <- inertial (GCRS), scalar first, and
        ``init_omega_x`` .. ``init_omega_z`` [rad/s], the absolute body rate in body
        axes: all seven). A member may not mix the two forms; NaN means "not given".
    timeseries : float, optional
        Store time series decimated to this interval [s] (dimension ``time`` with
        coordinates ``time`` [s since epoch] and ``utc``).
    timeseries_vars : sequence of str or "all", optional
        Which time series (names of :data:`TIMESERIES_VARIABLES`); default
        :data:`DEFAULT_TIMESERIES`: ``angles`` (2-3-1 angles of B relative to R),
        ``torque_ideal``, ``torque_magnetic``, ``omega_rel``. Add ``quaternion``
        (``q_BI``, body <- inertial, scalar first) and ``omega`` (absolute body rate,
        body axes [rad/s]) for the state in the terms other engines use, e.g.
        ``timeseries_vars=DEFAULT_TIMESERIES + ("quaternion", "omega")`` or ``"all"``.
    seed : int, optional
        Noise seed (default ``scenario.seed``).
    return_final : bool
        Also return the final quaternion ``q_BI`` and rate (used by the monodromy).
    angle_histogram_deg : float, optional
        Also return ``angle_histogram`` (member, angle_bin): how many of the member's
        samples of the error ``e(t) = max(|alpha|, |beta|, |gamma|)`` (2-3-1 angles of B
        relative to R) fell in each bin of this width [deg] (P1: 0.5), bins
        ``[lo, lo + w)`` from 0 to 180 deg (the last closed). The samples are those of
        ``psi``: every RK4 step from :attr:`Scenario.settle_step` on (``t >=
        settle_time_s``, i.e. ``settle_s`` plus ``settle_orbits`` periods) while the
        member is alive; a full run has ``angle_histogram_samples`` of them (attr), a
        member that stopped (status 1 or 2) fewer, one whose step is too coarse (status
        3) none. O(bins) memory per member, whatever the duration: the ECSS temporal and
        mixed interpretations of a whole ensemble come from these
        (:func:`aocs_lib.methods.statistics.ecss_from_histograms`).
    engine : {"cpu", "cuda"}
        ``"cpu"``: the numba kernel on the CPU cores (:mod:`aocs_lib.sim.kernel`);
        ``"cuda"``: one GPU thread per member (:mod:`aocs_lib.sim.gpu`, numba's CUDA
        target), the same physics; summaries only (no ``timeseries``), results equal to
        the CPU's to rounding.

    Returns
    -------
    xarray.Dataset
        Dimension ``member``; ``psi`` [deg] = max over ``t >= settle_time_s``
        (``settle_s`` + ``settle_orbits``) of ``max(|alpha|, |beta|, |gamma|)``
        (docs/conventions.md §2.2) at every RK4 step, per-axis maxima,
        ``status``: 0 ok; 1 diverged (a non-finite state or ``|omega_i| >= 1 rad/s``; the
        sample where it is found is not counted); 2 lost tracking (the principal angle
        of B relative to R exceeded the scenario's ``lost_tracking_deg``, default 90:
        past it the tracking law's restoring torque ``2 k_d sin(theta)`` weakens as
        the error grows, and a member there goes on to tumble); 3 step too coarse (the
        RK4 step lies beyond the stability region of the member's closed loop, so its
        integration is not to be trusted whatever it gave: :mod:`aocs_lib.sim.stability`;
        its numbers are kept as computed). The angles cover the
        run until the member stopped (for status 2 including the sample of the loss);
        ``psi`` is NaN when no sample was counted (e.g. diverged at ``t = 0``). Treat
        only status 0 as a result (:func:`aocs_lib.studies.common.psi_or_nan`).
    """
    scn = scenario
    if scn.step_s == AUTO_STEP:  # the converged step (cached per scenario)
        from aocs_lib.sim.convergence import resolve_step

        scn = resolve_step(scn)
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}; expected one of {ENGINES}")
    if engine == "cuda" and timeseries is not None:
        raise ValueError("engine='cuda' returns summaries only; use engine='cpu' for "
                         f"timeseries={timeseries}")
    names = _timeseries_names(timeseries_vars) if timeseries is not None else ()
    p = _params_frame(params, scn)
    _check_sizes(scn, len(p), timeseries, angle_histogram_deg)
    track = build_track(scn)
    mi = member_inputs(scn, p, track, seed)
    bins_deg = None if angle_histogram_deg is None else histogram_bins(angle_histogram_deg)
    out, dec = _run_kernel(scn, track, mi, timeseries, bins_deg, engine)
    coarse = step_too_coarse(mi.J, mi.k_omega, mi.k_d, scn.step_s, scn.actuator)
    out.status[coarse] = kernel.STATUS_COARSE  # whatever the kernel made of it: not physics
    out.histogram[coarse] = 0  # no sample of such a member is within any bound
    M = len(p)
    deg = np.degrees(out.max_angles)
    seed_used = scn.seed if seed is None else int(seed)
    ds = xr.Dataset(
        coords={"member": ("member", np.arange(M), {"units": "1", "long_name": "member index"})}
    )
    for k, par in PARAMETERS.items():
        ds[k] = ("member", p[k].to_numpy(float), {"units": par.unit, "long_name": par.long_name})
    for k, v in (("k_omega", mi.k_omega), ("k_d", mi.k_d)):
        ds[k] = ("member", v, {"units": CONTROL[k].unit, "long_name": CONTROL[k].long_name})
    for i, ax in enumerate(("alpha", "beta", "gamma")):
        ds[f"psi_{ax}"] = (
            "member",
            deg[:, i],
            {"units": "deg", "long_name": f"max |{ax}| of B relative to R (2-3-1)"},
        )
    ds["psi"] = (
        "member",
        deg.max(axis=1),
        {"units": "deg", "long_name": "worst relative attitude angle over the run (P1 psi)"},
    )
    ds["status"] = ("member", out.status, {"units": "1", "long_name": STATUS_LONG_NAME})
    if bins_deg is not None:
        w = float(angle_histogram_deg)
        hi = np.minimum(bins_deg + w, 180.0)
        ds = ds.assign_coords(
            angle_bin=("angle_bin", bins_deg, {"units": "deg", "long_name": "lower bin edge"}),
            angle_bin_hi=("angle_bin", hi, {"units": "deg", "long_name": "upper bin edge"}),
        )
        ds["angle_histogram"] = (
            ("member", "angle_bin"),
            out.histogram,
            {
                "units": "1",
                "long_name": "RK4 steps (t >= settle_time_s, member alive) with max(|alpha|, "
                "|beta|, |gamma|) of B relative to R in [angle_bin, angle_bin_hi)",
                "angle_histogram_deg": w,
                "angle_histogram_samples": int(scn.psi_samples),
            },
        )
    if return_final:
        ds["q_final"] = (
            ("member", "quat"),
            out.q,
            {"units": "1", "long_name": "final q_BI (scalar first)"},
        )
        ds["omega_final"] = (
            ("member", "axis"),
            out.omega,
            {"units": "rad/s", "long_name": "final body rate"},
        )
    if timeseries is not None:
        ts = out.series
        t_out = scn.step_s * dec * np.arange(ts.shape[1])
        ds = ds.assign_coords(_time_coords(scn, t_out))
        for name in names:
            var = TIMESERIES_VARIABLES[name]
            cols = kernel.SER._asdict()[var.column]
            width = dict(kernel.SERIES_FIELDS)[var.column]
            values = ts[:, :, cols : cols + width]
            ds[name] = (
                ("member", "time", var.axis),
                np.degrees(values) if var.degrees else values,
                {"units": var.units, "long_name": var.long_name},
            )
    ds = ds.assign_coords(
        {
            d: (d, lab, {"units": "1", "long_name": name})
            for d, (lab, name) in _AXIS_LABELS.items()
            if d in ds.dims
        }
    )
    ds.attrs.update(provenance(scn, seed=seed_used, noise=scn.noise, step_s=scn.step_s,
                               engine=engine))
    return ds


# --------------------------------------------------------------------------- reference
def rhs_reference(scn: Scenario, track: Track, mi: MemberInputs, m: int, k: int, q, w, u_dist=None):
    """Plain-NumPy right-hand side for member ``m`` at half-step ``k`` (tests only).

    Returns ``dq, dw, M_ctrl, M_actual, omega_rel``.
    """
    from aocs_lib.physics.control import allocate_dipole, saturate_dipole, tracking_torque
    from aocs_lib.physics.rotations import rotation_from_quat
    from aocs_lib.physics.torques import aerodynamic_torque, gravity_gradient_torque

    A = rotation_from_quat(q)  # the rotation of q / |q| (RK4 stage quaternions are not unit)
    r_b = A @ track.r[k]
    B_b = A @ track.B_truth[k]
    Bm_b = A @ (track.B_truth[k] if scn.measured_field == "truth" else track.B_design[k])
    D = A @ track.A_RI[k].T
    zero = np.zeros(3)
    mu = scn.mu_m3_s2
    Mg_t = gravity_gradient_torque(r_b, mi.J[m], mu) if scn.gravity_gradient else zero
    Mg_n = gravity_gradient_torque(r_b, scn.inertia, mu) if scn.gravity_gradient else zero
    Ma = (
        aerodynamic_torque(
            A @ track.v_rel[k],
            track.rho[k],
            track.faces_n,
            track.faces_area,
            track.faces_rc,
            scn.specular_fraction,
            scn.reemission_speed_ratio,
        )
        if scn.aerodynamic
        else zero
    )
    Mc, w_rel = tracking_torque(
        w, D, track.w_R[k], track.w_R_dot[k], scn.inertia, mi.k_omega[m], mi.k_d[m], Mg_n, Ma
    )
    if scn.actuator == "none":
        Mu = zero
    elif scn.actuator == "ideal":
        Mu = Mc
    else:
        mdip = allocate_dipole(Mc, Bm_b, np.inf)
        mdip = saturate_dipole(mdip, scn.dipole_limit_A_m2, scn.saturation)
        Mu = np.cross(mdip, B_b)
    T = Mu + Mg_t + mi.drho[m] * Ma
    if scn.residual_dipole:
        T = T + np.cross(mi.m_res[mi.noise_index[m]], B_b)
    if scn.random_torque:
        T = T + (u_dist if u_dist is not None else zero) * np.linalg.norm(Mg_t)
    dw = np.linalg.solve(mi.J[m], T - np.cross(w, mi.J[m] @ w))
    q0, qv = q[0], np.asarray(q[1:])
    dq = 0.5 * np.concatenate([[-qv @ w], q0 * w + np.cross(qv, w)])
    return dq, dw, Mc, Mu, w_rel
