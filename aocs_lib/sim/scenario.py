"""The simulation scenario: one frozen dataclass with every input of a P1 run.

``load_scenario("drobysheva2025")`` reads ``data/scenarios/drobysheva2025.toml``
(P1 tables 1-2, SPEC §4.1).  Fields are SI or carry their unit in the name.
``scenario.replace(**changes)`` returns a validated copy.

Where P1 is silent the file states our choice: epoch 2024-01-01T00:00Z, u0 = 0,
step 2 s (see ``docs/convergence.md``), gains and reference from the design file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aocs_lib.io import data_path
from aocs_lib.physics.orbit import MU_EARTH, R_EARTH

__all__ = ["Scenario", "load_scenario"]

_CHOICES = {
    "saturation": ("scale", "clip"),
    "density_model": ("constant", "exponential"),
    "truth_field": ("igrf", "dipole"),
    "noise": ("common", "per_member"),
    "actuator": ("magnetorquer", "ideal", "none"),
    "measured_field": ("truth", "design"),
    "reference": ("design", "zero", "given"),
}


def _tuple(x, n=None):
    t = tuple(float(v) for v in np.ravel(x))
    if n is not None and len(t) != n:
        raise ValueError(f"expected {n} values, got {len(t)}")
    return t


@dataclass(frozen=True)
class Scenario:
    """All inputs of a P1 simulation (SPEC §4.1).

    Attributes (units in names; angles in degrees only at this boundary)
    ----------
    name, epoch : scenario label; UTC epoch (ISO string), ``t = 0``.
    altitude_km, inclination_deg, raan_deg, u0_deg : circular orbit elements.
    j2, eps_j2_m5_s2 : J2 in the truth orbit, ``eps = 3/2 J2 mu R^2``.
    mu_m3_s2, earth_radius_m : gravitational parameter and equatorial radius of the Earth
        (default WGS-84), used by the orbit, the gravity gradient (truth and the
        controller's model) and the altitude; ``eps_j2_m5_s2`` is given on its own.
    duration_orbits, step_s, settle_s : run length [orbital periods], RK4 step [s],
        start of the psi window [s].
    inertia_kg_m2 : principal (nominal) inertia, 3 values or a 3x3 tensor (row-major 9).
    size_m, com_offset_m, mass_kg : box geometry, CoM offset from the geometric centre.
    dipole_limit_A_m2, saturation : magnetorquer limit per axis and saturation mode.
    density_kg_m3, density_model, scale_height_km : atmosphere.
    specular_fraction, reemission_speed_ratio, corotating_atmosphere : P1 eq. (18).
    truth_field, igrf_degree : geomagnetic field acting on the spacecraft.
    gravity_gradient, aerodynamic, random_torque, residual_dipole : torque switches.
    random_torque_fraction, disturbance_hold_s, residual_dipole_A_m2 : their sizes.
    noise, seed : common random numbers ("common") or a realisation per member.
    actuator, measured_field : "magnetorquer", "ideal" (torque = tracking law) or "none"
        (passive body); field the controller uses.
    k_omega_N_m_s, k_d_N_m : gains of the tracking law (P1 eq. 7).
    reference, reference_coeffs_deg : P1 eq. (15) coefficients (a1..a4, b1..b4, g1..g4).
    design_file : design Dataset (relative to ``data/``) used when reference="design".
    """

    name: str = "custom"
    epoch: str = "2024-01-01T00:00:00Z"
    altitude_km: float = 545.7635
    inclination_deg: float = 97.7125
    raan_deg: float = 141.5575
    u0_deg: float = 0.0
    j2: bool = True
    eps_j2_m5_s2: float = 2.63326922072e25
    mu_m3_s2: float = MU_EARTH
    earth_radius_m: float = R_EARTH
    duration_orbits: float = 6.0
    step_s: float = 2.0
    settle_s: float = 0.0
    inertia_kg_m2: tuple = (0.14, 0.125, 0.09)
    size_m: tuple = (0.10, 0.20, 0.30)
    com_offset_m: tuple = (0.0, 0.01, 0.0)
    mass_kg: float = 8.0
    dipole_limit_A_m2: float = 1.0
    saturation: str = "scale"
    density_kg_m3: float = 4.3e-13
    density_model: str = "constant"
    scale_height_km: float = 65.0
    specular_fraction: float = 0.1
    reemission_speed_ratio: float = 0.1
    corotating_atmosphere: bool = True
    truth_field: str = "igrf"
    igrf_degree: int = 13
    gravity_gradient: bool = True
    aerodynamic: bool = True
    random_torque: bool = True
    random_torque_fraction: float = 0.1
    disturbance_hold_s: float = 10.0
    residual_dipole: bool = True
    residual_dipole_A_m2: float = 2e-5
    noise: str = "common"
    seed: int = 20250406
    actuator: str = "magnetorquer"
    measured_field: str = "truth"
    k_omega_N_m_s: float = 1.0e-3
    k_d_N_m: float = 1.0e-5
    reference: str = "given"
    reference_coeffs_deg: tuple = field(default=(0.0,) * 12)
    design_file: str = ""

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        for k in ("size_m", "com_offset_m"):
            set_(k, _checked_tuple(k, getattr(self, k), 3))
        set_(
            "reference_coeffs_deg",
            _checked_tuple("reference_coeffs_deg", self.reference_coeffs_deg, 12),
        )
        J = np.asarray(self.inertia_kg_m2, dtype=float)
        if J.size == 3:
            J = np.diag(J.ravel())
        if J.shape not in ((3, 3), (9,)):
            raise ValueError(f"inertia_kg_m2 has {J.size} values; expected 3 (principal) or 9")
        J = J.reshape(3, 3)
        if not np.allclose(J, J.T) or np.any(np.linalg.eigvalsh(0.5 * (J + J.T)) <= 0):
            raise ValueError(f"inertia_kg_m2 = {J.tolist()} is not symmetric positive definite")
        set_("inertia_kg_m2", tuple(J.ravel().tolist()))
        for k, allowed in _CHOICES.items():
            if getattr(self, k) not in allowed:
                raise ValueError(f"{k} = {getattr(self, k)!r}; expected one of {allowed}")
        positive = (
            "altitude_km",
            "duration_orbits",
            "step_s",
            "mass_kg",
            "dipole_limit_A_m2",
            "scale_height_km",
            "disturbance_hold_s",
            "k_omega_N_m_s",
            "k_d_N_m",
            "mu_m3_s2",
            "earth_radius_m",
        )
        for k in positive:
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} = {v}; expected a finite value > 0")
        nonneg = (
            "density_kg_m3",
            "settle_s",
            "random_torque_fraction",
            "residual_dipole_A_m2",
            "eps_j2_m5_s2",
            "reemission_speed_ratio",
        )
        for k in nonneg:
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{k} = {v}; expected a finite value >= 0")
        if not 0.0 <= self.specular_fraction <= 1.0:
            raise ValueError(f"specular_fraction = {self.specular_fraction}; expected in [0, 1]")
        ratio = self.disturbance_hold_s / self.step_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"step_s = {self.step_s} does not divide disturbance_hold_s = "
                f"{self.disturbance_hold_s}; the random torque must switch on step boundaries"
            )
        if self.settle_s >= self.duration_s:
            raise ValueError(
                f"settle_s = {self.settle_s} is not before the end of the run "
                f"({self.duration_s:.1f} s)"
            )
        if not 1 <= int(self.igrf_degree) <= 13:
            raise ValueError(f"igrf_degree = {self.igrf_degree}; expected 1..13")

    # ------------------------------------------------------------------ derived
    @property
    def radius_m(self) -> float:
        """Orbit radius [m] (``earth_radius_m`` + altitude)."""
        return self.earth_radius_m + 1e3 * self.altitude_km

    @property
    def orbital_rate(self) -> float:
        """Circular orbital rate ``sqrt(mu/r^3)`` [rad/s]."""
        return math.sqrt(self.mu_m3_s2 / self.radius_m**3)

    @property
    def orbital_period_s(self) -> float:
        return 2 * math.pi / self.orbital_rate

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps covering ``duration_orbits``."""
        return int(round(self.duration_orbits * self.orbital_period_s / self.step_s))

    @property
    def duration_s(self) -> float:
        return self.n_steps * self.step_s

    @property
    def inertia(self) -> np.ndarray:
        """Nominal inertia tensor (3, 3) [kg m^2]."""
        return np.array(self.inertia_kg_m2).reshape(3, 3)

    @property
    def reference_coeffs(self) -> np.ndarray:
        """Reference-motion coefficients (3, 4) [rad]: rows alpha, beta, gamma."""
        if self.reference == "zero":
            return np.zeros((3, 4))
        return np.radians(np.array(self.reference_coeffs_deg)).reshape(3, 4)

    def replace(self, **changes) -> Scenario:
        """Validated copy with ``changes`` applied; unknown names raise ``ValueError``."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown scenario field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def digest(self) -> str:
        """Short SHA-256 of the scenario JSON (identifies stores and caches)."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]


def _checked_tuple(name, value, n):
    try:
        return _tuple(value, n)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


def load_scenario(name_or_path="drobysheva2025", **changes) -> Scenario:
    """Read a scenario TOML (by name from ``data/scenarios/`` or by path).

    Sections only group keys; every key must be a :class:`Scenario` field.
    With ``reference = "design"`` the reference coefficients and gains come from
    ``design_file`` (a Dataset written by :mod:`aocs_lib.design`) when it exists;
    otherwise the TOML's own values are used and a warning says so.

    Parameters
    ----------
    name_or_path : str or Path
    **changes : overrides applied after reading (validated).
    """
    p = Path(name_or_path)
    if not p.suffix:
        p = data_path("scenarios", f"{name_or_path}.toml")
    if not p.exists():
        raise FileNotFoundError(f"scenario file {p} not found")
    raw = tomllib.loads(p.read_text())
    flat: dict = {}
    for k, v in raw.items():
        items = v.items() if isinstance(v, dict) else [(k, v)]
        for kk, vv in items:
            if kk in flat:
                raise ValueError(f"{p.name}: key {kk!r} given twice")
            flat[kk] = vv
    known = {f.name for f in dataclasses.fields(Scenario)}
    unknown = set(flat) - known
    if unknown:
        raise ValueError(f"{p.name}: unknown scenario key(s) {sorted(unknown)}")
    for k in ("inertia_kg_m2", "size_m", "com_offset_m", "reference_coeffs_deg"):
        if k in flat:
            flat[k] = tuple(np.ravel(flat[k]).tolist())
    flat.update({k: v for k, v in changes.items() if k in known})
    bad = set(changes) - known
    if bad:
        raise ValueError(f"unknown scenario field(s) {sorted(bad)}")
    if flat.get("reference") == "design":
        flat = _apply_design(flat, changes)
    return Scenario(**flat)


def _apply_design(flat: dict, changes: dict) -> dict:
    path = data_path(flat.get("design_file", ""))
    if not flat.get("design_file") or not path.is_file():
        warnings.warn(
            f"design file {path} not found; using the scenario's own reference "
            "coefficients and gains",
            stacklevel=3,
        )
        return flat
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        if "reference_coeffs_deg" not in changes:
            flat["reference_coeffs_deg"] = tuple(
                float(x) for x in np.ravel(ds["reference_coeffs"].values)
            )
        if "k_omega_N_m_s" not in changes:
            flat["k_omega_N_m_s"] = float(ds["k_omega"].values)
        if "k_d_N_m" not in changes:
            flat["k_d_N_m"] = float(ds["k_d"].values)
    return flat
