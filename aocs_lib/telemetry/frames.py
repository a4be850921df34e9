"""SatNOGS frames -> telemetry Dataset, for any satellite of the decoder registry.

Two input shapes (docs/conventions.md §4 step 1):

* SatNOGS DB API telemetry records (JSON): either a bare list (older servers)
  or the cursor-paginated object ``{"next", "previous", "results": [...]}``;
  each record has ``frame`` (hex, any case), ``timestamp`` (ISO-8601 UTC,
  ``Z``, optional fraction), and optionally ``observer``, ``observation_id``,
  ``app_source``.  A file may also hold a list of such pages (what
  :mod:`aocs_lib.telemetry.fetch` writes).
* The SatNOGS DB CSV export: ``|``-delimited, no header,
  ``YYYY-mm-dd HH:MM:SS|FRAME[|observation_id|observer]``, newest first.

Frames are decoded with the satellite's ``satnogsdecoders.decoder`` class
(:data:`aocs_lib.telemetry.decoders.DECODERS`; BugSat-1: ``Bugsat1``).  Its
``get_fields`` returns raw integers; the scalings of the decoder's ``.ksy``,
declared in the registry, are applied here.  Text messages and broken frames are
counted per reason, never fatal.

Every failure to read names the file and the reason (a missing path is a
``FileNotFoundError``; an empty file, text that is not JSON or not UTF-8, JSON of
another shape, or sources from which no beacon decodes are ``ValueError``); a string
is taken as a path unless it looks like data (JSON, or a line with ``|``).
``data_source`` comes from the content: receptions marked by the synthetic
generator (``app_source = "synthetic"``, or a station named ``SYN<k>-<locator>`` in
a CSV export, which has no ``app_source``) make ``"synthetic"``, others ``"real"``,
both ``"mixed"`` -- never the file name.

The measurement time is the on-board clock (BugSat-1: ``rtc_s``, UNIX seconds);
the reception time of the first station that received the beacon is kept beside
it.  Several stations receiving one beacon give duplicates: same bytes, or the
same beacon key (BugSat-1: ``(rtc_s, uptime_s)``; a station that flipped a bit
in another field); the first reception is kept.
"""

from __future__ import annotations

import collections
import csv
import datetime as _dt
import json
import os
import re
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from aocs_lib.telemetry.decoders import decoder as _registered

__all__ = [
    "Reception",
    "SUN_NORM_TOLERANCE",
    "read_api_json",
    "read_csv_export",
    "read_receptions",
    "decode_frame",
    "decode_receptions",
    "read_frames",
]

#: a decoded sun vector whose norm is off 1 by more than this is "no Sun"
#: (the sensor reports zeros in eclipse)
SUN_NORM_TOLERANCE = 0.2


@dataclass(frozen=True)
class Reception:
    """One reception of one frame by one station."""

    frame: bytes
    received: _dt.datetime  # UTC, tz-aware
    observer: str = ""
    observation_id: int = -1
    app_source: str = ""


def _parse_time(s: str) -> _dt.datetime:
    """ISO-8601 / SatNOGS CSV time -> tz-aware UTC datetime."""
    s = s.strip()
    if s.endswith("Z") or s.endswith("z"):
        s = s[:-1] + "+00:00"
    t = _dt.datetime.fromisoformat(s.replace(" ", "T", 1) if "T" not in s else s)
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return t.astimezone(_dt.timezone.utc)


def _records_from_json(obj, label="SatNOGS JSON"):
    """Yield records from a bare list, a paginated page, or a list of pages."""
    if isinstance(obj, dict):
        if not isinstance(obj.get("results"), list):
            raise ValueError(
                f"{label}: JSON object has no 'results' list; expected a bare list of records "
                "or a page {'next', 'previous', 'results'}"
            )
        yield from obj["results"]
    elif isinstance(obj, list):
        for k, item in enumerate(obj):
            if isinstance(item, dict) and "results" in item and "frame" not in item:
                if not isinstance(item["results"], list):
                    raise ValueError(
                        f"{label}: page {k} has 'results' = {str(item['results'])[:40]!r}; "
                        "expected a list of records"
                    )
                yield from item["results"]
            else:
                yield item
    else:
        raise ValueError(
            f"{label}: SatNOGS JSON top level is {type(obj).__name__} ({str(obj)[:40]!r}); "
            "expected a list of records or a page object"
        )


