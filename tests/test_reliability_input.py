"""No silent or deep errors on bad input (issue 13): every probe of the issue is refused
where it enters, with a ``ValueError`` / ``FileNotFoundError`` that names the file and
the key, column, field or interval; valid input keeps every number it had."""

import importlib
import json
import re
import shutil
import warnings

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from conftest import SHORT_P1_TEXT

from aocs_lib.io import data_path
from aocs_lib.sim.scenario import load_scenario, scenario_path
from aocs_lib.sim.simulate import UnphysicalInertiaWarning, simulate
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.intervals import parse_intervals
from aocs_lib.telemetry.tle import TLEAgeWarning, TLEError, read_tles, select_tle, tle_checksum

R = importlib.import_module("aocs_lib.telemetry.reconstruct")  # the module, not the function

# ------------------------------------------------------------------------- scenario
BASE = SHORT_P1_TEXT  # conftest: the shipped P1 file, zero reference, 0.05 orbit


def _toml(tmp_path, subs, name="mine.toml"):
    text = BASE
    for pattern, repl in subs:
        assert re.search(pattern, text, re.M), pattern
        text = re.sub(pattern, repl, text, count=1, flags=re.M)
    p = tmp_path / name
    p.write_text(text)
    return p


SCENARIO_PROBES = {
    "j2 a string": ([("^j2 = true", 'j2 = "false"')], r"j2 = 'false' is a string.*j2 = false"),
    "aerodynamic a string": (
        [("^aerodynamic = true", 'aerodynamic = "false"')],
        "aerodynamic = 'false' is a string; expected true or false",
    ),
    "seed negative": ([("^seed = 20250406", "seed = -1")], r"seed = -1; expected .*0 <= seed"),
    "seed a float": ([("^seed = 20250406", "seed = 1.5")], "seed = 1.5 is float; expected an int"),
    "inclination nan": (
        [("^inclination_deg = 97.7125", "inclination_deg = nan")],
        "inclination_deg = nan; expected a finite number",
    ),
    "raan inf": ([("^raan_deg = 141.5575", "raan_deg = inf")], "raan_deg = inf; expected a finite"),
    "epoch a TOML datetime": (
        [('^epoch = "2024-01-01T00:00:00Z"', "epoch = 2024-01-01T00:00:00Z")],
        r"epoch = .* is a TOML date/time; expected a string \(write epoch = \"2024-01-01",
    ),
    "epoch without zone": (
        [('^epoch = "2024-01-01T00:00:00Z"', 'epoch = "2024-01-01T00:00:00"')],
        "epoch = '2024-01-01T00:00:00' has no time zone",
    ),
    "inertia breaks the triangle inequality": (
        [(r"^inertia_kg_m2 = \[0.14, 0.125, 0.09\]", "inertia_kg_m2 = [0.3, 0.1, 0.1]")],
        "inertia_kg_m2 .* break the triangle inequality J1 \\+ J2 >= J3",
    ),
    "inertia a string": (
        [(r"^inertia_kg_m2 = \[0.14, 0.125, 0.09\]", 'inertia_kg_m2 = ["0.14", 0.125, 0.09]')],
        "inertia_kg_m2: '0.14' is a string; expected numbers",
    ),
    "altitude below the density model": (
        [("^altitude_km = 545.7635", "altitude_km = 50")],
        "altitude_km = 50; expected 120 to 2000 km",
    ),
    "a step that leaves 3 steps": (
        [
            ("^step_s = 10.0", "step_s = 100.0"),
            ("^disturbance_hold_s = 10.0", "disturbance_hold_s = 100.0"),
        ],
        r"step_s = 100 s leaves 3 RK4 step\(s\) in the run of 286.7 s",
    ),
    "a step that does not divide the run": (
        [
            ("^step_s = 10.0", "step_s = 20.0"),
            ("^disturbance_hold_s = 10.0", "disturbance_hold_s = 20.0"),
        ],
        r"step_s = 20 s does not divide the run of 286.7 s .*14 steps make 280.0 s, -2.3 %",
    ),
    "centre of mass outside the box": (
        [(r"^com_offset_m = \[0.0, 0.01, 0.0\]", "com_offset_m = [0.0, 0.5, 0.0]")],
        "com_offset_m .* puts the centre of mass outside the box",
    ),
    "a name that is a path": (
        [('^name = "drobysheva2025"', 'name = "../../elsewhere"')],
        "name = '../../elsewhere'; a name becomes a folder",
    ),
    "a dJ bound below -1": (
        [
            (
                '^design_gains = "tuned".*$',
                'design_gains = "tuned"\n[uncertainty]\ndJ11 = [-1.5, 0.1]',
            )
        ],
        r"uncertainty.dJ11 = \[-1.5, 0.1\]; a moment's relative error must be > -1",
    ),
    "a syntax error": ([("^name = .*$", "name = ")], "not valid TOML"),
}


