"""P1 — A. S. Drobysheva, S. S. Tkachev, *Parametric analysis and estimation of the
worst attitude accuracy of a spacecraft*, Cosmic Research 2025
(DOI 10.31857/S0023420625040066).

Everything of this paper that the workbench compares with lives here: its printed
values (:func:`reference`), the scenario that reproduces it (:data:`SCENARIO`).
"""

from __future__ import annotations

from aocs_lib.papers import printed_values

__all__ = ["SCENARIO", "reference"]

#: the shipped scenario that reproduces P1 (``aocs_lib/data/scenarios/<name>.toml``)
SCENARIO = "drobysheva2025"


def reference() -> dict:
    """P1's printed values (tables 1-6, the nominal ψ of fig. 4, the Hoeffding size)."""
    return printed_values("P1")
