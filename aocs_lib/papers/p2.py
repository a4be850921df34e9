"""P2 — I. V. Belokonov, I. A. Lomaka, *Post-flight reconstruction of the rotational
motion of a small spacecraft from sun-sensor data*, J. Computer and Systems Sciences
Int. 2023 (DOI 10.31857/S0002338823020051).

Everything of this paper that the workbench compares with lives here: its printed
values (:func:`reference`).
"""

from __future__ import annotations

from aocs_lib.papers import printed_values

__all__ = ["reference"]


def reference() -> dict:
    """P2's printed values (tables 1-4, the summary of its conclusions)."""
    return printed_values("P2")
