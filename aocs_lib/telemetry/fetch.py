"""Download BugSat-1 frames from the SatNOGS DB API, and TLEs, into ``data/bugsat1/raw/``.

Usage (what ``make fetch-bugsat1`` runs)::

    SATNOGS_DB_TOKEN=... python -m aocs_lib fetch --out data/bugsat1/raw

For every interval it is given (:func:`download`; the command line passes
``--start``/``--end``, or by default P2 table 1 from :mod:`aocs_lib.papers.p2`, each
widened by ``--margin-s``) it requests
``GET {base}/api/telemetry/?satellite=<NORAD>&start=...&end=...`` (the NORAD number
of ``--satellite`` in :data:`aocs_lib.telemetry.decoders.DECODERS`) with
``Authorization: Token $SATNOGS_DB_TOKEN``, follows the ``next`` links of the
cursor-paginated pages (a bare-list answer from an older server is one page;
an RFC 5988 ``Link: <...>; rel="next"`` header is followed too), waits
``--min-interval-s`` between requests and honours ``429`` / ``503`` with
``Retry-After`` as long as the wait fits in ``--timeout`` (the most seconds one
request may take, retries, waits and reading the answer included: a wall-clock
deadline, not a bound on each read). No answer may be longer than
``aocs_lib.limits.LIMITS.download_bytes`` (32 MiB), compressed or inflated.  Plain
``requests`` is used: the generated SatNOGS API client drops the ``timestamp`` field.
Each interval is saved as one page object ``{"next": null, "previous": null,
"results": [...]}`` in ``frames_<start>_<end>.json``, which
:func:`aocs_lib.telemetry.frames.read_frames` reads.

The token (``docs/reliability.md``): it is sent only to the origin (scheme, host,
port) of ``--base-url``, only over https (loopback excepted, for tests); a ``next``
link to another origin is refused, redirects are not followed, and any server text
quoted in a message has the token redacted.  Files are written atomically, and a
download never replaces an earlier file of the same interval that holds more records
(an empty page from a server that lost its data keeps the good file; ``--replace``
overrides).

TLEs: ``{base}/api/tle/?norad_cat_id=<NORAD>`` gives the current set only; a
2022 history has to come from Space-Track (``gp_history``, account needed) and
can be passed with ``--tle-history FILE``: it is validated line by line and
copied to ``raw/tle_<NORAD>.txt`` (``tle_40014.txt`` for BugSat-1).
"""

from __future__ import annotations

import datetime as _dt
import email.utils
import ipaddress
import json
import re
import socket
import sys
import threading
import time
from pathlib import Path
from urllib.parse import quote, urljoin, urlsplit

from aocs_lib import limits
from aocs_lib.io import atomic_write_text
from aocs_lib.telemetry.decoders import DECODERS, decoder

__all__ = ["FetchError", "download", "fetch_telemetry", "fetch_tle"]

DEFAULT_BASE = "https://db.satnogs.org"
NORAD = DECODERS["bugsat1"].norad


class FetchError(RuntimeError):
    """The download could not be done; the message says why and what to do."""


#: statuses retried (with Retry-After, or backing off) while the request's time lasts
RETRY_STATUSES = (429, 503)


def _origin(url: str) -> tuple[str, str, int | None]:
    u = urlsplit(url)
    port = u.port or {"https": 443, "http": 80}.get(u.scheme)
    return (u.scheme.lower(), (u.hostname or "").lower(), port)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_base(base_url: str) -> None:
    scheme, host, _ = _origin(base_url)
    if scheme not in ("http", "https") or not host:
        raise FetchError(f"--base-url {base_url!r} is not an http(s) URL")
    if scheme != "https" and not _is_loopback(host):
        raise FetchError(
            f"--base-url {base_url!r}: the API token is sent only over https (plain http "
            "only to this machine, for tests); use https://"
        )


def _redact(text, token) -> str:
    """``text`` with the token (and its quoted forms) replaced, control characters out."""
    text = str(text)
    if token and len(token) >= 4:  # shorter is no secret, and would blank out every word
        for form in {token, quote(token, safe=""), json.dumps(token)[1:-1]}:
            text = text.replace(form, "<token>")
    text = re.sub(r"(?i)(authorization\W{0,3}\s*token\s+)\S+", r"\1<token>", text)
    return "".join(c if c.isprintable() or c in "\n\t" else "?" for c in text)


def _session():
    import requests

    s = requests.Session()
    s.headers["Accept"] = "application/json"
    s.headers["User-Agent"] = "aocs-workbench bugsat fetch"
    s.trust_env = False  # no .netrc credentials or proxies picked up behind our back
    s.watchdog = _Watchdog()
    adapter = _watched_adapter(s.watchdog)
    s.mount("http://", adapter)
    s.mount("https://", adapter)
    return s


