"""fetch against a local HTTP server on loopback (both pagination shapes, 429, auth)."""

import datetime as dt
import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

import pytest

from aocs_lib.__main__ import main as cli
from aocs_lib.telemetry.fetch import FetchError, fetch_telemetry
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.synthetic import ax25_ui_frame, beacon_info

UTC = dt.timezone.utc
ISS1 = "1 25544U 98067A   08264.51782528 -.00002182  00000-0 -11606-4 0  2927"
ISS2 = "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391563537"


def main(argv):
    """``python -m aocs_lib fetch ARGV``."""
    return cli(["fetch", *argv])


def _frame(rtc):
    info = beacon_info(
        uptime_s=rtc - 1641000000,
        rtc_s=rtc,
        sun_raw=(0, 16384, 0),
        mag_raw=(0, 0, 0),
        gyro_raw=(0, 160, 0),
        fine_gyro_raw=(0, 0, 0),
    )
    return ax25_ui_frame(info).hex()


RECORDS = [
    {
        "frame": _frame(1641838380 + 15 * i),
        "timestamp": f"2022-01-10T18:13:{i:02d}Z",
        "observer": "SYN",
        "observation_id": i,
    }
    for i in range(5)
]


class Handler(BaseHTTPRequestHandler):
    shape = "cursor"
    seen = []
    throttle_once = True

    def log_message(self, *args):
        pass

    def _send(self, code, body, headers=()):
        raw = json.dumps(body).encode()
        self.send_response(code)
        self.send_header("Content-Type", "application/json")
        for k, v in headers:
            self.send_header(k, v)
        self.send_header("Content-Length", str(len(raw)))
        self.end_headers()
        self.wfile.write(raw)

    def do_GET(self):
        u = urlparse(self.path)
        q = parse_qs(u.query)
        type(self).seen.append((u.path, q, self.headers.get("Authorization")))
        if self.headers.get("Authorization") != "Token sekret":
            return self._send(401, {"detail": "Authentication credentials were not provided."})
        if type(self).throttle_once:
            type(self).throttle_once = False
            return self._send(429, {"detail": "throttled"}, [("Retry-After", "0")])
        if u.path == "/api/tle/":
            return self._send(
                200,
                [
                    {
                        "tle0": "0 BUGSAT 1 (TITA)",
                        "tle1": ISS1,
                        "tle2": ISS2,
                    }
                ],
            )
        assert q["satellite"] == ["40014"] and "start" in q and "end" in q
        cursor = int(q.get("cursor", ["0"])[0])
        base = f"http://127.0.0.1:{self.server.server_port}/api/telemetry/?satellite=40014&start={q['start'][0]}&end={q['end'][0]}"
        page = RECORDS[2 * cursor : 2 * cursor + 2]
        more = 2 * cursor + 2 < len(RECORDS)
        if type(self).shape == "cursor":
            return self._send(
                200,
                {
                    "next": f"{base}&cursor={cursor + 1}" if more else None,
                    "previous": None,
                    "results": page,
                },
            )
        if type(self).shape == "link":
            hdr = [("Link", f'<{base}&cursor={cursor + 1}>; rel="next"')] if more else []
            return self._send(200, page, hdr)
        return self._send(200, RECORDS)  # older server: one bare list


@pytest.fixture()
def server():
    Handler.seen, Handler.throttle_once = [], True
    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_port}"
    srv.shutdown()
    srv.server_close()


@pytest.mark.parametrize("shape", ["cursor", "link", "bare"])
def test_all_pages_are_followed_with_token_and_retry(server, shape):
    Handler.shape = shape
    t0 = dt.datetime(2022, 1, 10, 18, 0, tzinfo=UTC)
    recs = fetch_telemetry(
        t0, t0 + dt.timedelta(hours=2), token="sekret", base_url=server, min_interval_s=0.0
    )
    assert [r["observation_id"] for r in recs] == list(range(5))
    assert all(a == "Token sekret" for _, _, a in Handler.seen)
    assert Handler.seen[0][1]["start"] == ["2022-01-10T18:00:00Z"]


def test_main_writes_page_files_that_read_frames_reads(server, tmp_path, monkeypatch):
    Handler.shape = "cursor"
    monkeypatch.setenv("SATNOGS_DB_TOKEN", "sekret")
    rc = main(
        [
            "--out",
            str(tmp_path),
            "--base-url",
            server,
            "--start",
            "2022-01-10T18:00:00Z",
            "--end",
            "2022-01-10T20:00:00Z",
            "--min-interval-s",
            "0",
        ]
    )
    assert rc == 0
    files = sorted(tmp_path.glob("frames_*.json"))
    assert len(files) == 1 and (tmp_path / "tle_40014_current.txt").exists()
    ds = read_frames(str(files[0]), data_source="real")
    assert ds.sizes["time"] == 5 and ds.attrs["data_source"] == "real"


def test_bad_token_and_missing_token_are_clear(server, monkeypatch, capsys):
    Handler.throttle_once = False
    with pytest.raises(FetchError, match="needs a valid token"):
        fetch_telemetry(
            dt.datetime(2022, 1, 10, tzinfo=UTC),
            dt.datetime(2022, 1, 11, tzinfo=UTC),
            token="wrong",
            base_url=server,
        )
    monkeypatch.delenv("SATNOGS_DB_TOKEN", raising=False)
    assert main(["--base-url", server]) == 2
    assert "SATNOGS_DB_TOKEN is not set" in capsys.readouterr().err


def test_unreachable_host_fails_with_a_clear_message(monkeypatch, capsys, tmp_path):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(FetchError, match="cannot reach .*needs network"):
        fetch_telemetry(
            dt.datetime(2022, 1, 10, tzinfo=UTC),
            dt.datetime(2022, 1, 11, tzinfo=UTC),
            token="t",
            base_url=f"http://127.0.0.1:{port}",
            timeout=2,
        )
    monkeypatch.setenv("SATNOGS_DB_TOKEN", "t")
    assert (
        main(["--out", str(tmp_path), "--base-url", f"http://127.0.0.1:{port}", "--timeout", "2"])
        == 2
    )
    assert "cannot reach" in capsys.readouterr().err


def test_the_satellite_is_one_of_the_registered_decoders(capsys):
    with pytest.raises(SystemExit):
        main(["--satellite", "bugsat2"])
    assert "invalid choice: 'bugsat2'" in capsys.readouterr().err