@pytest.mark.parametrize("probe", SCENARIO_PROBES, ids=str)
def test_a_bad_scenario_file_is_refused_naming_the_file_and_the_key(tmp_path, probe):
    subs, match = SCENARIO_PROBES[probe]
    p = _toml(tmp_path, subs)
    with pytest.raises(ValueError, match=match) as err:
        load_scenario(p)
    assert str(p) in str(err.value)


def test_a_bad_value_in_a_variant_names_the_variant(tmp_path):
    p = _toml(
        tmp_path,
        [('^design_gains = "tuned".*$', 'design_gains = "tuned"\n[variants.hot]\nj2 = "no"')],
    )
    load_scenario(p)  # the base is fine
    with pytest.raises(ValueError, match=r"mine.toml \[variants.hot\]: j2 = 'no' is a string"):
        load_scenario(p, variant="hot")


def test_a_binary_file_is_not_toml_and_says_so(tmp_path):
    p = tmp_path / "x.toml"
    p.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ValueError, match=rf"{re.escape(str(p))}: not UTF-8 text"):
        load_scenario(p)


def test_a_moment_box_no_real_body_fits_is_refused_with_the_widest_allowed(tmp_path):
    # cubesat3u's principal moments (0.028, 0.048, 0.070): (J1 + J2 - J3) / sum = 0.0411
    text = scenario_path("cubesat3u").read_text().replace("[-0.03, 0.03]", "[-0.10, 0.10]")
    p = tmp_path / "flat.toml"
    p.write_text(text)
    with pytest.raises(
        ValueError,
        match=r"flat.toml: uncertainty.dJ11/dJ22/dJ33 .* 2 of 8 corners"
        r".* at most \+-0.0411",
    ):
        load_scenario(p, design=False)
    p.write_text(text.replace("[-0.10, 0.10]", "[-0.04, 0.04]"))
    assert load_scenario(p, design=False).space.bounds[0] == (-0.04, 0.04)


def test_python_changes_are_checked_as_strictly():
    s = load_scenario("drobysheva2025", design=False)
    with pytest.raises(ValueError, match="j2 = 'false' is a string"):
        s.replace(j2="false")
    with pytest.raises(ValueError, match="igrf_degree = 12.5 is float"):
        s.replace(igrf_degree=12.5)