class _Watchdog:
    """Shuts down every socket of a session when the running request's deadline passes.

    requests' ``timeout`` bounds each read, so a server sending one byte every few
    seconds (in its headers or its body) is never cut by it; shutting the socket down
    from a timer wakes the blocked read at once, whatever it was reading.
    """

    def __init__(self):
        self._socks = []
        self._timer = None
        self.expired = False

    def add(self, sock) -> None:
        self._socks = [s for s in self._socks if s.fileno() != -1] + [sock]

    def start(self, seconds: float) -> None:
        self.expired = False
        self._timer = threading.Timer(max(0.0, seconds), self._expire)
        self._timer.daemon = True
        self._timer.start()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()

    def _expire(self) -> None:
        self.expired = True
        for s in self._socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


def _watched_adapter(watchdog):
    """A requests adapter whose connections hand their sockets to ``watchdog``."""
    from requests.adapters import HTTPAdapter
    from urllib3.connection import HTTPConnection, HTTPSConnection
    from urllib3.connectionpool import HTTPConnectionPool, HTTPSConnectionPool

    class Watched:
        def _new_conn(self):
            sock = super()._new_conn()
            watchdog.add(sock)
            return sock

    class Conn(Watched, HTTPConnection):
        pass

    class TLSConn(Watched, HTTPSConnection):
        pass

    class Pool(HTTPConnectionPool):
        ConnectionCls = Conn

    class TLSPool(HTTPSConnectionPool):
        ConnectionCls = TLSConn

    class Adapter(HTTPAdapter):
        def init_poolmanager(self, *args, **kwargs):
            super().init_poolmanager(*args, **kwargs)
            self.poolmanager.pool_classes_by_scheme = {"http": Pool, "https": TLSPool}

    return Adapter()


def _mib(n: int) -> str:
    return f"{n / 2**20:.6g} MiB"


def _read_body(r, url: str) -> None:
    """Read the answer into ``r`` (``r.content``), refused past the size limit.

    The limit (``LIMITS.download_bytes``) applies to what comes over the wire and to
    what it inflates to (``Content-Encoding: gzip``): a megabyte of gzip can inflate to
    gigabytes.
    """
    cap = limits.LIMITS.download_bytes
    where = "the limit of one answer (aocs_lib.limits.LIMITS.download_bytes)"
    announced = r.headers.get("Content-Length", "")
    if announced.strip().isdigit() and int(announced) > cap:
        r.close()
        raise FetchError(
            f"{url} announces {_mib(int(announced))}, more than {_mib(cap)}, {where}; "
            "not reading it"
        )
    chunks, size = [], 0
    for chunk in r.iter_content(1 << 16):
        size += len(chunk)
        wire = r.raw.tell()
        if size > cap or wire > cap:
            r.close()
            enc = r.headers.get("Content-Encoding", "")
            if enc and size > wire:
                raise FetchError(
                    f"{url}: its {enc} answer inflates past {_mib(cap)}, {where}, from "
                    f"{limits.format_bytes(wire)} read; refused (a decompression bomb, or "
                    "far more than a page)"
                )
            raise FetchError(f"{url}: the answer is more than {_mib(cap)}, {where}; refused")
        chunks.append(chunk)
    r._content, r._content_consumed = b"".join(chunks), True


def _retry_after(value: str) -> float | None:
    """Seconds of a ``Retry-After`` header (delta-seconds or an HTTP date)."""
    value = (value or "").strip()
    if re.fullmatch(r"\d+(\.\d+)?", value):
        return float(value)
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when is None:
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=_dt.timezone.utc)
    return max(0.0, (when - _dt.datetime.now(_dt.timezone.utc)).total_seconds())


