"""TLE history files: strict validation, reading via skyfield, selection per interval.

The element-set format, shared by the simulation (a scenario's orbit given as a TLE,
:func:`aocs_lib.physics.orbit.sgp4_track`) and the telemetry reconstruction
(:mod:`aocs_lib.telemetry.tle` adds the choice of a satellite's own TLEs).

skyfield and sgp4 accept lines with a wrong checksum or length silently; a TLE
history for a reconstruction must not, so every line is checked here first
(line number, length 69, mod-10 checksum, matching catalogue numbers), and every
field in its columns (CelesTrak, "NORAD Two-Line Element Set Format"): the epoch
``YYDDD.DDDDDDDD`` with a day of year 1..366, the angles within their ranges, the
eccentricity seven digits below 1, the mean motion of an orbit above the Earth's
surface (0 < n < 17.1 rev/day: a circular orbit at R_E has n = 17.0). A letter where
a digit belongs is refused even when the checksum (which counts only digits and
'-') happens to agree.
"""

from __future__ import annotations

import datetime as _dt
import io
import math
import os
import re
import warnings
from dataclasses import dataclass

__all__ = [
    "TLE",
    "TLEAgeWarning",
    "TLEError",
    "tle_checksum",
    "validate_tle_lines",
    "read_tles",
    "select_tle",
    "warn_tle_age",
    "format_tle",
]


class TLEError(ValueError):
    """A TLE line failed validation; the message names the line and the check."""


class TLEAgeWarning(UserWarning):
    """The TLE chosen for an interval is far from it in time."""


#: a TLE farther than this from the interval it propagates is warned about: SGP4
#: predictions of a LEO object drift by kilometres per day (Vallado et al. 2006,
#: "Revisiting Spacetrack Report #3"), so past two weeks the orbital frame and the
#: field along the orbit are tens of kilometres or more off
TLE_AGE_WARN_DAYS = 14.0
#: mean motion of a circular orbit at the Earth's equatorial radius is 17.0 rev/day
MAX_MEAN_MOTION = 17.1

_EXP = r"[ +-]\d{5}[ +-]\d"  # "assumed decimal point" field, e.g. " 12345-3"
#: (line, columns (0-based slice), name, regex) of every field, CelesTrak's layout
_FIELDS = (
    (1, (2, 7), "catalogue number", r"[ \d]{4}\d|[A-HJ-NP-Z]\d{4}"),
    (1, (7, 8), "classification", r"[UCS ]"),
    (1, (18, 32), "epoch (YYDDD.DDDDDDDD)", r"\d{2}[ \d]{2}\d\.\d{1,8} *"),
    (1, (33, 43), "first derivative of mean motion", r" *[+-]?\d*\.\d+"),
    (1, (44, 52), "second derivative of mean motion", _EXP),
    (1, (53, 61), "B* drag term", _EXP),
    (1, (62, 63), "ephemeris type", r"[ \d]"),
    (1, (64, 68), "element set number", r"[ \d]{3}\d|[ ]{4}"),
    (2, (2, 7), "catalogue number", r"[ \d]{4}\d|[A-HJ-NP-Z]\d{4}"),
    (2, (8, 16), "inclination [deg]", r" *\d{1,3}\.\d{1,4} *"),
    (2, (17, 25), "right ascension of the node [deg]", r" *\d{1,3}\.\d{1,4} *"),
    (2, (26, 33), "eccentricity (7 digits)", r"\d{7}"),
    (2, (34, 42), "argument of perigee [deg]", r" *\d{1,3}\.\d{1,4} *"),
    (2, (43, 51), "mean anomaly [deg]", r" *\d{1,3}\.\d{1,4} *"),
    (2, (52, 63), "mean motion [rev/day]", r" *\d{1,2}\.\d{1,8} *"),
    (2, (63, 68), "revolution number", r"[ \d]{4}\d|[ ]{5}"),
)
#: separating blanks of each line (0-based columns)
_BLANKS = {1: (1, 8, 17, 32, 43, 52, 61, 63), 2: (1, 7, 16, 25, 33, 42, 51)}
#: ranges of the line-2 angles [deg]
_RANGES = {
    "inclination [deg]": (0.0, 180.0),
    "right ascension of the node [deg]": (0.0, 360.0),
    "argument of perigee [deg]": (0.0, 360.0),
    "mean anomaly [deg]": (0.0, 360.0),
}


