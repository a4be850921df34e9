"""TLE history files: strict validation, reading via skyfield, selection per interval.

skyfield and sgp4 accept lines with a wrong checksum or length silently; a TLE
history for a reconstruction must not, so every line is checked here first
(line number, length 69, mod-10 checksum, matching catalogue numbers).
"""

from __future__ import annotations

import datetime as _dt
import io
import math
import os
from dataclasses import dataclass

__all__ = [
    "TLE",
    "TLEError",
    "tle_checksum",
    "validate_tle_lines",
    "read_tles",
    "select_tle",
    "format_tle",
]


class TLEError(ValueError):
    """A TLE line failed validation; the message names the line and the check."""


@dataclass(frozen=True)
class TLE:
    """One validated element set."""

    name: str
    line1: str
    line2: str
    epoch: _dt.datetime  # UTC, tz-aware

    @property
    def lines(self):
        return (self.line1, self.line2)

    @property
    def satnum(self) -> int:
        return int(self.line1[2:7])


def tle_checksum(line: str) -> int:
    """Mod-10 checksum of the first 68 columns (digits count, '-' counts 1)."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def validate_tle_lines(line1: str, line2: str, where: str = "") -> None:
    """Raise :class:`TLEError` unless both lines are well-formed TLE lines.

    Checks: line numbers '1' / '2' in column 1 followed by a blank, length 69,
    mod-10 checksum in column 69, and the same catalogue number on both lines.
    """
    at = f" ({where})" if where else ""
    for k, line in ((1, line1), (2, line2)):
        if not line.startswith(f"{k} "):
            raise TLEError(f"TLE line {k}{at} must start with '{k} ': {line!r}")
        if len(line) != 69:
            raise TLEError(f"TLE line {k}{at} has {len(line)} characters; expected 69: {line!r}")
        if not line[68].isdigit():
            raise TLEError(f"TLE line {k}{at} has no checksum digit in column 69: {line!r}")
        want = tle_checksum(line)
        if int(line[68]) != want:
            raise TLEError(f"TLE line {k}{at} checksum is {line[68]}, computed {want}: {line!r}")
    if line1[2:7] != line2[2:7]:
        raise TLEError(
            f"TLE{at} catalogue numbers differ: line 1 {line1[2:7]!r}, line 2 {line2[2:7]!r}"
        )


def _read_lines(source):
    if isinstance(source, (list, tuple)):
        return [str(x) for x in source]
    if isinstance(source, (str, os.PathLike)) and os.path.exists(source):
        with open(source, encoding="ascii", errors="replace") as f:
            return f.read().splitlines()
    if hasattr(source, "read"):
        return source.read().splitlines()
    return str(source).splitlines()


def read_tles(source, satnum=None):
    """Read a multi-TLE history (2-line or 3-line sets, mixed) and validate every line.

    Parameters
    ----------
    source : path, file object, text, or list of lines
    satnum : int, optional
        Keep only this catalogue number.

    Returns
    -------
    list of TLE sorted by epoch.

    Raises
    ------
    TLEError
        On the first malformed line, naming its line number in the source.
    """
    from skyfield.iokit import parse_tle_file

    from aocs_lib.physics.environment import timescale

    lines = [ln.rstrip("\r\n").rstrip() for ln in _read_lines(source)]
    sets = []
    name = ""
    i = 0
    while i < len(lines):
        ln = lines[i]
        if not ln.strip():
            i += 1
            continue
        if ln.startswith("1 ") and len(ln) >= 2:
            if i + 1 >= len(lines):
                raise TLEError(f"TLE line 1 at source line {i + 1} has no line 2 after it")
            validate_tle_lines(ln, lines[i + 1], where=f"source lines {i + 1}-{i + 2}")
            sets.append((name, ln, lines[i + 1]))
            name = ""
            i += 2
            continue
        if ln.startswith("2 "):
            raise TLEError(f"TLE line 2 at source line {i + 1} is not preceded by a line 1")
        name = ln[2:].strip() if ln.startswith("0 ") else ln.strip()
        i += 1
    if not sets:
        raise TLEError("no TLE found in source")
    text = "\n".join((f"{n}\n" if n else "") + f"{a}\n{b}" for n, a, b in sets).encode("ascii")
    sats = list(parse_tle_file(io.BytesIO(text), timescale()))
    if len(sats) != len(sets):  # pragma: no cover - skyfield parses what we validated
        raise TLEError(f"skyfield parsed {len(sats)} of {len(sets)} validated TLEs")
    out = [
        TLE(n, a, b, sat.epoch.utc_datetime().astimezone(_dt.timezone.utc))
        for (n, a, b), sat in zip(sets, sats, strict=True)
    ]
    if satnum is not None:
        out = [t for t in out if t.satnum == int(satnum)]
    return sorted(out, key=lambda t: t.epoch)


def _as_utc(t):
    if isinstance(t, str):
        t = _dt.datetime.fromisoformat(t.strip().replace("Z", "+00:00"))
    if t.tzinfo is None:
        raise ValueError(f"time {t!r} has no time zone; give UTC, e.g. '2022-01-10T18:00:00Z'")
    return t.astimezone(_dt.timezone.utc)


def select_tle(tles, when, mode="latest"):
    """The TLE to propagate from at ``when``.

    Parameters
    ----------
    tles : sequence of TLE
    when : datetime (UTC) or ISO string
        Usually an interval start.
    mode : {"latest", "nearest"}
        ``latest``: the newest epoch at or before ``when`` (what an operator had
        at the time); ``nearest``: the epoch closest to ``when`` either side.
    """
    when = _as_utc(when)
    if not tles:
        raise TLEError("no TLEs to choose from")
    if mode == "nearest":
        return min(tles, key=lambda t: abs((t.epoch - when).total_seconds()))
    if mode != "latest":
        raise ValueError(f"mode {mode!r} unknown; expected 'latest' or 'nearest'")
    before = [t for t in tles if t.epoch <= when]
    if not before:
        first = min(t.epoch for t in tles)
        raise TLEError(
            f"no TLE at or before {when.isoformat()} (earliest epoch {first.isoformat()}); "
            "use mode='nearest'"
        )
    return max(before, key=lambda t: t.epoch)


def _exp_field(x: float) -> str:
    """TLE 'assumed decimal point' field, e.g. 1.2345e-4 -> ' 12345-3'."""
    if x == 0:
        return " 00000-0"
    sign = "-" if x < 0 else " "
    e = math.floor(math.log10(abs(x))) + 1
    m = round(abs(x) / 10**e * 1e5)
    if m >= 100000:
        m, e = m // 10, e + 1
    return f"{sign}{m:05d}{'-' if e < 0 else '+'}{abs(e):d}"


def format_tle(
    epoch,
    inclination_deg,
    raan_deg,
    eccentricity,
    argp_deg,
    mean_anomaly_deg,
    mean_motion_rev_day,
    *,
    satnum=40014,
    intl="14033E",
    bstar=0.0,
    ndot=0.0,
    element_number=999,
    rev_number=0,
):
    """Two TLE lines (with checksums) for the given mean elements.

    Used by the synthetic data set; ``ndot`` is the first derivative of mean
    motion divided by 2 [rev/day^2] as printed in TLEs.
    """
    epoch = _as_utc(epoch)
    start = _dt.datetime(epoch.year, 1, 1, tzinfo=_dt.timezone.utc)
    doy = 1.0 + (epoch - start).total_seconds() / 86400.0
    nd = f"{'-' if ndot < 0 else ' '}.{round(abs(ndot) * 1e8):08d}"
    l1 = (
        f"1 {satnum:05d}U {intl:<8s} {epoch.year % 100:02d}{doy:012.8f} {nd} "
        f"{_exp_field(0.0)} {_exp_field(bstar)} 0 {element_number:4d}"
    )
    ecc = f"{round(eccentricity * 1e7):07d}"
    l2 = (
        f"2 {satnum:05d} {inclination_deg % 360:8.4f} {raan_deg % 360:8.4f} {ecc} "
        f"{argp_deg % 360:8.4f} {mean_anomaly_deg % 360:8.4f} {mean_motion_rev_day:11.8f}"
        f"{rev_number % 100000:5d}"
    )
    l1 += str(tle_checksum(l1))
    l2 += str(tle_checksum(l2))
    validate_tle_lines(l1, l2, where="format_tle")
    return l1, l2