def _get(session, url, params, timeout, min_interval_s, max_retries, state, token, base_url):
    """One GET with the token (only to the API's origin), retried within ``timeout`` s."""
    import requests

    if _origin(url) != _origin(base_url):
        raise FetchError(
            f"refusing to request {_redact(url, token)[:200]}: not the API host "
            f"{base_url} (the token is sent only there)"
        )
    headers = {"Authorization": f"Token {token}"} if token else {}
    deadline = time.monotonic() + timeout
    for attempt in range(max_retries + 1):
        wait = state.get("next_ok", 0.0) - time.monotonic()
        if wait > 0:
            time.sleep(min(wait, max(0.0, deadline - time.monotonic())))
        left = deadline - time.monotonic()
        if left <= 0:
            raise FetchError(f"{url}: no answer within --timeout {timeout:g} s")
        watchdog = session.watchdog
        watchdog.start(left)  # the whole request: connect, headers, body
        try:
            r = session.get(
                url, params=params, headers=headers, timeout=left, allow_redirects=False,
                stream=True,
            )
            if not 300 <= r.status_code < 400:
                _read_body(r, _redact(url, token))
            if watchdog.expired:  # cut short: what arrived is not the whole answer
                raise OSError("deadline")
        except (requests.exceptions.RequestException, OSError) as exc:
            if watchdog.expired:
                raise FetchError(
                    f"{_redact(url, token)}: no complete answer within --timeout "
                    f"{timeout:g} s (the whole request, reading the answer included); the "
                    "server is too slow or stalls: rerun later (or raise --timeout)"
                ) from None
            raise FetchError(
                f"cannot reach {url} ({type(exc).__name__}: {_redact(exc, token)}); fetching "
                "needs network access to the SatNOGS DB - without it the notebook uses the "
                "synthetic set in data/bugsat1/"
            ) from None
        finally:
            watchdog.stop()
        state["next_ok"] = time.monotonic() + min_interval_s
        if r.status_code in RETRY_STATUSES and attempt < max_retries:
            pause = _retry_after(r.headers.get("Retry-After", ""))
            pause = 2.0**attempt if pause is None else pause
            if pause > deadline - time.monotonic():
                raise FetchError(
                    f"{url} answered {r.status_code} and asks to retry after {pause:g} s, "
                    f"beyond --timeout {timeout:g} s; rerun later (or raise --timeout)"
                )
            time.sleep(pause)
            continue
        if 300 <= r.status_code < 400:
            where = _redact(r.headers.get("Location", "?"), token)[:200]
            raise FetchError(
                f"{url} redirects ({r.status_code}) to {where}; redirects are not followed "
                "with the token: give the final address as --base-url"
            )
        if r.status_code in (401, 403):
            raise FetchError(
                f"{url} answered {r.status_code}: the SatNOGS DB telemetry API needs a valid "
                "token in SATNOGS_DB_TOKEN (db.satnogs.org, user settings -> API key)"
            )
        if r.status_code != 200:
            raise FetchError(
                f"{url} answered HTTP {r.status_code}: {_redact(r.text[:200], token)!r}"
            )
        return r
    raise FetchError(
        f"{url}: still rate-limited ({r.status_code}) after {max_retries} retries"
    )


def _next_link(resp, body):
    if isinstance(body, dict):
        nxt = body.get("next")
        if nxt is not None and not isinstance(nxt, str):
            raise FetchError(f"{resp.url}: 'next' is {type(nxt).__name__}, not a URL")
    else:
        m = re.search(r'<([^>]+)>\s*;\s*rel="?next"?', resp.headers.get("Link", ""))
        nxt = m.group(1) if m else None
    return urljoin(resp.url, nxt) if nxt else None