def _bad(counter, reason):
    counter[reason] += 1
    return None


def _reception_from_record(rec, counter):
    if not isinstance(rec, dict):
        return _bad(counter, "bad_record")
    try:
        frame = bytes.fromhex(str(rec["frame"]).strip())
    except (KeyError, ValueError, TypeError):
        return _bad(counter, "bad_hex")
    try:
        received = _parse_time(str(rec["timestamp"]))
    except (KeyError, ValueError, TypeError):
        return _bad(counter, "bad_timestamp")
    obs_id = rec.get("observation_id")
    try:
        obs_id = int(obs_id) if obs_id not in (None, "") else -1
    except (TypeError, ValueError):
        obs_id = -1
    return Reception(
        frame,
        received,
        str(rec.get("observer") or ""),
        obs_id,
        str(rec.get("app_source") or ""),
    )


def _is_path(source) -> bool:
    """A path, or a string that is one (not JSON, not a CSV line)."""
    if isinstance(source, os.PathLike):
        return True
    if not isinstance(source, str):
        return False
    t = source.strip()
    return bool(t) and "\n" not in t and "|" not in t and t[:1] not in ("[", "{")


def _label(source) -> str:
    return str(source) if _is_path(source) else "SatNOGS text"


def _read_text(source):
    """``(label, text)`` of a path, file object or text; the path named in every error."""
    if _is_path(source):
        path = os.fspath(source)
        if not os.path.exists(path):
            raise FileNotFoundError(f"SatNOGS export {path} not found")
        if os.path.isdir(path):
            raise ValueError(f"SatNOGS export {path} is a folder; give its files")
        with open(path, "rb") as f:
            raw = f.read()
        return path, _decode(raw, path)
    if hasattr(source, "read"):
        name = str(getattr(source, "name", "SatNOGS file object"))
        raw = source.read()
        return name, _decode(raw, name) if isinstance(raw, bytes) else raw
    if isinstance(source, bytes):
        return "SatNOGS bytes", _decode(source, "SatNOGS bytes")
    return "SatNOGS text", str(source)


def _decode(raw: bytes, label: str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{label}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
            "expected SatNOGS JSON or a CSV export, not a binary file"
        ) from None


def _parse_json(text: str, label: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{label}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}); "
            "a truncated download?"
        ) from None


def read_api_json(source, counter=None):
    """Receptions from SatNOGS DB API telemetry JSON.

    Parameters
    ----------
    source : path, file object, JSON text, or already-parsed list / dict
    counter : collections.Counter, optional
        Receives one count per unreadable record, keyed by reason.

    Returns
    -------
    list of Reception, in file order.
    """
    counter = collections.Counter() if counter is None else counter
    if isinstance(source, (list, dict)):
        obj, label = source, "SatNOGS JSON"
    else:
        label, text = _read_text(source)
        if not text.strip():
            raise ValueError(f"{label}: empty; expected SatNOGS JSON")
        obj = _parse_json(text, label)
    out = []
    for rec in _records_from_json(obj, label):
        r = _reception_from_record(rec, counter)
        if r is not None:
            out.append(r)
    return out


def read_csv_export(source, counter=None):
    """Receptions from the SatNOGS DB CSV export (``time|frame[|obs_id|observer]``).

    Parameters
    ----------
    source : path, file object or CSV text
    counter : collections.Counter, optional
        Receives one count per unreadable line, keyed by reason.
    """
    counter = collections.Counter() if counter is None else counter
    _, text = _read_text(source)
    return _csv_receptions(text, counter)


def _csv_receptions(text: str, counter) -> list:
    out = []
    for line in text.splitlines():
        try:  # line by line: a malformed line (a NUL, a huge field) is one bad record
            row = next(csv.reader([line.replace("\0", "\ufffd")], delimiter="|"), [])
        except csv.Error:
            _bad(counter, "bad_record")
            continue
        if not row or not "".join(row).strip():
            continue
        if len(row) < 2:
            _bad(counter, "bad_record")
            continue
        rec = {"timestamp": row[0], "frame": row[1]}
        if len(row) > 2:
            rec["observation_id"] = row[2]
        if len(row) > 3:
            rec["observer"] = row[3]
        r = _reception_from_record(rec, counter)
        if r is not None:
            out.append(r)
    return out