def _check_fields(k: int, line: str, at: str) -> None:
    if not line.isascii():
        bad = next(c for c in line if not c.isascii())
        raise TLEError(f"TLE line {k}{at} has a non-ASCII character {bad!r}: {line!r}")
    for col in _BLANKS[k]:
        if line[col] != " ":
            raise TLEError(
                f"TLE line {k}{at} column {col + 1} must be blank, is {line[col]!r}: {line!r}"
            )
    for lk, (a, b), name, rx in _FIELDS:
        if lk != k:
            continue
        field = line[a:b]
        if not re.fullmatch(rx, field):
            raise TLEError(
                f"TLE line {k}{at} columns {a + 1}-{b}: {name} {field!r} is malformed: {line!r}"
            )
        if name in _RANGES:
            lo, hi = _RANGES[name]
            if not lo <= float(field) <= hi:
                raise TLEError(f"TLE line {k}{at}: {name} {field.strip()} outside [{lo}, {hi}]")
        if name.startswith("epoch"):
            day = float(field[2:])
            if not 1.0 <= day < 367.0:
                raise TLEError(
                    f"TLE line {k}{at}: epoch day of year {field[2:].strip()} outside 1..366"
                )
        if name.startswith("mean motion"):
            n = float(field)
            if not 0.0 < n < MAX_MEAN_MOTION:
                raise TLEError(
                    f"TLE line {k}{at}: mean motion {n} rev/day; an Earth orbit above the "
                    f"surface has 0 < n < {MAX_MEAN_MOTION}"
                )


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
        """Catalogue number (the "alpha-5" form A0001 = 100001 decoded)."""
        f = self.line1[2:7]
        if f[0].isalpha():
            return (ord(f[0]) - 55 - (f[0] > "I") - (f[0] > "O")) * 10000 + int(f[1:])
        return int(f)


