"""TLE validation and selection.

Authority: the TLE format (CelesTrak "NORAD Two-Line Element Set Format"):
69 columns, line numbers in column 1, mod-10 checksum in column 69; a
published ISS set as a known-good example.
"""

import datetime as dt

import pytest

from aocs_lib.io import data_path
from aocs_lib.telemetry.tle import (
    TLEError,
    format_tle,
    read_tles,
    select_tle,
    tle_checksum,
    validate_tle_lines,
)

ISS1 = "1 25544U 98067A   08264.51782528 -.00002182  00000-0 -11606-4 0  2927"
ISS2 = "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391563537"
UTC = dt.timezone.utc


def test_published_iss_set_validates_and_checksums_match():
    validate_tle_lines(ISS1, ISS2)
    assert tle_checksum(ISS1) == 7 and tle_checksum(ISS2) == 7


@pytest.mark.parametrize(
    "l1, l2, match",
    [
        (ISS1[:-1] + "8", ISS2, "checksum is 8, computed 7"),
        (ISS1[:-1], ISS2, "68 characters; expected 69"),
        (ISS1 + "0", ISS2, "70 characters"),
        ("3" + ISS1[1:], ISS2, "must start with '1 '"),
        (ISS1, "1" + ISS2[1:], "line 2 .*must start with '2 '"),
        (ISS1, ISS2.replace("25544", "25545", 1)[:-1] + "8", "catalogue numbers differ"),
    ],
)
def test_bad_lines_raise_with_the_reason(l1, l2, match):
    with pytest.raises(TLEError, match=match):
        validate_tle_lines(l1, l2)


def test_history_file_with_2_and_3_line_sets_is_read_and_sorted(tmp_path):
    a = format_tle("2022-01-10T06:00:00Z", 97.9, 80, 0.002, 90, 10, 15.06)
    b = format_tle("2022-01-09T06:00:00Z", 97.9, 79, 0.002, 90, 10, 15.06)
    c = format_tle("2022-01-11T06:00:00Z", 97.9, 81, 0.002, 90, 10, 15.06)
    text = f"0 BUGSAT-1\n{a[0]}\n{a[1]}\n{b[0]}\n{b[1]}\n\nTITA\n{c[0]}\n{c[1]}\n"
    (tmp_path / "hist.txt").write_text(text)
    tles = read_tles(tmp_path / "hist.txt")
    assert [t.epoch.day for t in tles] == [9, 10, 11]
    assert {t.name for t in tles} == {"", "BUGSAT-1", "TITA"}
    assert tles[0].satnum == 40014


def test_bad_line_in_a_history_names_the_source_line(tmp_path):
    a = format_tle("2022-01-10T06:00:00Z", 97.9, 80, 0.002, 90, 10, 15.06)
    bad = a[1][:-1] + str((int(a[1][-1]) + 1) % 10)
    with pytest.raises(TLEError, match="source lines 2-3"):
        read_tles(f"NAME\n{a[0]}\n{bad}\n")
    with pytest.raises(TLEError, match="not preceded by a line 1"):
        read_tles(a[1])


def test_selection_latest_at_or_before_and_nearest():
    tles = read_tles(
        "\n".join(
            format_tle(f"2022-01-{d:02d}T00:00:00Z", 97.9, 80, 0.002, 90, 10, 15.06)[i]
            for d in (8, 10, 12)
            for i in (0, 1)
        )
    )
    when = dt.datetime(2022, 1, 11, 23, tzinfo=UTC)
    assert select_tle(tles, when).epoch.day == 10
    assert select_tle(tles, when, mode="nearest").epoch.day == 12
    assert select_tle(tles, "2022-01-10T00:00:00Z").epoch.day == 10  # "at" counts
    with pytest.raises(TLEError, match="no TLE at or before"):
        select_tle(tles, "2022-01-01T00:00:00Z")
    with pytest.raises(ValueError, match="no time zone"):
        select_tle(tles, dt.datetime(2022, 1, 11))


def test_shipped_synthetic_tle_file_validates():
    tles = read_tles(str(data_path("bugsat1", "bugsat1_synthetic_tle.txt")))
    assert len(tles) == 10 and all("SYNTHETIC" in t.name for t in tles)
