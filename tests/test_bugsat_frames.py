"""Frame reader: both SatNOGS export shapes, duplicates, messages, broken frames, fuzz.

Authority: the community decoder ``satnogsdecoders.decoder.Bugsat1`` and the
scalings in its bugsat1.ksy; frames are built by our generator in the
decoder's layout and must decode to the integers put in.
"""

import collections
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aocs_lib.io import data_path
from aocs_lib.telemetry.decoders import DECODERS, Decoder, Field, decoder
from aocs_lib.telemetry.frames import (
    decode_frame,
    decode_receptions,
    read_frames,
    read_receptions,
)
from aocs_lib.telemetry.synthetic import ax25_ui_frame, beacon_info, message_frame


def _beacon(rtc, sun=(8192, -11585, 8192), wheel=(0, 0, 0, 0)):
    info = beacon_info(
        uptime_s=1000 + rtc % 1000,
        rtc_s=rtc,
        sun_raw=sun,
        mag_raw=(-400, 600, 100),
        gyro_raw=(-8, 158, 4),
        fine_gyro_raw=(-200000, 3225000, 100000),
        temperature_raw=-36,
        wheel_raw=wheel,
    )
    return ax25_ui_frame(info)


def _rec(frame, ts, obs="SYN0-JO90xi", oid=1, upper=False):
    h = frame.hex()
    return {
        "frame": h.upper() if upper else h,
        "timestamp": ts,
        "observer": obs,
        "observation_id": oid,
        "app_source": "network",
    }


def test_generator_frame_decodes_to_the_integers_put_in_and_scales_per_ksy():
    kind, f = decode_frame(_beacon(1641838380))
    assert kind == "telemetry"
    assert f["rtc_s"] == 1641838380
    assert (f["sun_vector_x"], f["sun_vector_y"], f["sun_vector_z"]) == (8192, -11585, 8192)
    assert (f["gyro_x_dps"], f["gyro_y_dps"], f["gyro_z_dps"]) == (-8, 158, 4)
    assert f["fine_gyro_y_dps"] == 3225000
    assert f["src_callsign"].strip() == "LU7AA"
    ds = read_frames([_rec(_beacon(1641838380), "2022-01-10T18:13:02Z")])
    np.testing.assert_allclose(ds.sun_body.values[0], np.array([8192, -11585, 8192]) / 16384)
    np.testing.assert_allclose(ds.gyro.values[0], np.array([-8, 158, 4]) * 0.0125)
    np.testing.assert_allclose(ds.fine_gyro.values[0, 1], 3225000 * 256 / 6300 / 65536)
    np.testing.assert_allclose(ds.mag_body.values[0], np.array([-400, 600, 100]) * 0.5)
    np.testing.assert_allclose(ds.temperature_imu.values[0], -36 * 0.14 + 25)
    assert DECODERS["bugsat1"].scalings["sun_body"] == (1 / 16384, 0.0)
    assert ds.attrs["decoder"] == "satnogsdecoders.decoder.Bugsat1"
    assert ds.attrs["norad"] == 40014 == DECODERS["bugsat1"].norad
    for name in ("sun_body", "gyro", "mag_body", "rtc_s"):
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]


def _mixed_records():
    a, b = _beacon(1641838380), _beacon(1641838395)
    flipped = bytearray(b)
    flipped[-12] ^= 0x10  # same beacon, a station flipped a wheel byte
    return [
        _rec(b, "2022-01-10T18:13:17.250Z", oid=2),
        _rec(a, "2022-01-10T18:13:03Z", obs="SYN1-FN31pr", oid=3, upper=True),
        _rec(a, "2022-01-10T18:13:02.5Z", oid=2),
        _rec(bytes(flipped), "2022-01-10T18:13:18Z", obs="SYN2-GF05sf", oid=4),
        _rec(message_frame("hello from orbit"), "2022-01-10T18:14:00Z"),
        _rec(a[:40], "2022-01-10T18:15:00Z"),  # truncated
        {"frame": "zz-not-hex", "timestamp": "2022-01-10T18:15:00Z"},
        {"frame": a.hex(), "timestamp": "yesterday"},
    ]


def test_counts_per_outcome_duplicates_messages_broken():
    ds = read_frames(_mixed_records())
    counts = json.loads(ds.attrs["frame_counts"])
    assert counts["decoded"] == 2
    assert counts["duplicate"] == 2  # one identical bytes, one same rtc/uptime
    assert counts["message"] == 1
    assert counts["broken"] == 3
    assert counts["broken_reasons"] == {"truncated": 1, "bad_hex": 1, "bad_timestamp": 1}
    assert counts["receptions"] == 8
    # earliest reception kept, sorted by on-board time, reception time beside it
    assert list(ds.rtc_s.values) == [1641838380, 1641838395]
    assert str(ds.reception_time.values[0]) == "2022-01-10T18:13:02.500000000"
    assert list(ds.n_receptions.values) == [2, 2]


