"""The TLEs of a satellite's telemetry: a history's element sets of that object only.

The TLE format (validation, reading, selection per interval, the age warning) is
:mod:`aocs_lib.physics.tle`, shared with the simulation's orbit; its names are
re-exported here for the reconstruction's callers.
"""

from __future__ import annotations

import warnings

from aocs_lib.physics.tle import (
    MAX_MEAN_MOTION,
    TLE,
    TLE_AGE_WARN_DAYS,
    TLEAgeWarning,
    TLEError,
    format_tle,
    read_tles,
    select_tle,
    tle_checksum,
    validate_tle_lines,
)

__all__ = [
    "MAX_MEAN_MOTION",
    "TLE",
    "TLE_AGE_WARN_DAYS",
    "TLEAgeWarning",
    "TLEError",
    "ForeignTLEWarning",
    "tles_of",
    "tle_checksum",
    "validate_tle_lines",
    "read_tles",
    "select_tle",
    "format_tle",
]


class ForeignTLEWarning(UserWarning):
    """A TLE history held element sets of another object; they were left out."""


def tles_of(tles, norad=None, label: str = "TLE history"):
    """The TLEs of catalogue number ``norad``: another object's orbit must never be
    propagated for a satellite's telemetry.

    Others are left out with a :class:`ForeignTLEWarning` naming them; ``norad`` None
    (telemetry that does not say whose it is, e.g. a table) accepts a history of one
    object only.

    Raises
    ------
    TLEError
        No TLE of ``norad`` (the numbers found named), or with ``norad`` None a history
        of several objects.
    """
    found = sorted({t.satnum for t in tles})
    if norad is None:
        if len(found) > 1:
            raise TLEError(
                f"{label} holds TLEs of NORAD {found}: the telemetry does not say which "
                "satellite it is, so the history must be of one object; give its TLEs only"
            )
        return list(tles)
    mine = [t for t in tles if t.satnum == int(norad)]
    if not mine:
        raise TLEError(
            f"{label} holds TLEs of NORAD {found}, not {int(norad)} (the satellite of the "
            "telemetry): another object's orbit would be fitted; give the satellite's own"
        )
    other = sorted(set(found) - {int(norad)})
    if other:
        n = len(tles) - len(mine)
        warnings.warn(
            f"{label}: drops {n} TLE(s) of NORAD {', '.join(map(str, other))} (another "
            f"object); the telemetry is of NORAD {int(norad)}, {len(mine)} TLE(s) of it kept",
            ForeignTLEWarning,
            stacklevel=3,
        )
    return mine
