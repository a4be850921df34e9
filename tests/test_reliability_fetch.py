"""Nobody let in: the SatNOGS fetch against hostile servers on loopback (issue 13).

Each server here misbehaves in one way: its pages point the client at another host,
it redirects there, it echoes the request (token included) in an error page or a
non-JSON body, it asks to be retried after far longer than ``--timeout``, or it loses
its data and answers with an empty page. The token must reach only the configured
API host and never be printed; a good download must never be replaced by a worse one.
"""

import datetime as dt
import json
import re
import threading
import time
import zlib
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from aocs_lib.__main__ import main as cli
from aocs_lib.telemetry.fetch import FetchError, fetch_telemetry

UTC = dt.timezone.utc
TOKEN = "0123456789abcdef0123456789abcdef01234567"  # the shape of a SatNOGS DB API key
T0 = dt.datetime(2022, 1, 10, 18, 0, tzinfo=UTC)
RECORDS = [{"frame": "00", "timestamp": f"2022-01-10T18:13:{i:02d}Z"} for i in range(5)]


def main(argv):
    """``python -m aocs_lib fetch ARGV``."""
    return cli(["fetch", *argv])


def _server(behaviour):
    """A loopback server; ``behaviour(handler)`` answers each GET. Returns (url, seen, stop)."""
    seen = []

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def send(self, code, body, headers=(), raw=None):
            data = raw if raw is not None else json.dumps(body).encode()
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            for k, v in headers:
                self.send_header(k, v)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def do_GET(self):
            seen.append((self.path, self.headers.get("Authorization")))
            behaviour(self)

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()

    def stop():
        srv.shutdown()
        srv.server_close()

    return f"http://127.0.0.1:{srv.server_port}", seen, stop


@pytest.fixture()
def servers():
    stops = []

    def make(behaviour):
        url, seen, stop = _server(behaviour)
        stops.append(stop)
        return url, seen

    yield make
    for stop in stops:
        stop()


def _echo(h):
    """What a debugging server does: what it was sent, credentials first, in the body."""
    return f"you sent {h.headers.get('Authorization')} for {h.path}\n{h.headers}".encode()


def _fetch(base, **kw):
    return fetch_telemetry(
        T0, T0 + dt.timedelta(hours=1), token=TOKEN, base_url=base, min_interval_s=0.0, **kw
    )


def test_a_next_link_to_another_host_never_gets_the_token(servers):
    evil, evil_seen = servers(lambda h: h.send(200, {"next": None, "results": RECORDS}))
    api, api_seen = servers(
        lambda h: h.send(200, {"next": f"{evil}/api/telemetry/?cursor=1", "results": RECORDS})
    )
    with pytest.raises(FetchError, match="next page on another host .*not following it"):
        _fetch(api)
    assert api_seen[0][1] == f"Token {TOKEN}"
    assert all(auth is None for _, auth in evil_seen)


def test_a_redirect_to_another_host_never_gets_the_token(servers):
    evil, evil_seen = servers(lambda h: h.send(200, {"next": None, "results": RECORDS}))
    api, _ = servers(lambda h: h.send(302, {}, [("Location", f"{evil}/api/telemetry/")]))
    with pytest.raises(FetchError, match="redirects .* not followed"):
        _fetch(api)
    assert all(auth is None for _, auth in evil_seen)


@pytest.mark.parametrize(
    "answer",
    [
        lambda h: h.send(500, None, raw=_echo(h)),  # an error page quoting the request
        lambda h: h.send(200, None, raw=_echo(h)),  # a 200 that is not JSON
        lambda h: h.send(200, {"detail": str(h.headers)}),  # JSON without results
    ],
    ids=["error-page", "not-json", "no-results"],
)
def test_a_server_echoing_the_token_does_not_get_it_printed(
    servers, tmp_path, monkeypatch, capsys, answer
):
    api, _ = servers(answer)
    monkeypatch.setenv("SATNOGS_DB_TOKEN", TOKEN)
    rc = main(
        ["--out", str(tmp_path), "--base-url", api, "--start", "2022-01-10T18:00:00Z",
         "--end", "2022-01-10T19:00:00Z", "--min-interval-s", "0", "--no-tle"]
    )
    out = capsys.readouterr()
    assert rc == 2 and "fetch-bugsat1:" in out.err
    assert TOKEN not in out.err + out.out and TOKEN[:20] not in out.err + out.out


def test_retry_after_beyond_the_timeout_fails_within_the_timeout(servers):
    api, seen = servers(lambda h: h.send(429, {"detail": "slow down"}, [("Retry-After", "100")]))
    result = {}

    def call():
        try:
            _fetch(api, timeout=2.0)
        except FetchError as exc:
            result["error"] = str(exc)

    t0 = time.monotonic()
    th = threading.Thread(target=call, daemon=True)
    th.start()
    th.join(timeout=10.0)
    assert not th.is_alive(), "fetch waited past --timeout"
    assert time.monotonic() - t0 < 5.0
    assert "retry after 100 s, beyond --timeout 2 s" in result["error"]


def test_retry_after_within_the_timeout_is_honoured(servers):
    state = {"n": 0}

    def answer(h):
        state["n"] += 1
        if state["n"] == 1:
            return h.send(429, {}, [("Retry-After", "0.2")])
        return h.send(200, {"next": None, "results": RECORDS})

    api, seen = servers(answer)
    assert len(_fetch(api, timeout=5.0)) == 5 and len(seen) == 2