def read_receptions(source, counter=None):
    """Receptions from a JSON or CSV export, told apart by the content.

    Raises
    ------
    FileNotFoundError
        A path that does not exist.
    ValueError
        An empty file, text that is not UTF-8, JSON that is truncated or not a list of
        records / page (the file named).
    """
    if isinstance(source, (list, dict)):
        return read_api_json(source, counter)
    label, text = _read_text(source)
    if not text.strip():
        raise ValueError(f"{label}: empty; expected SatNOGS JSON or a CSV export")
    if text.lstrip()[:1] in ("[", "{") or _json_like(text):
        counter = collections.Counter() if counter is None else counter
        out = []
        for rec in _records_from_json(_parse_json(text, label), label):
            r = _reception_from_record(rec, counter)
            if r is not None:
                out.append(r)
        return out
    return _csv_receptions(text, collections.Counter() if counter is None else counter)


def _json_like(text: str) -> bool:
    """A JSON scalar (a number, a string, true/false/null) rather than CSV rows."""
    t = text.strip()
    if "|" in t:
        return False
    try:
        json.loads(t)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------------------
# decoding


def decode_frame(frame: bytes, satellite=None):
    """Decode one frame with the satellite's SatNOGS decoder.

    Parameters
    ----------
    frame : bytes
    satellite : str or Decoder, optional
        A key of :data:`aocs_lib.telemetry.decoders.DECODERS`; default the registry's
        only one (:func:`~aocs_lib.telemetry.decoders.decoder`).

    Returns
    -------
    (kind, fields) where kind is ``"telemetry"`` (fields: dict of raw integers),
    ``"message"`` (fields: ``{"message": str}``) or ``"broken:<reason>"``
    (fields: None).  Never raises on bad bytes.
    """
    import kaitaistruct

    spec = _registered(satellite)
    dec, cls = spec.satnogs()
    try:
        struct = cls.from_bytes(bytes(frame))
        fields = dec.get_fields(struct, empty=False)
    except EOFError:
        return "broken:truncated", None
    except kaitaistruct.ValidationFailedError:
        return "broken:validation", None
    except kaitaistruct.KaitaiStructError:
        return "broken:kaitai", None
    except UnicodeDecodeError:
        return "broken:bad_text", None
    except Exception as exc:  # noqa: BLE001 - a corrupted frame must never stop a study
        return f"broken:{type(exc).__name__}", None
    if spec.message_field in fields:
        return "message", {"message": fields[spec.message_field]}
    if any(k not in fields for k in spec.raw_fields):
        return "broken:not_telemetry", None
    return "telemetry", fields


@dataclass
class DecodeReport:
    """Counts per outcome of :func:`decode_receptions`."""

    n_receptions: int = 0
    decoded: int = 0
    duplicate: int = 0
    message: int = 0
    broken: int = 0
    reasons: collections.Counter = field(default_factory=collections.Counter)
    messages: list = field(default_factory=list)

    def as_dict(self):
        return {
            "receptions": self.n_receptions,
            "decoded": self.decoded,
            "duplicate": self.duplicate,
            "message": self.message,
            "broken": self.broken,
            "broken_reasons": dict(self.reasons),
        }


