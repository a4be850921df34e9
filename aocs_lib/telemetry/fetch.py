"""Download BugSat-1 frames from the SatNOGS DB API, and TLEs, into ``data/bugsat1/raw/``.

Usage (what ``make fetch-bugsat1`` runs)::

    SATNOGS_DB_TOKEN=... python -m aocs_lib.telemetry.fetch --out data/bugsat1/raw

For every interval (``--start``/``--end``, or by default P2 table 1 from
:mod:`aocs_lib.papers.p2`, each widened by ``--margin-s``) it requests
``GET {base}/api/telemetry/?satellite=<NORAD>&start=...&end=...`` (the NORAD number
of ``--satellite`` in :data:`aocs_lib.telemetry.decoders.DECODERS`) with
``Authorization: Token $SATNOGS_DB_TOKEN``, follows the ``next`` links of the
cursor-paginated pages (a bare-list answer from an older server is one page;
an RFC 5988 ``Link: <...>; rel="next"`` header is followed too), waits
``--min-interval-s`` between requests and honours ``429`` with
``Retry-After``.  Plain ``requests`` is used: the generated SatNOGS API client
drops the ``timestamp`` field.  Each interval is saved as one page object
``{"next": null, "previous": null, "results": [...]}`` in
``frames_<start>_<end>.json``, which :func:`aocs_lib.telemetry.frames.read_frames`
reads.

TLEs: ``{base}/api/tle/?norad_cat_id=<NORAD>`` gives the current set only; a
2022 history has to come from Space-Track (``gp_history``, account needed) and
can be passed with ``--tle-history FILE``: it is validated line by line and
copied to ``raw/tle_<NORAD>.txt`` (``tle_40014.txt`` for BugSat-1).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
import sys
import time
from pathlib import Path

from aocs_lib.telemetry.decoders import DECODERS, decoder

__all__ = ["FetchError", "fetch_telemetry", "fetch_tle", "main"]

DEFAULT_BASE = "https://db.satnogs.org"
NORAD = DECODERS["bugsat1"].norad


class FetchError(RuntimeError):
    """The download could not be done; the message says why and what to do."""


def _session(token):
    import requests

    s = requests.Session()
    s.headers["Accept"] = "application/json"
    s.headers["User-Agent"] = "aocs-workbench bugsat fetch"
    if token:
        s.headers["Authorization"] = f"Token {token}"
    return s


def _get(session, url, params, timeout, min_interval_s, max_retries, state):
    import requests

    for attempt in range(max_retries + 1):
        wait = state.get("next_ok", 0.0) - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        try:
            r = session.get(url, params=params, timeout=timeout)
        except requests.exceptions.RequestException as exc:
            raise FetchError(
                f"cannot reach {url} ({type(exc).__name__}: {exc}); fetching needs network "
                "access to the SatNOGS DB - without it the notebook uses the synthetic set "
                "in data/bugsat1/"
            ) from exc
        state["next_ok"] = time.monotonic() + min_interval_s
        if r.status_code == 429 and attempt < max_retries:
            retry = r.headers.get("Retry-After", "")
            time.sleep(float(retry) if retry.replace(".", "", 1).isdigit() else 2.0**attempt)
            continue
        if r.status_code in (401, 403):
            raise FetchError(
                f"{url} answered {r.status_code}: the SatNOGS DB telemetry API needs a valid "
                "token in SATNOGS_DB_TOKEN (db.satnogs.org, user settings -> API key)"
            )
        if r.status_code != 200:
            raise FetchError(f"{url} answered HTTP {r.status_code}: {r.text[:200]}")
        return r
    raise FetchError(f"{url}: still rate-limited (429) after {max_retries} retries")


def _next_link(resp, body):
    if isinstance(body, dict):
        return body.get("next")
    m = re.search(r'<([^>]+)>\s*;\s*rel="?next"?', resp.headers.get("Link", ""))
    return m.group(1) if m else None


def fetch_telemetry(
    start,
    end,
    *,
    token=None,
    base_url=DEFAULT_BASE,
    norad=NORAD,
    timeout=30.0,
    min_interval_s=1.0,
    max_retries=5,
    max_pages=10000,
):
    """All telemetry records of ``norad`` between ``start`` and ``end`` (UTC).

    Returns
    -------
    list of dict (the API's records, pages concatenated in order)
    """
    session = _session(token)
    fmt = "%Y-%m-%dT%H:%M:%SZ"
    url = f"{base_url.rstrip('/')}/api/telemetry/"
    params = {"satellite": norad, "start": start.strftime(fmt), "end": end.strftime(fmt)}
    records, state = [], {}
    for _ in range(max_pages):
        resp = _get(session, url, params, timeout, min_interval_s, max_retries, state)
        try:
            body = resp.json()
        except ValueError as exc:
            raise FetchError(f"{resp.url} did not return JSON: {resp.text[:200]!r}") from exc
        if isinstance(body, dict):
            if "results" not in body:
                raise FetchError(f"{resp.url}: JSON object without 'results': {list(body)[:5]}")
            records += body["results"]
        elif isinstance(body, list):
            records += body
        else:
            raise FetchError(f"{resp.url}: unexpected JSON {type(body).__name__}")
        nxt = _next_link(resp, body)
        if not nxt:
            return records
        url, params = nxt, None  # the next link carries the cursor and the filters
    raise FetchError(f"more than {max_pages} pages; raise --max-pages")


def fetch_tle(*, token=None, base_url=DEFAULT_BASE, norad=NORAD, timeout=30.0):
    """The current TLE of ``norad`` from the SatNOGS DB as three lines."""
    session = _session(token)
    url = f"{base_url.rstrip('/')}/api/tle/"
    r = _get(session, url, {"norad_cat_id": norad}, timeout, 0.0, 3, {})
    body = r.json()
    if not body:
        raise FetchError(f"{url}: no TLE for NORAD {norad}")
    rec = body[0] if isinstance(body, list) else body
    return rec.get("tle0", f"0 NORAD {norad}"), rec["tle1"], rec["tle2"]


def _intervals(args):
    from aocs_lib.telemetry.intervals import parse_intervals

    if args.start and args.end:
        s = _dt.datetime.fromisoformat(args.start.replace("Z", "+00:00"))
        e = _dt.datetime.fromisoformat(args.end.replace("Z", "+00:00"))
        return [(s, e)]
    from aocs_lib.papers import p2  # the default: the intervals P2 studied

    pad = _dt.timedelta(seconds=args.margin_s)
    return [
        (s - pad, s + _dt.timedelta(seconds=d) + pad) for s, d in parse_intervals(p2.intervals())
    ]


def main(argv=None):
    """Command line: see the module docstring; returns the exit status."""
    p = argparse.ArgumentParser(
        prog="python -m aocs_lib.telemetry.fetch", description=__doc__.split("\n")[0]
    )
    p.add_argument(
        "--satellite",
        default="bugsat1",
        choices=sorted(DECODERS),
        help="registered satellite (its NORAD number is requested)",
    )
    p.add_argument("--out", default="data/bugsat1/raw", help="output folder")
    p.add_argument("--base-url", default=os.environ.get("SATNOGS_DB_URL", DEFAULT_BASE))
    p.add_argument("--start", help="ISO UTC start (with --end: one custom interval)")
    p.add_argument("--end", help="ISO UTC end")
    p.add_argument("--margin-s", type=float, default=600.0, help="widen P2 intervals by this")
    p.add_argument("--min-interval-s", type=float, default=1.0, help="seconds between requests")
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--max-pages", type=int, default=10000)
    p.add_argument("--tle-history", help="a validated multi-TLE file to copy (e.g. Space-Track)")
    p.add_argument("--no-tle", action="store_true", help="skip the TLE download")
    args = p.parse_args(argv)
    norad = decoder(args.satellite).norad
    token = os.environ.get("SATNOGS_DB_TOKEN", "")
    out = Path(args.out)
    try:
        if not token:
            raise FetchError(
                "SATNOGS_DB_TOKEN is not set: the SatNOGS DB telemetry API needs an API token "
                "(db.satnogs.org -> user settings); export SATNOGS_DB_TOKEN=... and rerun"
            )
        out.mkdir(parents=True, exist_ok=True)
        for s, e in _intervals(args):
            recs = fetch_telemetry(
                s,
                e,
                token=token,
                base_url=args.base_url,
                norad=norad,
                timeout=args.timeout,
                min_interval_s=args.min_interval_s,
                max_pages=args.max_pages,
            )
            name = f"frames_{s:%Y%m%dT%H%M%S}_{e:%Y%m%dT%H%M%S}.json"
            page = {"next": None, "previous": None, "results": recs}
            (out / name).write_text(json.dumps(page, indent=1) + "\n")
            print(f"{name}: {len(recs)} records")
        if args.tle_history:
            from aocs_lib.telemetry.tle import read_tles

            tles = read_tles(args.tle_history)
            name = decoder(args.satellite).satellite.upper()
            text = "".join(f"{t.name or name}\n{t.line1}\n{t.line2}\n" for t in tles)
            (out / f"tle_{norad}.txt").write_text(text)
            print(f"tle_{norad}.txt: {len(tles)} validated TLEs from {args.tle_history}")
        elif not args.no_tle:
            name, l1, l2 = fetch_tle(
                token=token, base_url=args.base_url, norad=norad, timeout=args.timeout
            )
            from aocs_lib.telemetry.tle import validate_tle_lines

            validate_tle_lines(l1, l2, where="SatNOGS DB /api/tle/")
            (out / f"tle_{norad}_current.txt").write_text(f"{name}\n{l1}\n{l2}\n")
            print(
                f"tle_{norad}_current.txt: current TLE only; for past intervals pass a history "
                "with --tle-history (Space-Track gp_history)"
            )
    except FetchError as exc:
        print(f"fetch-bugsat1: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
