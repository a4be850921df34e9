"""Sample-size bounds (the box they size, :class:`~aocs_lib.space.ParameterSpace`,
lives beside the registry in :mod:`aocs_lib.space`).

Sample sizes: Hoeffding / Dvoretzky-Kiefer-Wolfowitz (P1 eqs. 9-12) for the accuracy of
an empirical distribution function, and first-order one-sided Wilks for the quantile
bounded by the largest of ``n`` independent runs.
"""

from __future__ import annotations

import math

__all__ = [
    "dkw_epsilon",
    "hoeffding_sample_size",
    "wilks_confidence",
    "wilks_quantile",
    "wilks_sample_size",
]


# ---------------------------------------------------------------------- sample sizes
def _check_open_unit(name: str, x: float) -> float:
    x = float(x)
    if not 0.0 < x < 1.0:
        raise ValueError(f"{name} = {x} must lie in the open interval (0, 1)")
    return x


def _check_n(n: int) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n = {n} must be an integer >= 1")
    return int(n)


def hoeffding_sample_size(eps: float, p: float) -> int:
    """Sample size for which a mean (or an empirical CDF) is within ``eps`` w.p. ``1 - p``.

    ``n = ceil(ln(2/p) / (2 eps**2))``.

    Parameters
    ----------
    eps : float
        Accuracy of the empirical mean / distribution function, in (0, 1).
    p : float
        Probability of exceeding it (``1 - p`` is the confidence), in (0, 1).

    Returns
    -------
    int
        Number of independent runs; ``eps = p = 0.01`` gives 26 492.

    References
    ----------
    P1 eqs. (9)-(12); Hoeffding (1963); Dvoretzky, Kiefer, Wolfowitz (1956) with
    Massart's constant.
    """
    eps = _check_open_unit("eps", eps)
    p = _check_open_unit("p", p)
    return math.ceil(math.log(2.0 / p) / (2.0 * eps * eps))


def dkw_epsilon(n: int, p: float) -> float:
    """Half-width of the DKW band of an empirical CDF from ``n`` runs, confidence ``1 - p``.

    ``eps = sqrt(ln(2/p) / (2 n))``: ``P(sup |F_n - F| > eps) <= p``.

    References
    ----------
    P1 eq. (12) solved for eps; Massart (1990).
    """
    n = _check_n(n)
    p = _check_open_unit("p", p)
    return math.sqrt(math.log(2.0 / p) / (2.0 * n))


def wilks_confidence(n: int, quantile: float) -> float:
    """Confidence that the largest of ``n`` runs exceeds the ``quantile`` of the output.

    First-order, one-sided Wilks: ``confidence = 1 - quantile**n``.

    References
    ----------
    Wilks (1941); e.g. ECSS-E-HB-60-10A §C (statistical interpretation of the maximum).
    """
    n = _check_n(n)
    quantile = _check_open_unit("quantile", quantile)
    return 1.0 - quantile**n


def wilks_quantile(n: int, confidence: float) -> float:
    """Quantile bounded by the largest of ``n`` runs with the given confidence.

    ``quantile = (1 - confidence)**(1/n)`` (inverse of :func:`wilks_confidence`).
    """
    n = _check_n(n)
    confidence = _check_open_unit("confidence", confidence)
    return (1.0 - confidence) ** (1.0 / n)


def wilks_sample_size(quantile: float, confidence: float) -> int:
    """Smallest ``n`` whose maximum bounds ``quantile`` with at least ``confidence``.

    Smallest ``n`` with ``1 - quantile**n >= confidence`` (first order, one sided):
    95 %/95 % gives 59, 99 %/99 % gives 459.
    """
    quantile = _check_open_unit("quantile", quantile)
    confidence = _check_open_unit("confidence", confidence)
    n = max(1, math.ceil(math.log1p(-confidence) / math.log(quantile)))
    # guard the ceil against rounding on either side
    while n > 1 and 1.0 - quantile ** (n - 1) >= confidence:
        n -= 1
    while 1.0 - quantile**n < confidence:
        n += 1
    return n