def decode_receptions(receptions, read_errors=None, satellite=None):
    """Decode, drop duplicate receptions, scale; one row per beacon.

    Parameters
    ----------
    receptions : iterable of Reception
    read_errors : Counter, optional
        Unreadable records met while reading the export; counted as broken.
    satellite : str or Decoder, optional
        A key of :data:`aocs_lib.telemetry.decoders.DECODERS`; default the registry's
        only one (:func:`~aocs_lib.telemetry.decoders.decoder`).

    Returns
    -------
    rows : list of dict (sorted by the on-board time), report : DecodeReport
    """
    spec = _registered(satellite)
    report = DecodeReport()
    for reason, n in (read_errors or {}).items():
        report.broken += n
        report.reasons[reason] += n
        report.n_receptions += n
    seen_bytes = {}
    seen_key = {}
    rows = []
    # the export is newest first; keep the earliest reception of each beacon
    for rec in sorted(receptions, key=lambda r: r.received):
        report.n_receptions += 1
        if rec.frame in seen_bytes:
            report.duplicate += 1
            if seen_bytes[rec.frame] is not None:
                rows[seen_bytes[rec.frame]]["n_receptions"] += 1
            continue
        kind, f = decode_frame(rec.frame, spec)
        if kind == "message":
            report.message += 1
            report.messages.append((rec.received.isoformat(), f["message"]))
            seen_bytes[rec.frame] = None
            continue
        if kind != "telemetry":
            report.broken += 1
            report.reasons[kind.split(":", 1)[1]] += 1
            continue
        key = tuple(f[k] for k in spec.beacon_key)
        if key in seen_key:
            report.duplicate += 1
            rows[seen_key[key]]["n_receptions"] += 1
            seen_bytes[rec.frame] = seen_key[key]
            continue
        report.decoded += 1
        seen_key[key] = seen_bytes[rec.frame] = len(rows)
        rows.append(_scaled_row(f, rec, spec))
    rows.sort(key=lambda r: r[spec.time_field])
    return rows, report


def _scaled_row(f, rec, spec):
    row = {v.name: v.value(f) for v in spec.fields}
    row.update(
        reception_time=rec.received,
        observer=rec.observer,
        observation_id=rec.observation_id,
        n_receptions=1,
    )
    return row


def _utc64(t):
    return np.datetime64(t.astimezone(_dt.timezone.utc).replace(tzinfo=None), "ns")


def telemetry_dataset(rows, report, source="", data_source="unknown", satellite=None):
    """Rows of :func:`decode_receptions` -> Dataset (dim ``time`` = on-board time).

    One variable per field of the satellite's :class:`~aocs_lib.telemetry.decoders.Decoder`,
    plus ``sun_valid`` (a Sun vector of about unit norm: the sensor reports zeros
    in eclipse) and the reception bookkeeping.
    """
    spec = _registered(satellite)
    n = len(rows)
    time = np.array(
        [np.datetime64(r[spec.time_field], "s").astype("datetime64[ns]") for r in rows],
        dtype="datetime64[ns]",
    )
    variables = {}
    for fld in spec.fields:
        attrs = _a(fld.units, fld.long_name)
        if fld.integer:
            variables[fld.name] = ("time", np.array([r[fld.name] for r in rows], np.int64), attrs)
        elif len(fld.raw) == 1:
            variables[fld.name] = ("time", np.array([r[fld.name] for r in rows], float), attrs)
        else:
            values = np.array([r[fld.name] for r in rows], dtype=float).reshape(n, len(fld.raw))
            variables[fld.name] = (("time", "axis"), values, attrs)
    norm = np.linalg.norm(variables["sun_body"][1], axis=1)
    variables["sun_valid"] = (
        "time",
        np.abs(norm - 1.0) < SUN_NORM_TOLERANCE,
        _a("1", f"sun vector present (|S| within {SUN_NORM_TOLERANCE} of 1)"),
    )
    variables.update(
        {
            "reception_time": (
                "time",
                np.array([_utc64(r["reception_time"]) for r in rows], dtype="datetime64[ns]"),
                {"long_name": "first reception time (UTC)"},
            ),
            "n_receptions": (
                "time",
                np.array([r["n_receptions"] for r in rows], dtype=np.int64),
                _a("1", "stations that received the beacon"),
            ),
            "observer": (
                "time",
                np.array([r["observer"] for r in rows], dtype=object).astype(str),
                {"long_name": "first receiving station"},
            ),
            "observation_id": (
                "time",
                np.array([r["observation_id"] for r in rows], dtype=np.int64),
                _a("1", "SatNOGS observation id (-1 unknown)"),
            ),
        }
    )
    ds = xr.Dataset(
        variables,
        coords={
            "time": ("time", time, {"long_name": f"on-board time {spec.time_field} (UTC)"}),
            "axis": ["x", "y", "z"],
        },
    )
    ds.attrs.update(
        {
            "title": f"{spec.satellite} beacon telemetry",
            "source": str(source),
            "data_source": data_source,
            "satellite": spec.satellite,
            "norad": int(spec.norad),
            "decoder": f"satnogsdecoders.decoder.{spec.satnogs_class}",
            "frame_counts": json.dumps(report.as_dict()),
        }
    )
    for k, v in report.as_dict().items():
        if k != "broken_reasons":
            ds.attrs[f"n_{k}"] = int(v)
    return ds