def test_bare_list_paginated_page_list_of_pages_and_csv_agree(tmp_path):
    recs = _mixed_records()[:5]
    page = {"next": None, "previous": None, "results": recs}
    pages = [
        {"next": "x", "previous": None, "results": recs[:2]},
        {"next": None, "previous": "y", "results": recs[2:]},
    ]
    (tmp_path / "page.json").write_text(json.dumps(page))
    csv_lines = [
        "|".join(
            [
                r["timestamp"][:19].replace("T", " "),
                r["frame"],
                str(r["observation_id"]),
                r["observer"],
            ]
        )
        for r in sorted(recs, key=lambda r: r["timestamp"], reverse=True)
    ]
    (tmp_path / "export.csv").write_text("\n".join(csv_lines) + "\n")
    (tmp_path / "short.csv").write_text("\n".join(x.rsplit("|", 2)[0] for x in csv_lines) + "\n")
    results = [
        read_frames(recs),
        read_frames(page),
        read_frames(pages),
        read_frames(str(tmp_path / "page.json")),
        read_frames(str(tmp_path / "export.csv")),
        read_frames(str(tmp_path / "short.csv")),
    ]
    for ds in results:
        assert list(ds.rtc_s.values) == [1641838380, 1641838395]
        assert ds.attrs["n_message"] == 1
    assert results[4].observer.values[0] == "SYN0-JO90xi"
    assert results[5].observation_id.values[0] == -1


def test_shipped_synthetic_set_both_formats_agree_and_say_synthetic():
    js = read_frames(str(data_path("bugsat1", "bugsat1_synthetic_frames.json")))
    cs = read_frames(str(data_path("bugsat1", "bugsat1_synthetic_frames.csv")))
    assert js.attrs["data_source"] == cs.attrs["data_source"] == "synthetic"
    assert js.attrs["frame_counts"] == cs.attrs["frame_counts"]
    np.testing.assert_array_equal(js.rtc_s.values, cs.rtc_s.values)
    assert int(js.sun_valid.sum()) == 113 + 119 + 89 + 137 + 117  # P2 table 1
    assert js.attrs["n_message"] == 10 and js.attrs["n_broken"] == 20
    assert js.attrs["n_duplicate"] > 100


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=0, max_size=200))
def test_fuzz_random_bytes_never_raise(data):
    kind, _ = decode_frame(data)
    assert kind in ("telemetry", "message") or kind.startswith("broken:")


def test_fuzz_truncations_and_bit_flips_never_raise():
    good = _beacon(1641838380)
    rng = np.random.default_rng(0)
    recs = [_rec(good[:n], "2022-01-10T18:13:02Z") for n in range(len(good))]
    for _ in range(300):
        b = bytearray(good)
        for i in rng.integers(0, len(b), rng.integers(1, 5)):
            b[i] = rng.integers(0, 256)
        recs.append(_rec(bytes(b), "2022-01-10T18:13:02Z"))
    rows, report = decode_receptions(read_receptions(recs))
    c = report.as_dict()
    assert c["decoded"] + c["duplicate"] + c["message"] + c["broken"] == len(recs)
    assert c["broken_reasons"]["truncated"] >= len(good) - 5
    # a flip in uptime_s that still decodes is a second beacon of one on-board time:
    # read_frames refuses the contradiction (issue 20) rather than fit both
    times = [r["rtc_s"] for r in rows]
    if len(set(times)) < len(times):
        with pytest.raises(ValueError, match="repeated on-board time rtc_s"):
            read_frames(recs)
    else:
        read_frames(recs)


def test_unreadable_export_rows_are_counted():
    counter = collections.Counter()
    recs = read_receptions(
        "2022-01-10 18:13:00|00ff\nnot a row\n\n2022-01-10 18:13:00|0g\n", counter
    )
    assert len(recs) == 1 and counter == {"bad_record": 1, "bad_hex": 1}
    rows, report = decode_receptions(recs, counter)
    assert report.broken == 3 and rows == []


def test_json_object_without_results_is_a_clear_error():
    with pytest.raises(ValueError, match="results"):
        read_frames({"count": 3})


def test_unknown_satellite_is_an_error_listing_the_registered_ones():
    with pytest.raises(ValueError, match=r"'bugsat2'.*\['bugsat1'\]"):
        read_frames(_mixed_records(), satellite="bugsat2")
    with pytest.raises(ValueError, match="expected one of"):
        decoder("BugSat-1")


def test_no_satellite_named_is_the_registrys_only_one_and_an_error_with_several(monkeypatch):
    from aocs_lib.telemetry import decoders

    (only,) = DECODERS.values()
    assert decoder() is decoder(None) is only  # the library names no satellite itself
    monkeypatch.setattr(decoders, "DECODERS", {"a": only, "b": only})
    with pytest.raises(ValueError, match=r"2 satellites .* name one of \['a', 'b'\]"):
        decoders.decoder()


def test_a_decoder_without_a_sun_vector_is_refused_when_declared():
    clock = Field("rtc_s", ("rtc_s",), "s", "clock", integer=True)
    with pytest.raises(ValueError, match="no field 'sun_body'"):
        Decoder("X", 1, "Bugsat1", fields=(clock,))


def test_a_decoder_entry_with_other_scalings_reads_the_same_frames_differently():
    # the registry is data: a variant entry rescales without new code
    bug = DECODERS["bugsat1"]
    fields = tuple(
        Field(f.name, f.raw, f.units, f.long_name, 2 * f.scale, f.offset, f.integer)
        if f.name == "gyro"
        else f
        for f in bug.fields
    )
    variant = Decoder(
        bug.satellite, bug.norad, bug.satnogs_class, fields, bug.time_field, bug.beacon_key
    )
    a = read_frames(_mixed_records())
    b = read_frames(_mixed_records(), satellite=variant)
    np.testing.assert_array_equal(b.gyro.values, 2 * a.gyro.values)
    np.testing.assert_array_equal(b.sun_body.values, a.sun_body.values)
