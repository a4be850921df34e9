"""Measurement intervals (docs/conventions.md §4 step 2): telemetry + TLE -> what a fit needs."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from aocs_lib.telemetry.geometry import Geometry, geometry
from aocs_lib.telemetry.tle import TLE, select_tle

__all__ = ["IntervalData", "dense_geometry", "interval_data", "parse_intervals"]

UTC = _dt.timezone.utc


def _as_utc(t):
    if isinstance(t, str):
        try:
            t = _dt.datetime.fromisoformat(t.strip().replace("Z", "+00:00"))
        except ValueError:
            raise ValueError(
                f"time {t!r} is not ISO-8601; give UTC, e.g. '2022-01-10T18:00:00Z'"
            ) from None
    if isinstance(t, np.datetime64):
        t = t.astype("datetime64[us]").astype(_dt.datetime).replace(tzinfo=UTC)
    if not isinstance(t, _dt.datetime):
        raise ValueError(f"time {t!r} is a {type(t).__name__}; give an ISO string or a datetime")
    if t.tzinfo is None:
        raise ValueError(f"time {t!r} has no time zone; give UTC, e.g. '2022-01-10T18:00:00Z'")
    return t.astimezone(UTC)


def parse_intervals(intervals):
    """``[(start_utc, duration_s), ...]`` -> list of (datetime, float).

    Starts are ISO strings with a zone (``"2022-01-10T18:00:00Z"``), tz-aware
    datetimes or datetime64 (UTC); items may carry more fields after the two
    (a table's vector count), which are ignored.

    Raises
    ------
    ValueError
        For no intervals, a single pair not in a list, an item that is not a pair, a
        start that does not parse or has no time zone, or a duration that is not a
        finite number > 0 (each naming the interval).
    """
    example = "e.g. [('2022-01-10T18:00:00Z', 6000)]"
    if isinstance(intervals, (str, bytes, dict)) or not hasattr(intervals, "__len__"):
        raise ValueError(
            f"intervals = {intervals!r}; give [(start_utc, duration_s), ...] (a list), {example}"
        )
    if len(intervals) == 0:
        raise ValueError(
            f"intervals = {intervals!r}; give [(start_utc, duration_s), ...], {example}"
        )
    if len(intervals) >= 2 and _is_start(intervals[0]) and not _is_start(intervals[1]):
        raise ValueError(
            f"intervals = {intervals!r} is one (start, duration) pair; give a list of pairs: "
            f"[{tuple(intervals)!r}]"
        )
    out = []
    for k, item in enumerate(intervals, start=1):
        if isinstance(item, (str, bytes)) or not hasattr(item, "__getitem__") or len(item) < 2:
            raise ValueError(f"interval {k} = {item!r}; expected (start_utc, duration_s)")
        start, duration = item[0], item[1]
        try:
            duration = float(duration)
        except (TypeError, ValueError):
            raise ValueError(
                f"interval {k}: duration {duration!r} is not a number of seconds"
            ) from None
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"interval {k}: duration {duration} s must be a finite number > 0")
        try:
            out.append((_as_utc(start), duration))
        except (TypeError, ValueError, AttributeError) as exc:
            raise ValueError(f"interval {k}: start {start!r}: {exc}") from None
    return out


def _is_start(x) -> bool:
    return isinstance(x, (str, _dt.datetime, np.datetime64))


@dataclass(frozen=True)
class IntervalData:
    """Sun vectors of one interval with the orbit and Sun at their times.

    ``t0`` (the fit epoch) is the time of the first valid Sun vector; ``t`` is
    seconds since ``t0``.
    """

    index: int
    start: _dt.datetime
    duration_s: float
    t0: _dt.datetime
    t: np.ndarray
    sun_meas: np.ndarray
    sun_norm: np.ndarray
    geo: Geometry
    tle: TLE
    telemetry: object  # the interval's slice of the telemetry Dataset (all beacons)

    @property
    def sun_I(self):
        return self.geo.sun_I

    @property
    def A_O2I(self):
        return self.geo.A_O2I

    @property
    def n(self):
        return len(self.t)


def interval_data(telemetry, tles, start, duration_s, index=0, tle_mode="latest", min_vectors=10):
    """Select an interval's valid Sun vectors and compute the geometry at their times.

    Parameters
    ----------
    telemetry : xarray.Dataset
        From :func:`aocs_lib.telemetry.frames.read_frames` or
        :func:`aocs_lib.telemetry.table.read_table`: ``time``, ``sun_body``, ``sun_valid``.
    tles : sequence of TLE
    start : datetime or ISO string (UTC); duration_s : float
    tle_mode : "latest" (at or before the start) or "nearest"

    Raises
    ------
    ValueError
        If fewer than ``min_vectors`` valid Sun vectors fall in the interval.
    """
    start = _as_utc(start)
    end = start + _dt.timedelta(seconds=float(duration_s))
    t64 = telemetry["time"].values
    lo = np.datetime64(start.replace(tzinfo=None), "ns")
    hi = np.datetime64(end.replace(tzinfo=None), "ns")
    sel = telemetry.isel(time=np.flatnonzero((t64 >= lo) & (t64 <= hi)))
    good = sel.isel(time=np.flatnonzero(sel["sun_valid"].values))
    if good.sizes["time"] < min_vectors:
        raise ValueError(
            f"interval {index + 1} ({start.isoformat()}, {duration_s:.0f} s) has "
            f"{good.sizes['time']} valid Sun vectors; need at least {min_vectors}"
        )
    s = good["sun_body"].values
    norm = np.linalg.norm(s, axis=1)
    tt = good["time"].values
    t0 = _as_utc(tt[0])
    t = (tt - tt[0]) / np.timedelta64(1, "s")
    tle = select_tle(tles, start, mode=tle_mode)
    geo = geometry(tle.lines, t0, t)
    return IntervalData(
        index, start, float(duration_s), t0, t, s / norm[:, None], norm, geo, tle, sel
    )


def dense_geometry(data, n=600):
    """Orbit, Sun and O2 on ``n`` regular times from t0 to the interval's last vector.

    Parameters
    ----------
    data : IntervalData
    n : int
        Number of samples (the figures' and the precession cone's grid).
    """
    t = np.linspace(0.0, float(data.t[-1]), n)
    return geometry(data.tle.lines, data.t0, t)
