"""Cross-checks that stop: two computations of one quantity must agree to a stated
tolerance, or the run fails.

A study or notebook that computes a number two ways (the ECSS interpretations from time
series and from histograms, a reference against the kernel, the time-series members'
ψ against the ensemble's) calls :func:`agree`; a difference beyond the tolerance raises
:class:`CrossCheckError` naming the quantity, the difference and the tolerance, so a
papermill run fails instead of printing a wrong table.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CrossCheckError", "agree"]


class CrossCheckError(RuntimeError):
    """Two computations of one quantity disagree beyond their stated tolerance."""


def agree(what: str, a, b, tol, *, why: str = "") -> float:
    """Assert ``|a - b| <= tol`` elementwise (NaN only where both are NaN).

    Parameters
    ----------
    what : str
        The quantity, for the message (e.g. ``"ECSS temporal_min, series vs histograms"``).
    a, b : array_like
        The two computations.
    tol : float or array_like
        The allowed difference (broadcast against ``a - b``).
    why : str
        What the tolerance stands for (appended to the message).

    Returns
    -------
    float
        The largest difference (0 for empty inputs).

    Raises
    ------
    CrossCheckError
        Where the difference exceeds ``tol``, or where only one of the two is NaN.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if np.any(nan_a != nan_b):
        i = np.argwhere(nan_a != nan_b)[0].tolist()
        raise CrossCheckError(f"{what}: one form is NaN where the other is not (at {i})")
    d = np.where(nan_a, 0.0, np.abs(a - b))
    excess = d > np.asarray(tol, dtype=float)
    diff = float(d.max()) if d.size else 0.0
    if np.any(excess):
        i = np.argwhere(excess)[0].tolist()
        t = np.broadcast_to(np.asarray(tol, dtype=float), d.shape)[tuple(i)]
        raise CrossCheckError(
            f"{what}: the two forms differ by {d[tuple(i)]:.3g} at {i} (largest {diff:.3g}), "
            f"beyond the tolerance {float(t):.3g}" + (f" ({why})" if why else "")
        )
    return diff
