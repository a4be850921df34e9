"""How a number is written for a reader: one formatter for every table of the report and
the notebooks (and the papers' laid-out tables).

A computed value is shown to :data:`DIGITS` significant figures, in positional notation
between 10⁻³ and 10⁵ and as ``m×10ⁿ`` outside it; an integral value is shown whole (a
count is not rounded). The unit goes in the header of the row or column, never in the
cell.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["DIGITS", "number", "vector", "with_error"]

#: significant figures of a computed value in a reader's table (the papers print 3 to 5)
DIGITS = 4

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def number(x, digits: int = DIGITS, sign: bool = False) -> str:
    """``x`` to ``digits`` significant figures, as a reader's table shows it.

    Parameters
    ----------
    x : float, int, bool, str or None
        A string is returned as it is; None or NaN gives ``""``; ±inf ``"inf"``/``"-inf"``.
    digits : int
        Significant figures (>= 1). With ``m = round(x, digits - 1 - e)``,
        ``e = floor(log10 |x|)``: ``m`` in positional notation for ``-3 <= e < 5``
        (trailing zeros dropped), else ``m / 10^e × 10^e`` as ``1.635×10⁻⁴``.
    sign : bool
        Write ``+`` before a positive value (a difference).

    Returns
    -------
    str
        E.g. ``number(-7.30215e-06) == "-7.302×10⁻⁶"``, ``number(0.11875) == "0.1188"``,
        ``number(31416.0) == "31416"``, ``number(2.63326922072e25) == "2.633×10²⁵"``.

    Raises
    ------
    ValueError
        When ``digits`` < 1.
    """
    if digits < 1:
        raise ValueError(f"digits = {digits} must be >= 1")
    if x is None:
        return ""
    if isinstance(x, str):
        return x
    if isinstance(x, bool) or type(x).__name__ == "bool_":
        return str(bool(x))
    if isinstance(x, numbers.Integral):
        return f"{int(x):+d}" if sign else str(int(x))
    x = float(x)
    if math.isnan(x):
        return ""
    plus = "+" if sign and x > 0 else ""
    if math.isinf(x):
        return plus + ("inf" if x > 0 else "-inf")
    if x == 0.0:
        return "0"
    if x.is_integer() and abs(x) < 1e15 and abs(x) >= 10 ** (digits - 1):
        return plus + str(int(x))  # a count or a whole value: not rounded away
    text = f"{x:.{digits - 1}e}"  # rounds to the significant figures first
    mant, exp = text.split("e")
    e = int(exp)
    if -3 <= e < 5:
        decimals = max(digits - 1 - e, 0)
        body = f"{float(text):.{decimals}f}"
        if "." in body:
            body = body.rstrip("0").rstrip(".")
        return plus + body
    mant = mant.rstrip("0").rstrip(".")
    return plus + f"{mant}×10{str(e).translate(_SUPERSCRIPT)}"


def _exponent(x: float, digits: int) -> int:
    """``e`` of ``x`` rounded to ``digits`` significant figures (``x = m × 10^e``)."""
    return int(f"{x:.{digits - 1}e}".split("e")[1])


def vector(values, digits: int = DIGITS, sign: bool = False) -> str:
    """A vector as ``(a, b, c)``: its largest entry to ``digits`` significant figures and
    every entry to the same decimal place (a vector's entries share their precision), or
    each by :func:`number` when the largest lies outside 10⁻³ … 10⁵; ``""`` if any entry
    is missing."""
    v = [float(x) for x in values]
    if not v or not all(math.isfinite(x) for x in v):
        return ""
    top = max(abs(x) for x in v)
    e = _exponent(top, digits) if top else 0
    if top and -3 <= e < 5:
        decimals = max(digits - 1 - e, 0)
        items = [f"{x:{'+' if sign else ''}.{decimals}f}" for x in v]
    else:
        items = [number(x, digits, sign) for x in v]
    return "(" + ", ".join(items) + ")"


def with_error(value, sigma, digits: int = DIGITS) -> str:
    """``value ± sigma``: ``sigma`` to two significant figures and ``value`` to the same
    decimal place (by :func:`number` alone where ``sigma`` is missing or zero); ``""``
    where ``value`` is missing.

    E.g. ``with_error(354.02, 0.3085) == "354.02 ± 0.31"``.
    """
    if value is None or not math.isfinite(float(value)):
        return ""
    value = float(value)
    if sigma is None or not math.isfinite(float(sigma)) or float(sigma) == 0.0:
        return number(value, digits)
    sigma = abs(float(sigma))
    e = _exponent(sigma, 2)
    if not -3 <= e < 5:
        return f"{number(value, digits)} ± {number(sigma, 2)}"
    decimals = max(1 - e, 0)
    return f"{value:.{decimals}f} ± {sigma:.{decimals}f}"