def test_an_empty_page_does_not_replace_a_good_download(servers, tmp_path, monkeypatch, capsys):
    full = {"n": 5}
    api, _ = servers(
        lambda h: h.send(200, {"next": None, "results": RECORDS[: full["n"]]})
    )
    monkeypatch.setenv("SATNOGS_DB_TOKEN", TOKEN)
    args = ["--out", str(tmp_path), "--base-url", api, "--start", "2022-01-10T18:00:00Z",
            "--end", "2022-01-10T19:00:00Z", "--min-interval-s", "0", "--no-tle"]
    assert main(args) == 0
    (f,) = tmp_path.glob("frames_*.json")
    good = f.read_bytes()
    full["n"] = 0  # the server lost its data
    assert main(args) == 1
    assert f.read_bytes() == good
    assert "returned 0 records, the earlier download holds 5; kept it" in capsys.readouterr().err
    assert main([*args, "--replace"]) == 0
    assert json.loads(f.read_text())["results"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [f.name]  # no temporary files left


def test_the_token_is_not_sent_over_plain_http_to_another_machine(monkeypatch, capsys, tmp_path):
    with pytest.raises(FetchError, match="only over https"):
        _fetch("http://db.satnogs.example")
    monkeypatch.setenv("SATNOGS_DB_TOKEN", TOKEN)
    assert main(["--out", str(tmp_path), "--base-url", "http://db.satnogs.example"]) == 2
    assert "only over https" in capsys.readouterr().err


def test_a_page_linking_to_itself_stops(servers):
    def answer(h):
        h.send(200, {"next": f"http://127.0.0.1:{h.server.server_port}/api/telemetry/?c=1",
                     "results": RECORDS})

    api, seen = servers(answer)
    with pytest.raises(FetchError, match="links back to an earlier page"):
        _fetch(api)
    assert len(seen) == 2


# --------------------------------------------------------------------------- round 3
# (issue 20) a server that never finishes its answer, or answers with far too much


def _drip_body(h):
    """A 200 whose body comes one byte every 0.4 s: each read returns within any
    per-read timeout, so only a deadline on the whole request ends it."""
    h.send_response(200)
    h.send_header("Content-Type", "application/json")
    h.send_header("Content-Length", "200")
    h.end_headers()
    _drip(h, b" " * 200)


def _drip_headers(h):
    """The status line, then one header line every 0.4 s (http.client reads 100)."""
    _drip(h, b"HTTP/1.1 200 OK\r\n", each=len(b"HTTP/1.1 200 OK\r\n"))
    _drip(h, b"X-Slow: 1\r\n" * 100, each=len(b"X-Slow: 1\r\n"))


def _drip(h, data, each=1):
    try:
        for i in range(0, len(data), each):
            h.wfile.write(data[i : i + each])
            h.wfile.flush()
            time.sleep(0.4)
    except OSError:  # the client hung up: what it should do
        pass


def _in_thread(call, limit_s):
    result = {}

    def target():
        try:
            call()
        except FetchError as exc:
            result["error"] = str(exc)

    th = threading.Thread(target=target, daemon=True)
    t0 = time.monotonic()
    th.start()
    th.join(timeout=limit_s)
    return th.is_alive(), time.monotonic() - t0, result


@pytest.mark.parametrize("answer", [_drip_body, _drip_headers], ids=["body", "headers"])
def test_an_answer_that_never_ends_is_cut_at_the_timeout(servers, answer):
    api, _ = servers(answer)
    alive, wall, result = _in_thread(lambda: _fetch(api, timeout=2.0), 12.0)
    assert not alive, "the fetch was still reading 12 s into a --timeout 2 s"
    assert wall < 6.0
    assert re.search(r"127\.0\.0\.1.*no complete answer within --timeout 2 s", result["error"])


def _gzip_bomb(inflated_mib):
    co = zlib.compressobj(9, zlib.DEFLATED, 31)  # wbits 31: the gzip format
    parts = [co.compress(b'{"next": null, "results": [')]
    block = b" " * (1 << 20)
    parts += [co.compress(block) for _ in range(inflated_mib)]
    parts += [co.compress(b"]}"), co.flush()]
    return b"".join(parts)


def test_a_small_answer_that_inflates_past_the_limit_is_refused(servers):
    from aocs_lib.limits import LIMITS

    bomb = _gzip_bomb(4 * LIMITS.download_bytes >> 20)
    assert len(bomb) < LIMITS.download_bytes // 16
    api, _ = servers(
        lambda h: h.send(200, None, [("Content-Encoding", "gzip")], raw=bomb)
    )
    with pytest.raises(FetchError, match=r"127\.0\.0\.1.*inflates past .* MiB, the limit"):
        _fetch(api)


def test_an_answer_announcing_more_than_the_limit_is_refused_before_reading(servers):
    def answer(h):
        h.send_response(200)
        h.send_header("Content-Length", str(10 << 30))
        h.end_headers()
        _drip(h, b"{" * 50)

    api, _ = servers(answer)
    alive, wall, result = _in_thread(lambda: _fetch(api, timeout=20.0), 10.0)
    assert not alive and wall < 5.0
    assert re.search(r"announces 10240 MiB, more than .* MiB, the limit", result["error"])


def test_a_plain_answer_longer_than_the_limit_is_cut(servers, monkeypatch):
    from aocs_lib import limits

    monkeypatch.setattr(limits, "LIMITS", limits.LIMITS.__class__(download_bytes=1 << 20))
    def answer(h):  # no Content-Length: the answer ends when the server closes
        h.send_response(200)
        h.end_headers()
        h.wfile.write(b" " * (3 << 20))

    api, _ = servers(answer)
    with pytest.raises(FetchError, match=r"answer is more than 1 MiB, the limit of one answer"):
        _fetch(api)
