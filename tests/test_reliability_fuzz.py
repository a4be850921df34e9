"""Fuzzing the readers (issue 13, hypothesis): the scenario loader, the frame reader and
the TLE reader never end in a deep traceback. Whatever the file holds, each either
returns or raises ``ValueError`` (``TLEError`` is one) or ``FileNotFoundError`` whose
message names the file; for a scenario value put under a known key, the key too."""

import datetime as dt
import json
import math
import os
import re
import warnings

import pytest
from conftest import SHORT_P1_TEXT
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from aocs_lib.io import data_path
from aocs_lib.sim.scenario import Scenario, load_scenario
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.tle import read_tles, tle_checksum

FUZZ = settings(
    # AOCS_FUZZ_EXAMPLES=5000 for a longer hunt
    max_examples=int(os.environ.get("AOCS_FUZZ_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
ALLOWED = (ValueError, FileNotFoundError)


def _expect(call, path):
    """Run ``call``; a failure must be an allowed type naming ``path``."""
    try:
        return call()
    except ALLOWED as exc:
        assert str(path) in str(exc) or path.name in str(exc), f"{type(exc).__name__}: {exc}"
        return exc


# ------------------------------------------------------------------------- TOML
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (no lone surrogates, see text below)
    if isinstance(v, dt.datetime):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
scalars = st.one_of(
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    text,
    st.datetimes(timezones=st.just(dt.timezone.utc)),
    st.sampled_from(["design", "zero", "given", "igrf", "exponential", "clip", "true", ""]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=10),
        st.dictionaries(st.from_regex(r"[a-z_]{1,8}", fullmatch=True), inner, max_size=3),
    ),
    max_leaves=12,
)
FIELDS = sorted(f for f in Scenario.__dataclass_fields__ if f != "source")

VALID = SHORT_P1_TEXT  # conftest: the shipped P1 file, zero reference, 0.05 orbit


def _with(key, value) -> str:
    """VALID with ``key`` set to ``value`` (replaced where the file has it, else added)."""
    line = f"{key} = {_toml_value(value)}"
    pattern = rf"^{key} = .*$"
    if re.search(pattern, VALID, re.M):
        return re.sub(pattern, lambda _: line, VALID, count=1, flags=re.M)
    return line + "\n" + VALID  # top level, before the first section


@FUZZ
@given(key=st.sampled_from(FIELDS + ["uncertainty", "variants", "stepsize"]), value=values)
@example(key="mu_m3_s2", value=1)  # found by CI: an orbital period of 1.1e11 s, too many steps
def test_fuzz_scenario_values_fail_only_with_the_file_and_the_key(tmp_path, key, value):
    p = tmp_path / "fuzz.toml"
    p.write_text(_with(key, value), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = _expect(lambda: load_scenario(p), p)
    if isinstance(out, Exception) and key in FIELDS and "not valid TOML" not in str(out):
        assert key in str(out) or "missing key" in str(out), str(out)


@FUZZ
@given(body=st.one_of(st.binary(max_size=300), text.map(str.encode)))
def test_fuzz_scenario_files_of_anything(tmp_path, body):
    p = tmp_path / "junk.toml"
    p.write_bytes(body)
    _expect(lambda: load_scenario(p), p)


@FUZZ
@given(cut=st.integers(0, len(VALID)), junk=st.text(max_size=5))
def test_fuzz_truncated_scenario_files(tmp_path, cut, junk):
    p = tmp_path / "cut.toml"
    p.write_text(VALID[:cut] + junk, encoding="utf-8")
    _expect(lambda: load_scenario(p), p)


# ------------------------------------------------------------------------- frames
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), text),
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(
            st.sampled_from(["frame", "timestamp", "results", "observer", "next", "x"]),
            inner,
            max_size=4,
        ),
    ),
    max_leaves=15,
)
GOOD_FRAMES = data_path("bugsat1", "bugsat1_synthetic_frames.json").read_text()


@FUZZ
@given(
    body=st.one_of(
        st.binary(max_size=400),
        json_values.map(lambda v: json.dumps(v).encode()),
        st.integers(0, len(GOOD_FRAMES)).map(lambda n: GOOD_FRAMES[:n].encode()),
        text.map(lambda t: f"2022-01-10 18:13:00|{t}\n".encode()),
    ),
    suffix=st.sampled_from([".json", ".csv", ".txt"]),
)
def test_fuzz_frame_files_fail_only_naming_the_file(tmp_path, body, suffix):
    p = tmp_path / f"frames{suffix}"
    p.write_bytes(body)
    _expect(lambda: read_frames(str(p)), p)


# ------------------------------------------------------------------------- TLE
L1 = "1 40014U 14033E   22010.35902778  .00000000  00000-0  24000-4 0  9008"
L2 = "2 40014  97.9000  88.8952 0021000 163.6280  45.7698 15.06000000400000"


@st.composite
def mutated_tle(draw):
    lines = [L1, L2]
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, 1))
        col = draw(st.integers(0, 67))
        ch = draw(st.sampled_from(list("0123456789 .-+AZaz\u00e9\t")))
        line = lines[k]
        lines[k] = line[:col] + ch + line[col + 1 :]
    if draw(st.booleans()):  # a checksum that agrees: only the field checks can object
        lines = [ln[:68] + str(tle_checksum(ln)) for ln in lines]
    return "\n".join(lines) + "\n"


@FUZZ
@given(body=st.one_of(mutated_tle(), text, st.binary(max_size=200).map(repr)))
def test_fuzz_tle_files_fail_only_naming_the_file(tmp_path, body):
    p = tmp_path / "tle.txt"
    p.write_text(body, encoding="utf-8")
    out = _expect(lambda: read_tles(p), p)
    if isinstance(out, list):
        for t in out:  # what passes is an element set SGP4 can fly
            assert 1 <= t.epoch.timetuple().tm_yday <= 366


@pytest.mark.parametrize("missing", ["nope.toml", "nope.json", "nope.txt"])
def test_missing_files_are_file_not_found_naming_them(tmp_path, missing):
    p = tmp_path / missing
    for call in (load_scenario, read_frames, read_tles):
        with pytest.raises(FileNotFoundError, match=re.escape(missing)):
            call(str(p))