def _a(units, long_name):
    return {"units": units, "long_name": long_name}


def read_frames(source, satellite=None, *, data_source=None):
    """Read a SatNOGS export (JSON or CSV, path or text or parsed) -> telemetry Dataset.

    The Dataset's ``frame_counts`` attr (JSON) and ``n_decoded``, ``n_duplicate``,
    ``n_message``, ``n_broken`` attrs give the outcome of every reception.
    ``data_source`` defaults to what the content says (``"synthetic"``, ``"real"``,
    ``"mixed"``; see the module docstring), never to the file name.

    Parameters
    ----------
    source : path (or list of paths), text, or already-parsed JSON
    satellite : str or Decoder, optional
        A key of :data:`aocs_lib.telemetry.decoders.DECODERS`; default the registry's
        only one (:func:`~aocs_lib.telemetry.decoders.decoder`).
    data_source : str, optional
        ``"synthetic"`` or ``"real"``, stored in the attrs.

    Raises
    ------
    FileNotFoundError
        A path that does not exist (each of a list is checked).
    ValueError
        For a satellite without a registered decoder (the message lists them); an
        empty, binary, truncated or wrongly shaped file (named); no beacon decoded from
        all sources together (the counts per reason given).
    """
    spec = _registered(satellite)
    sources = (
        list(source)
        if isinstance(source, (list, tuple))
        and source
        and isinstance(source[0], (str, os.PathLike))
        else [source]
    )
    counter = collections.Counter()
    receptions = []
    for src in sources:
        receptions += read_receptions(src, counter)
    rows, report = decode_receptions(receptions, counter, spec)
    name = ";".join(str(s) for s in sources if _is_path(s))
    if not rows:
        what = name or "the given records"
        raise ValueError(
            f"{what}: no {spec.satellite} telemetry beacon decoded "
            f"({_counts(report)}); expected SatNOGS frames of NORAD {spec.norad}"
        )
    _refuse_repeated_times(rows, spec, name or "the given records")
    if data_source is None:
        data_source = _data_source(receptions)
    return telemetry_dataset(rows, report, source=name, data_source=data_source, satellite=spec)


def _refuse_repeated_times(rows, spec, what: str) -> None:
    """Two beacons of one on-board time that differ contradict each other (as a table's
    repeated time does): both cannot be the attitude at that time."""
    t = spec.time_field
    seen = {}
    for r in rows:
        first = seen.setdefault(r[t], r)
        if first is not r:
            others = [k for k in spec.beacon_key if k != t]
            differ = ", ".join(f"{k} {first[k]} and {r[k]}" for k in others if first[k] != r[k])
            when = _dt.datetime.fromtimestamp(r[t], _dt.timezone.utc).isoformat()
            raise ValueError(
                f"{what}: repeated on-board time {t} = {r[t]} ({when}) in two beacons that "
                f"differ ({differ or 'in their fields'}; observations {first['observation_id']} "
                f"and {r['observation_id']}): they contradict each other; remove the wrong one"
            )


#: station names of the synthetic generator (``SYN<k>-<Maidenhead locator>``)
_SYNTHETIC_STATION = re.compile(r"^SYN\d+-[A-Za-z]{2}\d{2}[A-Za-z]{2}$")


def _data_source(receptions) -> str:
    """``"synthetic"``, ``"real"`` or ``"mixed"``, from the receptions' own marks."""
    syn = [
        r.app_source == "synthetic" or bool(_SYNTHETIC_STATION.match(r.observer))
        for r in receptions
    ]
    if syn and all(syn):
        return "synthetic"
    return "mixed" if any(syn) else "real"


def _counts(report) -> str:
    d = report.as_dict()
    parts = [f"{d['receptions']} reception(s)"]
    parts += [f"{d[k]} {k}" for k in ("duplicate", "message", "broken") if d[k]]
    if d["broken_reasons"]:
        parts.append("broken: " + ", ".join(f"{k} {v}" for k, v in d["broken_reasons"].items()))
    return "; ".join(parts)