def test_the_shipped_scenarios_keep_their_digests_design_keys_and_store_names():
    from aocs_lib.studies.ensembles import store_path

    # Pinned so that a change to the scenario JSON (and with it every store and design
    # name) is a decision, not an accident. drobysheva2025 flies P1's methods since
    # issue 11; the beyond_p1 variant is the former default and keeps its design key
    # (ab1227ff..., the shipped design re-used), its digest records the variant name.
    # Issue 14 added lost_tracking_deg (a status for lost tracking) and the error
    # histogram to a store's identity: every digest and store name moved once.
    # Issue 19 moved them again (P1's converged 10 s step, psi_tolerance_deg, and
    # cubesat3u's step_s = "auto"); the design keys stayed (the step is not a design input).
    want = {
        ("drobysheva2025", None): (
            "c24fd684cb756cac",
            "3dd41025d4c5bb38",
            "ensemble_all-950f769d34.zarr",
        ),
        ("drobysheva2025", "beyond_p1"): (
            "b6813b09bc84d9f7",
            "ab1227ff3169e7ed",
            "ensemble_all-e4308508f8.zarr",
        ),
        ("cubesat3u", None): (
            "7418b8ee3cbfe4d1",
            "a4df984843aec827",
            "ensemble_all-363ae29380.zarr",
        ),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for (name, variant), (digest, key, store) in want.items():
            s = load_scenario(name, variant=variant)
            got = (s.digest(), s.design_key(), store_path("r", "all", s, s.space, 256, 2025).name)
            assert got == (digest, key, store), (name, variant)


# ------------------------------------------------------------------------- simulate
def test_a_misspelt_dataset_variable_is_refused_with_the_nearest_name(tiny):
    with pytest.raises(ValueError, match=r"unknown variable\(s\) 'drh0' \(did you mean 'drho'\?\)"):
        simulate(tiny, xr.Dataset({"drh0": ("member", [1.2])}))


def test_a_stored_member_reruns_from_its_row(tiny):
    ds = simulate(tiny, pd.DataFrame({"drho": [1.2], "dJ11": [0.03]}))
    again = simulate(tiny, ds)  # psi, status ... of the stored run are not inputs
    np.testing.assert_array_equal(again.psi.values, ds.psi.values)


@pytest.mark.parametrize(
    "column, value, match",
    [
        ("dJ11", -1.5, r"params column 'dJ11', member 0: -1.5; a moment's relative error"),
        ("k_omega", -1e-3, r"params column 'k_omega', member 0: -0.001; a gain must be"),
        ("k_d", np.nan, r"params column 'k_d', member 0: nan; a gain must be finite"),
        ("drho", -0.5, r"drho must be >= 0"),
        ("drho", "1.0", r"params column 'drho' holds .* values .*expected numbers"),
        ("noise_member", 1.5, r"'noise_member', member 0: 1.5; expected an integer"),
    ],
)
def test_bad_member_inputs_are_refused_naming_column_and_member(tiny, column, value, match):
    with pytest.raises(ValueError, match=match):
        simulate(tiny, pd.DataFrame({column: [value]}))


def test_a_member_no_real_body_can_be_is_flagged(tiny):
    from aocs_lib.sim import simulate as S

    S._WARNED_UNPHYSICAL.discard(tiny.digest())
    with pytest.warns(UnphysicalInertiaWarning, match=r"1 of 2 member\(s\) .*triangle inequality"):
        ds = simulate(tiny, pd.DataFrame({"dJ11": [10.0, 0.0]}))
    assert ds.sizes["member"] == 2  # integrated as given, kept


# ------------------------------------------------------------------------- frames
@pytest.fixture()
def frame_files(tmp_path):
    good = data_path("bugsat1", "bugsat1_synthetic_frames.json")
    text = good.read_text()
    files = {
        "empty.json": b"",
        "header.csv": b"timestamp|frame|observation_id|observer\n",
        "number.json": b"42",
        "string.json": b'"hello"',
        "truncated.json": text[: len(text) // 2].encode(),
        "binary.json": bytes(range(128, 256)) * 4,
    }
    for name, raw in files.items():
        (tmp_path / name).write_bytes(raw)
    return tmp_path, good


@pytest.mark.parametrize(
    "name, match",
    [
        ("empty.json", "empty; expected SatNOGS JSON or a CSV export"),
        ("header.csv", r"no BugSat-1 telemetry beacon decoded \(1 reception"),
        ("number.json", "SatNOGS JSON top level is int"),
        ("string.json", "SatNOGS JSON top level is str"),
        ("truncated.json", r"not valid JSON \(.* at line \d+ column \d+\); a truncated"),
        ("binary.json", r"not UTF-8 text \(byte 0x80 at offset 0\)"),
    ],
)
def test_a_bad_frames_file_is_named_with_the_reason(frame_files, name, match):
    folder, _ = frame_files
    with pytest.raises(ValueError, match=match) as err:
        read_frames(str(folder / name))
    assert str(folder / name) in str(err.value)


def test_a_missing_frames_file_is_not_a_bad_record(frame_files):
    folder, good = frame_files
    for source in (str(folder / "missing.json"), [str(good), str(folder / "missing.json")]):
        with pytest.raises(FileNotFoundError, match="missing.json not found"):
            read_frames(source)


def test_data_source_comes_from_the_content_not_the_name(frame_files):
    folder, good = frame_files
    shutil.copy(good, folder / "my_download.json")
    assert read_frames(str(folder / "my_download.json")).attrs["data_source"] == "synthetic"
    page = json.loads(good.read_text())
    for r in page["results"]:
        r["app_source"], r["observer"] = "network", "LU7AA-FF78"
    (folder / "synthetic_named.json").write_text(json.dumps(page))
    assert read_frames(str(folder / "synthetic_named.json")).attrs["data_source"] == "real"
    page["results"][0]["app_source"] = "synthetic"
    assert read_frames(page).attrs["data_source"] == "mixed"


# ------------------------------------------------------------------------- TLE
L1 = "1 40014U 14033E   22010.35902778  .00000000  00000-0  24000-4 0  9008"
L2 = "2 40014  97.9000  88.8952 0021000 163.6280  45.7698 15.06000000400000"


def _fix(line):
    return line[:68] + str(tle_checksum(line))


@pytest.mark.parametrize(
    "l1, l2, match",
    [
        (
            _fix(L1[:20] + "1A" + L1[22:]),
            L2,
            r"columns 19-32: epoch .* '221A0.35902778' is malformed",
        ),
        (L1, _fix(L2[:26] + "00x1234" + L2[33:]), "columns 27-33: eccentricity .* is malformed"),
        (L1, _fix(L2[:52] + " 0.00000000" + L2[63:]), "mean motion 0.0 rev/day"),
        (L1, _fix(L2[:8] + "197.9000" + L2[16:]), r"inclination \[deg\] 197.9000 outside"),
        (_fix(L1[:18] + "22400.35902778" + L1[32:]), L2, "epoch day of year 400.35902778"),
    ],
    ids=["letter-in-epoch", "eccentricity", "mean-motion-0", "inclination", "day-400"],
)
def test_a_tle_field_that_is_wrong_is_refused_even_with_a_right_checksum(tmp_path, l1, l2, match):
    p = tmp_path / "tle.txt"
    p.write_text(f"{l1}\n{l2}\n")
    with pytest.raises(TLEError, match=match) as err:
        read_tles(p)
    assert str(p) in str(err.value)


def test_a_byte_order_mark_is_not_part_of_the_first_line(tmp_path):
    p = tmp_path / "tle.txt"
    p.write_bytes(b"\xef\xbb\xbf" + f"{L1}\n{L2}\n".encode())
    (t,) = read_tles(p)
    assert t.epoch.day == 10 and t.satnum == 40014


def test_a_missing_tle_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="TLE file .*nope.txt not found"):
        read_tles(str(tmp_path / "nope.txt"))


def test_a_tle_months_from_the_interval_warns():
    tles = read_tles(str(data_path("bugsat1", "bugsat1_synthetic_tle.txt")))
    with pytest.warns(TLEAgeWarning, match=r"\d+ days away"):
        select_tle(tles, "2023-06-01T00:00:00Z")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        select_tle(tles, tles[0].epoch)  # its own epoch: no warning


# ------------------------------------------------------------------------- reconstruct
@pytest.mark.parametrize(
    "intervals, match",
    [
        ([], r"intervals = \[\]; give"),
        (("2022-01-10T18:13:00Z", 6370.0), r"is one \(start, duration\) pair; give a list"),
        ([("2022-01-10T18:13:00Z", float("nan"))], "interval 1: duration nan s must be a finite"),
        ([("2022-01-10T18:13:00Z", float("inf"))], "interval 1: duration inf s must be a finite"),
        ([("2022-01-10T18:13:00Z", "long")], "interval 1: duration 'long' is not a number"),
        ([("yesterday", 60.0)], "interval 1: start 'yesterday': time 'yesterday' is not ISO"),
    ],
    ids=["empty", "bare-pair", "nan", "inf", "text", "bad-start"],
)
def test_bad_intervals_are_named(intervals, match):
    with pytest.raises(ValueError, match=match):
        parse_intervals(intervals)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"profile": "quik"}, r"profile = 'quik'; expected one of"),
        ({"model": "eulr"}, r"model 'eulr' unknown"),
        ({"tle_mode": "newest"}, r"tle_mode = 'newest'"),
        ({"intervals": ("2022-01-10T18:13:00Z", 6370.0)}, "one \\(start, duration\\) pair"),
    ],
)
def test_reconstruct_checks_every_argument_before_the_first_fit(monkeypatch, kw, match):
    def no_fit(*a, **k):
        raise AssertionError("a fit started before the arguments were checked")

    monkeypatch.setattr(R, "fit_interval", no_fit)
    frames, tles, _ = R.default_data_paths()
    args = {"intervals": [("2022-01-10T18:13:00Z", 6370.0)], **kw}
    with pytest.raises(ValueError, match=match):
        R.reconstruct(frames, tles, **args)
    with pytest.raises(ValueError, match="model 'quik' unknown"):
        R.reconstruct_interval(None, "quik")