def tle_checksum(line: str) -> int:
    """Mod-10 checksum of the first 68 columns (digits count, '-' counts 1)."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def validate_tle_lines(line1: str, line2: str, where: str = "") -> None:
    """Raise :class:`TLEError` unless both lines are well-formed TLE lines.

    Checks: line numbers '1' / '2' in column 1 followed by a blank, length 69,
    mod-10 checksum in column 69, the same catalogue number on both lines, and every
    field's format and range (see the module docstring).
    """
    at = f" ({where})" if where else ""
    for k, line in ((1, line1), (2, line2)):
        if not isinstance(line, str):
            raise TLEError(f"TLE line {k}{at} is {type(line).__name__}, not text: {line!r}")
        if not line.startswith(f"{k} "):
            raise TLEError(f"TLE line {k}{at} must start with '{k} ': {line!r}")
        if len(line) != 69:
            raise TLEError(f"TLE line {k}{at} has {len(line)} characters; expected 69: {line!r}")
        if not line[68].isdigit():
            raise TLEError(f"TLE line {k}{at} has no checksum digit in column 69: {line!r}")
        want = tle_checksum(line)
        if int(line[68]) != want:
            raise TLEError(f"TLE line {k}{at} checksum is {line[68]}, computed {want}: {line!r}")
        _check_fields(k, line, at)
    if line1[2:7] != line2[2:7]:
        raise TLEError(
            f"TLE{at} catalogue numbers differ: line 1 {line1[2:7]!r}, line 2 {line2[2:7]!r}"
        )


def _is_path(source) -> bool:
    """A path, or a string that is one (one line, not a TLE or name line)."""
    if isinstance(source, os.PathLike):
        return True
    if not isinstance(source, str):
        return False
    t = source.strip().lstrip("\ufeff")
    return bool(t) and "\n" not in t and t[:2] not in ("0 ", "1 ", "2 ")


def _read_lines(source) -> tuple[str, list]:
    """``(label, lines)``; the label (the path, or "TLE text") goes into every error."""
    if isinstance(source, (list, tuple)):
        return "TLE lines", [str(x) for x in source]
    if _is_path(source):
        path = os.fspath(source)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"TLE file {path} not found")
        with open(path, "rb") as f:
            raw = f.read()
        return path, _decode(raw, path).splitlines()
    if hasattr(source, "read"):
        raw = source.read()
        name = str(getattr(source, "name", "TLE file object"))
        return name, (_decode(raw, name) if isinstance(raw, bytes) else raw).splitlines()
    return "TLE text", str(source).lstrip("\ufeff").splitlines()


def _decode(raw: bytes, label: str) -> str:
    try:
        return raw.decode("utf-8-sig")  # a byte-order mark is no part of the first line
    except UnicodeDecodeError as exc:
        raise TLEError(
            f"{label}: not text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); expected "
            "a TLE history (two or three lines per set)"
        ) from None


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
    FileNotFoundError
        A path that does not exist.
    TLEError
        On the first malformed line, naming the file and its line number; a file that
        is not text or holds no TLE.
    """
    from skyfield.iokit import parse_tle_file

    from aocs_lib.physics.environment import timescale

    label, raw_lines = _read_lines(source)
    lines = [ln.rstrip("\r\n").rstrip() for ln in raw_lines]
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
                raise TLEError(f"{label}: TLE line 1 at source line {i + 1} has no line 2 after it")
            validate_tle_lines(ln, lines[i + 1], where=f"{label}, source lines {i + 1}-{i + 2}")
            sets.append((name, ln, lines[i + 1]))
            name = ""
            i += 2
            continue
        if ln.startswith("2 "):
            raise TLEError(
                f"{label}: TLE line 2 at source line {i + 1} is not preceded by a line 1"
            )
        name = ln[2:].strip() if ln.startswith("0 ") else ln.strip()
        i += 1
    if not sets:
        raise TLEError(f"{label}: no TLE found (no line starting '1 ' followed by a line '2 ')")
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
    if mode not in ("latest", "nearest"):
        raise ValueError(f"mode {mode!r} unknown; expected 'latest' or 'nearest'")
    when = _as_utc(when)
    if not tles:
        raise TLEError("no TLEs to choose from")
    if mode == "nearest":
        return _warn_age(min(tles, key=lambda t: abs((t.epoch - when).total_seconds())), when)
    before = [t for t in tles if t.epoch <= when]
    if not before:
        first = min(t.epoch for t in tles)
        raise TLEError(
            f"no TLE at or before {when.isoformat()} (earliest epoch {first.isoformat()}); "
            "use mode='nearest'"
        )
    return _warn_age(max(before, key=lambda t: t.epoch), when)


def _warn_age(tle: TLE, when) -> TLE:
    warn_tle_age(tle.epoch, when, f"the TLE chosen for {when.isoformat()}",
                 "give a TLE history that covers the interval", stacklevel=4)
    return tle


def warn_tle_age(tle_epoch, when, subject: str, remedy: str, stacklevel: int = 3) -> float:
    """Warn (:class:`TLEAgeWarning`) when ``tle_epoch`` is more than
    :data:`TLE_AGE_WARN_DAYS` from ``when``; the message starts with ``subject`` and
    ends with ``remedy``. Returns the distance ``|tle_epoch - when|`` [days]."""
    when = _as_utc(when)
    days = abs((tle_epoch - when).total_seconds()) / 86400.0
    if days > TLE_AGE_WARN_DAYS:
        warnings.warn(
            f"{subject} has epoch {tle_epoch.isoformat()}, {days:.0f} days away (more than "
            f"{TLE_AGE_WARN_DAYS:g}): SGP4 drifts by km per day, so the orbit, the orbital "
            f"frame and the field along it are off; {remedy}",
            TLEAgeWarning,
            stacklevel=stacklevel,
        )
    return days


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
