"""Rotation reconstruction from Sun-sensor telemetry (P2's method, docs/conventions.md §4),
any satellite.

telemetry (SatNOGS frames or a plain table) -> intervals -> models -> fit ->
uncertainty -> precession -> magnetometer.  The one call a user needs is
:func:`reconstruct`; each step also runs alone on one interval::

    from aocs_lib.telemetry import fit_interval, interval_data, precession, reconstruct

    ds = reconstruct(frames_or_table, tles, [("2022-02-05T07:40:00Z", 6800)], model="euler")

    data = interval_data(read_telemetry(frames_or_table), read_tles(tles),
                         "2022-02-05T07:40:00Z", 6800)
    fit = fit_interval(data, model="euler", sizes="quick")
    table4_row = precession(fit, n_mc=50)

The library knows no paper: P2's intervals and printed values are in
:mod:`aocs_lib.papers.p2`, whose callers pass them in.

Layer (pyproject.toml's import-linter contracts): beside :mod:`aocs_lib.sim` (neither
imports the other); may import :mod:`aocs_lib.physics` and the foundations
(``parameters``, ``space``, ``profiles``, ``io``, ``progress``, ``limits``, ``checks``).
"""

from aocs_lib.telemetry.attitude import MagnetometerFit, magnetometer_fit
from aocs_lib.telemetry.decoders import DECODERS, Decoder
from aocs_lib.telemetry.fit import IntervalFit, fit_interval
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.intervals import IntervalData, interval_data
from aocs_lib.telemetry.precession import Precession, precession
from aocs_lib.telemetry.reconstruct import (
    joint_fit,
    read_telemetry,
    reconstruct,
    reconstruct_interval,
)
from aocs_lib.telemetry.results import IntervalResult, JointFit
from aocs_lib.telemetry.table import TABLE_COLUMNS, read_table
from aocs_lib.telemetry.tle import read_tles

__all__ = [
    "DECODERS",
    "Decoder",
    "IntervalData",
    "IntervalFit",
    "IntervalResult",
    "JointFit",
    "MagnetometerFit",
    "Precession",
    "TABLE_COLUMNS",
    "fit_interval",
    "interval_data",
    "joint_fit",
    "magnetometer_fit",
    "precession",
    "read_frames",
    "read_table",
    "read_telemetry",
    "read_tles",
    "reconstruct",
    "reconstruct_interval",
]
