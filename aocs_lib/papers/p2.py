"""P2 — I. V. Belokonov, I. A. Lomaka, *Post-flight reconstruction of the rotational
motion of a small spacecraft from sun-sensor data*, J. Computer and Systems Sciences
Int. 2023 (DOI 10.31857/S0002338823020051).

Everything of this paper that the workbench compares with lives here: its printed
values (:func:`reference`).
"""

from __future__ import annotations

from aocs_lib.papers import printed_values

__all__ = ["FIGURES", "TABLES", "reference"]

#: the report's expected P2 items (figs. 1-3, a photo and frame dumps, are not reproduced)
TABLES = tuple(f"P2 table {i}" for i in (1, 3, 4))
FIGURES = tuple(f"P2 fig. {i}" for i in range(4, 12))


def reference() -> dict:
    """P2's printed values (tables 1-4, the summary of its conclusions)."""
    return printed_values("P2")
