"""Spacecraft properties: inertia, its perturbation, and the 6U box geometry.

P1 tables 1-2: a 0.10 x 0.20 x 0.30 m box along body x1, x2, x3 with
``J = diag(0.14, 0.125, 0.09)`` kg m² and the centre of mass offset ``c = (0, 0.01, 0)`` m
from the geometric centre.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from aocs_lib.parameters import INERTIA_ERRORS, PARAMETERS
from aocs_lib.physics.rotations import dcm_231

__all__ = [
    "BoxFaces",
    "BoxGeometry",
    "perturbed_inertia",
    "validate_inertia",
]

def perturbed_inertia(J, dJ_diag, dphi_deg):
    """Inertia tensor with erroneous principal moments and misaligned principal axes.

    ``dJ = diag(sqrt(1 + dJ11), sqrt(1 + dJ22), sqrt(1 + dJ33)) @ D(dphi1, dphi2, dphi3)``
    and ``J_pert = dJ.T @ J @ dJ``, with ``D`` the 2-3-1 DCM of P1 eq. (3): ``dphi1`` is
    the angle about body axis 2, ``dphi2`` about axis 3, ``dphi3`` about axis 1.

    Parameters
    ----------
    J : (3,) or (..., 3, 3) array
        Nominal inertia tensor, or its principal moments [kg m²].
    dJ_diag : (..., 3) array
        Relative errors of the principal moments ``(dJ11, dJ22, dJ33)`` [1]; each > -1.
    dphi_deg : (..., 3) array
        Misalignment angles ``(dphi1, dphi2, dphi3)`` [deg].

    Returns
    -------
    dJ : (..., 3, 3) array
        Perturbation matrix [1].
    J_pert : (..., 3, 3) array
        Perturbed ("true") inertia tensor [kg m²]; symmetric positive definite.
        Leading axes broadcast between the three inputs (e.g. a ``member`` axis).

    Notes
    -----
    The diagonal factor is the square root so that, without rotation, ``J_pert_ii =
    (1 + dJ_ii) J_ii``: ``dJ_ii`` is the relative error of the moment itself. P1 prints
    the factor simply as "the diagonal matrix of the differences of the principal moments";
    the square root is what reproduces P1 tables 4 and 6 (docs/conventions.md §2.2).

    References
    ----------
    P1 §8 ("Возмущённый тензор") and eq. (3); checked against P1 tables 4 and 6.
    """
    J = np.asarray(J, dtype=float)
    if J.shape[-1:] == (3,) and J.ndim == 1:
        J = np.diag(J)
    if J.shape[-2:] != (3, 3):
        raise ValueError(f"J has shape {J.shape}; expected (3,) or (..., 3, 3)")
    dJ_diag = np.asarray(dJ_diag, dtype=float)
    dphi = np.deg2rad(np.asarray(dphi_deg, dtype=float))
    for name, x in (("dJ_diag", dJ_diag), ("dphi_deg", dphi)):
        if x.shape[-1:] != (3,):
            raise ValueError(f"{name} has shape {x.shape}; expected (..., 3)")
    domain = PARAMETERS[INERTIA_ERRORS[0]].domain  # the three share it
    # NaN is "unknown" (a table row where no member converged) and gives NaN, as before
    if not np.all(domain.holds(dJ_diag) | np.isnan(dJ_diag)):
        raise ValueError(f"dJ_diag = {dJ_diag} must be {domain} (a principal moment stays > 0)")
    rot = dcm_231(dphi[..., 0], dphi[..., 1], dphi[..., 2])
    dJ = np.sqrt(1.0 + dJ_diag)[..., :, None] * rot
    J_pert = np.swapaxes(dJ, -1, -2) @ J @ dJ
    # symmetrise away round-off so downstream Cholesky/eigh see an exactly symmetric tensor
    J_pert = 0.5 * (J_pert + np.swapaxes(J_pert, -1, -2))
    return dJ, J_pert


def validate_inertia(J, name: str = "J", rtol: float = 1e-9) -> np.ndarray:
    """Check that ``J`` is a physical inertia tensor and return it as an array.

    Physical: symmetric, positive definite, and its principal moments obey the triangle
    inequality ``J_i + J_j >= J_k`` (a real mass distribution).

    Parameters
    ----------
    J : (..., 3, 3) array
        Inertia tensor(s) [kg m²].
    name : str
        Name used in the error message.
    rtol : float
        Relative tolerance of the symmetry and triangle checks.

    Raises
    ------
    ValueError
        Naming ``name`` and the violated condition.
    """
    J = np.asarray(J, dtype=float)
    if J.shape[-2:] != (3, 3):
        raise ValueError(f"{name} has shape {J.shape}; expected (..., 3, 3)")
    scale = np.max(np.abs(J))
    if not np.allclose(J, np.swapaxes(J, -1, -2), rtol=0.0, atol=rtol * scale):
        raise ValueError(f"{name} is not symmetric")
    moments = np.linalg.eigvalsh(J)
    if np.any(moments <= 0.0):
        raise ValueError(f"{name} is not positive definite (principal moments {moments})")
    if np.any(moments[..., 0] + moments[..., 1] < moments[..., 2] * (1.0 - rtol)):
        raise ValueError(
            f"{name} violates the triangle inequality of principal moments ({moments})"
        )
    return J


class BoxFaces(NamedTuple):
    """The six faces of a box, in the order +x1, -x1, +x2, -x2, +x3, -x3."""

    normals: np.ndarray
    """(6, 3) outward unit normals, body axes [1]."""
    areas_m2: np.ndarray
    """(6,) face areas [m²]."""
    centres_m: np.ndarray
    """(6, 3) face centres relative to the centre of mass, body axes [m]."""


@dataclass(frozen=True)
class BoxGeometry:
    """A rectangular box spacecraft with its centre of mass off the geometric centre.

    Parameters
    ----------
    size_m : (3,) tuple of float
        Edge lengths along body x1, x2, x3 [m].
    com_offset_m : (3,) tuple of float
        Centre of mass relative to the geometric centre, body axes [m]; must lie inside
        the box.

    Notes
    -----
    Used by the aerodynamic torque (P1 eqs. 18-19, docs/conventions.md §2.2), which needs
    each face's outward normal, area and centre relative to the centre of mass.
    """

    size_m: tuple[float, float, float]
    com_offset_m: tuple[float, float, float]

    def __post_init__(self):
        size = tuple(float(x) for x in self.size_m)
        com = tuple(float(x) for x in self.com_offset_m)
        if len(size) != 3 or not all(np.isfinite(size)) or min(size) <= 0.0:
            raise ValueError(f"size_m = {self.size_m} must be three positive lengths [m]")
        if len(com) != 3 or any(abs(c) >= 0.5 * s for c, s in zip(com, size, strict=True)):
            raise ValueError(
                f"com_offset_m = {self.com_offset_m} must lie inside the box "
                f"(|c_i| < size_i/2 = {tuple(0.5 * s for s in size)})"
            )
        object.__setattr__(self, "size_m", size)
        object.__setattr__(self, "com_offset_m", com)

    @property
    def volume_m3(self) -> float:
        """Box volume [m³]."""
        a, b, c = self.size_m
        return a * b * c

    @property
    def surface_area_m2(self) -> float:
        """Total surface area [m²]."""
        a, b, c = self.size_m
        return 2.0 * (a * b + b * c + c * a)

    def faces(self) -> BoxFaces:
        """Outward normals, areas and CoM-relative centres of the six faces.

        Returns
        -------
        BoxFaces
            ``normals`` (6, 3) [1], ``areas_m2`` (6,) [m²], ``centres_m`` (6, 3) [m], in
            the order +x1, -x1, +x2, -x2, +x3, -x3.
        """
        size = np.array(self.size_m)
        normals = np.zeros((6, 3))
        areas = np.zeros(6)
        for axis in range(3):
            others = [k for k in range(3) if k != axis]
            for j, sign in enumerate((1.0, -1.0)):
                normals[2 * axis + j, axis] = sign
                areas[2 * axis + j] = size[others[0]] * size[others[1]]
        centres = normals * (0.5 * size) - np.array(self.com_offset_m)
        return BoxFaces(normals=normals, areas_m2=areas, centres_m=centres)