def _json(resp, token):
    try:
        return resp.json()
    except ValueError:
        raise FetchError(
            f"{resp.url} did not return JSON: {_redact(resp.text[:200], token)!r}"
        ) from None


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

    Parameters
    ----------
    token : str
        SatNOGS DB API token, sent only to the origin of ``base_url`` (https, or
        loopback); never printed.
    timeout : float
        The most seconds one request may take, waits for ``Retry-After`` included.
    max_retries : int
        Retries of a ``429`` / ``503`` answer (within ``timeout``).

    Returns
    -------
    list of dict (the API's records, pages concatenated in order)

    Raises
    ------
    FetchError
        Unreachable host, bad token, an answer that is not a page, a ``next`` link to
        another host, a redirect, or a rate limit that outlasts ``timeout``; server text
        in the message has the token redacted.
    """
    _check_base(base_url)
    session = _session()
    fmt = "%Y-%m-%dT%H:%M:%SZ"
    url = f"{base_url.rstrip('/')}/api/telemetry/"
    params = {"satellite": norad, "start": start.strftime(fmt), "end": end.strftime(fmt)}
    records, state, seen = [], {}, set()
    for page in range(1, max_pages + 1):
        resp = _get(
            session, url, params, timeout, min_interval_s, max_retries, state, token, base_url
        )
        body = _json(resp, token)
        if isinstance(body, dict):
            if not isinstance(body.get("results"), list):
                raise FetchError(
                    f"{resp.url}: JSON object without a 'results' list: "
                    f"{_redact(list(body)[:5], token)}"
                )
            records += body["results"]
        elif isinstance(body, list):
            records += body
        else:
            raise FetchError(f"{resp.url}: unexpected JSON {type(body).__name__}")
        nxt = _next_link(resp, body)
        if not nxt:
            return records
        if _origin(nxt) != _origin(base_url):
            raise FetchError(
                f"page {page} of {base_url} names a next page on another host "
                f"({_redact(nxt, token)[:200]}); not following it: the token is sent only "
                "to the API host"
            )
        if nxt in seen:
            raise FetchError(f"page {page} links back to an earlier page ({nxt}); stopping")
        seen.add(nxt)
        url, params = nxt, None  # the next link carries the cursor and the filters
    raise FetchError(f"more than {max_pages} pages; raise --max-pages")


def fetch_tle(*, token=None, base_url=DEFAULT_BASE, norad=NORAD, timeout=30.0):
    """The current TLE of ``norad`` from the SatNOGS DB as three lines."""
    _check_base(base_url)
    session = _session()
    url = f"{base_url.rstrip('/')}/api/tle/"
    r = _get(session, url, {"norad_cat_id": norad}, timeout, 0.0, 3, {}, token, base_url)
    body = _json(r, token)
    if not body:
        raise FetchError(f"{url}: no TLE for NORAD {norad}")
    rec = body[0] if isinstance(body, list) else body
    if not isinstance(rec, dict) or not all(isinstance(rec.get(k), str) for k in ("tle1", "tle2")):
        raise FetchError(f"{url}: answer has no 'tle1' and 'tle2' text")
    return str(rec.get("tle0") or f"0 NORAD {norad}"), rec["tle1"], rec["tle2"]


def download(
    out,
    intervals,
    *,
    satellite,
    token,
    base_url=DEFAULT_BASE,
    timeout=30.0,
    min_interval_s=1.0,
    max_pages=10000,
    tle_history=None,
    no_tle=False,
    replace=False,
) -> int:
    """Download the frames of every ``(start, end)`` UTC datetime pair of ``intervals``
    and a TLE into folder ``out`` (what ``python -m aocs_lib fetch`` runs; see the module
    docstring); a message on stderr for each problem.

    Returns
    -------
    int
        0 when every interval was written, 1 when an earlier, longer download was kept,
        2 on an error.
    """
    norad = decoder(satellite).norad
    out = Path(out)
    kept = 0
    try:
        if not token:
            raise FetchError(
                "SATNOGS_DB_TOKEN is not set: the SatNOGS DB telemetry API needs an API token "
                "(db.satnogs.org -> user settings); export SATNOGS_DB_TOKEN=... and rerun"
            )
        _check_base(base_url)
        if out.exists() and not out.is_dir():
            raise FetchError(f"--out {out} is a file, not a folder")
        out.mkdir(parents=True, exist_ok=True)
        for s, e in intervals:
            recs = fetch_telemetry(
                s,
                e,
                token=token,
                base_url=base_url,
                norad=norad,
                timeout=timeout,
                min_interval_s=min_interval_s,
                max_pages=max_pages,
            )
            name = f"frames_{s:%Y%m%dT%H%M%S}_{e:%Y%m%dT%H%M%S}.json"
            before = _records_in(out / name)
            if before is not None and len(recs) < before and not replace:
                kept += 1
                print(
                    f"fetch-bugsat1: {name}: the server returned {len(recs)} records, the "
                    f"earlier download holds {before}; kept it (--replace to overwrite)",
                    file=sys.stderr,
                )
                continue
            page = {
                "next": None,
                "previous": None,
                "results": recs,
                "fetched_from": f"{base_url.rstrip('/')}/api/telemetry/",
                "fetched_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            }
            atomic_write_text(out / name, json.dumps(page, indent=1) + "\n")
            print(f"{name}: {len(recs)} records")
        if tle_history:
            from aocs_lib.telemetry.tle import read_tles

            tles = read_tles(tle_history)
            name = decoder(satellite).satellite.upper()
            text = "".join(f"{t.name or name}\n{t.line1}\n{t.line2}\n" for t in tles)
            atomic_write_text(out / f"tle_{norad}.txt", text)
            print(f"tle_{norad}.txt: {len(tles)} validated TLEs from {tle_history}")
        elif not no_tle:
            name, l1, l2 = fetch_tle(
                token=token, base_url=base_url, norad=norad, timeout=timeout
            )
            from aocs_lib.telemetry.tle import validate_tle_lines

            validate_tle_lines(l1, l2, where="SatNOGS DB /api/tle/")
            atomic_write_text(out / f"tle_{norad}_current.txt", f"{name}\n{l1}\n{l2}\n")
            print(
                f"tle_{norad}_current.txt: current TLE only; for past intervals pass a history "
                "with --tle-history (Space-Track gp_history)"
            )
    except (FetchError, ValueError, OSError) as exc:  # TLEError is a ValueError
        print(f"fetch-bugsat1: {_redact(exc, token)}", file=sys.stderr)
        return 2
    return 1 if kept else 0


def _records_in(path: Path) -> int | None:
    """Records in an earlier download (None: no file, or not a readable page)."""
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(body, dict) and isinstance(body.get("results"), list):
        return len(body["results"])
    return len(body) if isinstance(body, list) else None