# ------------------------------------------------------------------------- round 3
# (issue 20) another satellite's orbit, and two beacons that contradict each other


def _foreign_tle(satnum=25544, epoch="22010.60000000"):
    """A valid TLE of another object, dated after BugSat-1's last before interval 1."""
    a = _fix(f"1 {satnum:05d}" + L1[7:18] + epoch + L1[32:])
    b = _fix(f"2 {satnum:05d}" + L2[7:])
    return f"OTHER OBJECT\n{a}\n{b}\n"


def _first_interval_tle(monkeypatch, tles):
    """The TLE that reconstruct would propagate for interval 1 (the fit is not run)."""
    used = {}

    def stop(data, *a, **k):
        used["tle"] = data.tle
        raise StopIteration

    monkeypatch.setattr(R, "reconstruct_interval", stop)
    frames, _, _ = R.default_data_paths()
    with pytest.raises(StopIteration):
        R.reconstruct(frames, tles, [("2022-01-10T18:13:00Z", 6370.0)], profile="quick")
    return used["tle"]


def test_tles_of_another_object_are_dropped_naming_it(tmp_path, monkeypatch):
    mine = data_path("bugsat1", "bugsat1_synthetic_tle.txt").read_text()
    history = tmp_path / "tle_40014.txt"
    history.write_text(mine + _foreign_tle())
    with pytest.warns(UserWarning, match=r"drops 1 TLE\(s\) of NORAD 25544 .*40014"):
        tle = _first_interval_tle(monkeypatch, str(history))
    assert tle.satnum == 40014


def test_a_tle_history_of_another_object_only_is_refused(tmp_path, monkeypatch):
    history = tmp_path / "tle.txt"
    history.write_text(_foreign_tle() + _foreign_tle(25545))
    with pytest.raises(ValueError, match=rf"{history}.* NORAD \[25544, 25545\].*not 40014"):
        _first_interval_tle(monkeypatch, str(history))


def test_two_beacons_with_one_on_board_time_are_refused(tmp_path):
    good = data_path("bugsat1", "bugsat1_synthetic_frames.json")
    page = json.loads(good.read_text())
    rec = dict(page["results"][0])
    frame = bytearray.fromhex(rec["frame"])
    uptime = int.from_bytes(frame[21:25], "big")
    frame[21:25] = (uptime + 5).to_bytes(4, "big")  # same rtc_s, another uptime_s
    rec.update(frame=frame.hex(), observation_id=rec["observation_id"] + 7)
    page["results"].append(rec)
    path = tmp_path / "frames.json"
    path.write_text(json.dumps(page))
    with pytest.raises(ValueError, match=rf"{path}: .*repeated on-board time rtc_s = "):
        read_frames(str(path))
