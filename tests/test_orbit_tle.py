"""A scenario's orbit given as a TLE (issue 22, item 3): the SGP4 truth track, the mean
circle the design assumes, bad TLEs and old ones (docs/orbit.md)."""

import dataclasses
import datetime as dt
import warnings

import numpy as np
import pytest
from conftest import SHORT_P1_TEXT
from sgp4.api import Satrec
from skyfield.api import EarthSatellite
from skyfield.sgp4lib import TEME

from aocs_lib.io import data_path
from aocs_lib.physics.environment import skyfield_times, timescale
from aocs_lib.physics.orbit import (
    EPS_J2_EARTH,
    R_EARTH,
    circular_orbit_state,
    frame_o1,
    omega_o1,
    sgp4_track,
    tle_circular_elements,
)
from aocs_lib.physics.tle import TLE_AGE_WARN_DAYS, TLEAgeWarning, TLEError, format_tle, read_tles
from aocs_lib.profiles import profile
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.sim.track import build_track
from aocs_lib.studies.design import nominal_scenario
from aocs_lib.studies.orbit_effect import orbit_effect

#: the first TLE of the shipped (synthetic) BugSat-1 history
BUGSAT_TLE = read_tles(data_path("bugsat1", "bugsat1_synthetic_tle.txt"))[0]
#: SGP4 and the comparison share skyfield; two independently built time scales differ by
#: float rounding of the day fraction (1e-11 day, 1 us: 8 mm at 7.6 km/s). 1 m is 1e4
#: times below the 0.3 deg (36 km) a TEME position taken for GCRS would be off by
POSITION_ATOL_M = 1.0
VELOCITY_ATOL_M_S = 1e-3


def test_sgp4_track_is_skyfields_propagation_in_gcrs():
    epoch = BUGSAT_TLE.epoch + dt.timedelta(hours=3)
    t = np.array([0.0, 600.0, 1800.0, 3000.0, 5400.0, 86400.0])
    r, v, _ = sgp4_track(BUGSAT_TLE.lines, epoch.isoformat(), np.concatenate([t, [86410.0]]))
    ts = timescale()
    sat = EarthSatellite(*BUGSAT_TLE.lines, None, ts)
    when = ts.from_datetimes([epoch + dt.timedelta(seconds=float(s)) for s in t])
    geo = sat.at(when)
    assert np.abs(r[:-1] - geo.position.m.T).max() < POSITION_ATOL_M
    assert np.abs(v[:-1] - geo.velocity.m_per_s.T).max() < VELOCITY_ATOL_M_S
    # the frame is GCRS, not SGP4's own TEME: r_GCRS = R(t)^T r_TEME, 10 to 40 km apart
    r_teme, _, _ = sat._position_and_velocity_TEME_km(when)
    R = np.moveaxis(np.asarray(TEME.rotation_at(when)), -1, 0)
    back = np.einsum("nji,jn->ni", R, 1e3 * r_teme)
    assert np.abs(r[:-1] - back).max() < POSITION_ATOL_M
    assert np.linalg.norm(r[:-1] - 1e3 * r_teme.T, axis=1).min() > 5e3


def test_sgp4_track_frame_rate_is_that_of_its_own_axes():
    t = np.arange(0.0, 600.0, 0.5)
    r, v, a = sgp4_track(BUGSAT_TLE.lines, BUGSAT_TLE.epoch, t)
    O = frame_o1(r, v)
    W = -np.gradient(O, t, axis=0, edge_order=2) @ np.swapaxes(O, 1, 2)
    w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    # SGP4's velocity is not exactly the derivative of its position (its short-period
    # terms differ by cm/s): 2.8e-9 rad/s of the orbital rate 1.1e-3 (2.5e-6) when this
    # was written; a frame turned by a wrong acceleration would be off by its J2 part
    np.testing.assert_allclose(omega_o1(r, v, a)[5:-5], w_fd[5:-5], atol=5e-9)


def circular_tle(scn):
    """A TLE of eccentricity 0 whose mean circle is ``scn``'s circular orbit at its epoch.

    SGP4's elements are mean elements in TEME: the plane and the position at the epoch
    are turned from GCRS to TEME (skyfield's rotation), ``omega = 0`` and ``M`` the
    argument of latitude; the mean motion is iterated until SGP4's rate of the argument of
    latitude (``mdot + argpdot``, what :func:`tle_circular_elements` reads) is the
    circle's ``sqrt(mu / r^3)``. J2 still acts on it: SGP4 moves the node and adds its
    short-period terms about the mean circle.
    """
    R = np.asarray(TEME.rotation_at(skyfield_times(scn.epoch, [0.0])))[..., 0]
    inc, raan, u0 = np.radians([scn.inclination_deg, scn.raan_deg, scn.u0_deg])
    r, v = circular_orbit_state([0.0], scn.radius_m, inc, raan, u0, mu=scn.mu_m3_s2)
    r, v = R @ r[0], R @ v[0]
    h = np.cross(r, v) / np.linalg.norm(np.cross(r, v))
    node_angle = np.arctan2(h[0], -h[1])
    node = np.array([np.cos(node_angle), np.sin(node_angle), 0.0])
    u = np.degrees(np.arctan2(r @ np.cross(h, node), r @ node))
    rev_day = scn.orbital_rate * 86400.0 / (2 * np.pi)
    for _ in range(6):
        lines = format_tle(scn.epoch, np.degrees(np.arccos(h[2])), np.degrees(node_angle), 0.0,
                           0.0, u, rev_day)
        s = Satrec.twoline2rv(*lines)
        rev_day *= scn.orbital_rate / ((s.mdot + s.argpdot) / 60.0)
    return lines


@pytest.fixture(scope="module")
def circle():
    """P1's designed 6U over 1 orbit: on its circular orbit, and on a circular TLE of it."""
    p = load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=1.0)
    return p, p.replace(tle=circular_tle(p))


def test_a_circular_tle_gives_back_the_circle_it_was_made_of(circle):
    p, q = circle
    assert abs(q.altitude_km - p.altitude_km) < 1e-3  # 1 m: the TLE's 8 digits of n
    assert abs(q.inclination_deg - p.inclination_deg) < 1e-3  # its 4 digits of angles
    assert abs(q.raan_deg - p.raan_deg) < 1e-3
    # the position at the epoch holds SGP4's short-period terms about the mean circle
    assert abs((q.u0_deg - p.u0_deg + 180.0) % 360.0 - 180.0) < 0.2
    assert q.design_key() != p.design_key()  # u0 moved; the TLE's own circle:
    assert q.circular().design_key() == q.design_key()


def test_j2_acts_on_the_sgp4_track_of_a_circular_tle(circle):
    _, q = circle
    t = np.linspace(0.0, 86400.0, 2001)
    r, v, _ = sgp4_track(q.tle, q.epoch, t)
    h = np.cross(r, v)
    node = np.unwrap(np.arctan2(h[:, 0], -h[:, 1]))
    rate = np.polyfit(t, node, 1)[0]
    # -3/2 J2 n (R/a)^2 cos i (secular theory), i to the equator of date (the TLE's, in
    # TEME): 2e-4 apart when this was written; J4 and J2^2 terms are of 1e-3
    inc = np.radians(float(q.tle[1][8:16]))
    k = EPS_J2_EARTH / (q.mu_m3_s2 * R_EARTH**2)
    want = -k * q.orbital_rate * (R_EARTH / q.radius_m) ** 2 * np.cos(inc)
    assert rate == pytest.approx(want, rel=1e-3)
    radius = np.linalg.norm(r, axis=1)
    assert 1e3 < np.ptp(radius) < 30e3  # SGP4's short-period terms: not a Kepler circle


#: psi of the SGP4 track of a circular TLE against the circle's, over 1 orbit. The two
#: tracks differ by SGP4's short-period J2 terms about the mean circle against the J2
#: motion of the circular initial state: at most 0.3 deg along the orbit and 15 km in
#: radius (asserted). On P1's 6U a circle 1 deg further along moves psi 0.24 deg (0.06 deg
#: nominal), 15 km higher 0.07 deg (0.02 deg); the SGP4 track moved it 0.007 deg (0.073 deg
#: nominal) when this was written
CIRCULAR_PSI_TOL_DEG = 0.1


def test_a_circular_tle_flies_the_circles_psi(circle):
    _, q = circle
    c = q.circular()
    ts, tc = build_track(q), build_track(c)
    angle = np.degrees(np.arccos(np.clip(np.sum(
        ts.r * tc.r, axis=1) / np.linalg.norm(ts.r, axis=1) / np.linalg.norm(tc.r, axis=1), -1, 1)))
    assert angle.max() < 0.3
    assert np.abs(np.linalg.norm(ts.r, axis=1) - np.linalg.norm(tc.r, axis=1)).max() < 15e3
    for make in (lambda s: s, nominal_scenario):
        psi_sgp4 = float(simulate(make(q))["psi"][0])
        psi_circle = float(simulate(make(c))["psi"][0])
        assert abs(psi_sgp4 - psi_circle) < CIRCULAR_PSI_TOL_DEG, (psi_sgp4, psi_circle)
    # the tolerance can fail: the circle a degree further along is told apart
    shifted = float(simulate(c.replace(u0_deg=c.u0_deg + 1.0))["psi"][0])
    assert abs(shifted - float(simulate(c)["psi"][0])) > CIRCULAR_PSI_TOL_DEG


def test_the_3u_on_bugsat1s_orbit_flies_the_tle_nearest_its_epoch():
    s = load_scenario("cubesat3u", variant="bugsat1_orbit")
    assert s.tle == BUGSAT_TLE.lines  # 3.4 h after it; the next is 23 h later
    want = tle_circular_elements(BUGSAT_TLE.lines, s.epoch, s.mu_m3_s2, s.earth_radius_m)
    assert {k: getattr(s, k) for k in want} == want
    assert 540.0 < s.altitude_km < 560.0  # 15.06 rev/day
    assert s.circular().design_key() == s.design_key()
    # another epoch reads the file's TLE nearest it
    later = s.replace(epoch="2022-02-05T00:00:00Z")
    assert later.tle[0][18:32] == "22035.92291667"
    with pytest.raises(ValueError, match=r"\['altitude_km'\]: the orbit is the TLE's"):
        s.replace(altitude_km=600.0)
    with pytest.raises(TLEError, match=r"tle: TLE line 1 has 3 characters"):
        s.replace(tle=("1 x", "2 y"))


def test_orbit_effect_sets_the_sgp4_numbers_beside_the_circles():
    quick = profile("quick")
    small = dataclasses.replace(
        quick, duration_orbits=None,
        ensemble=dataclasses.replace(quick.ensemble, n=8),
        worst_case=dataclasses.replace(quick.worst_case, budget=128),
    )
    s = load_scenario("cubesat3u", variant="bugsat1_orbit", reference="zero",
                      duration_orbits=0.05, step_s=10.0)
    ds = orbit_effect(s, profile=small)
    assert list(ds["orbit"].values) == ["circular", "sgp4"]
    for k in ("psi_nominal", "ensemble_median_psi", "worst_case_psi"):
        d = ds[f"{k}_sgp4_minus_circular"]
        assert d.attrs["units"] == "deg" and "SGP4" in d.attrs["long_name"]
        np.testing.assert_allclose(d, ds[k].sel(orbit="sgp4") - ds[k].sel(orbit="circular"))
    # the circle is what a scenario of the same elements without the TLE flies
    circle = float(simulate(nominal_scenario(s.circular()))["psi"][0])
    assert float(ds["psi_nominal"].sel(orbit="circular")) == pytest.approx(circle, rel=1e-12)
    assert ds.attrs["tle"] == "\n".join(s.tle)


def test_orbit_effect_needs_a_tle(tiny):
    with pytest.raises(ValueError, match="has circular elements, not a TLE"):
        orbit_effect(tiny)


# ------------------------------------------------------------------------- bad input
def _toml(tmp_path, orbit: str):
    """P1's short scenario with ``orbit`` in place of its circular elements (and of the
    keys ``orbit`` gives)."""
    drop = ("altitude_km", "inclination_deg", "raan_deg", "u0_deg",
            *(ln.split("=")[0].strip() for ln in orbit.splitlines() if "=" in ln))
    text = "\n".join(ln for ln in SHORT_P1_TEXT.splitlines() if ln.split("=")[0].strip()
                     not in drop)
    text = text.replace("[orbit]", "[orbit]\n" + orbit)
    p = tmp_path / "mine.toml"
    p.write_text(text)
    return p


def test_a_toml_gives_its_orbit_as_a_tle_inline_or_as_a_file(tmp_path):
    (tmp_path / "sat.tle").write_text("\n".join(BUGSAT_TLE.lines) + "\n")
    epoch = 'epoch = "2022-01-10T12:00:00Z"\n'
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 3.4 h from the TLE: no age warning
        inline = load_scenario(_toml(tmp_path, epoch + f'tle = {list(BUGSAT_TLE.lines)!r}'
                                     .replace("'", '"')))
        text = load_scenario(_toml(tmp_path, epoch + 'tle = """\nBUGSAT\n'
                                   + "\n".join(BUGSAT_TLE.lines) + '\n"""'))
        filed = load_scenario(_toml(tmp_path, epoch + 'tle_file = "sat.tle"'))
    assert inline.tle == text.tle == filed.tle == BUGSAT_TLE.lines
    assert inline.altitude_km == filed.altitude_km
    assert "orbit: SGP4 of the TLE of NORAD 40014" in filed.describe()


@pytest.mark.parametrize(
    "orbit, error, match",
    [
        ('tle = ["1 40014U"]', ValueError, r"tle has 1 lines; expected the two"),
        ("tle = 42", ValueError, r"tle = 42 is int; expected the two TLE lines"),
        ('tle = ["1 x", "2 y"]', ValueError, r"tle: TLE line 1 has 3 characters"),
        ('tle_file = "none.tle"', FileNotFoundError,
         r"tle_file = 'none.tle' not found next to the scenario file \(.*mine.toml\)"),
        ('tle_file = "bad.tle"', ValueError, r"tle_file = 'bad.tle': TLE line 1 .* checksum"),
        ('tle_file = "late.tle"', ValueError, r"tle_file = 'late.tle': the TLE's epoch 2035"),
        ('tle_file = "sat.tle"\naltitude_km = 500.0', ValueError,
         r"\['altitude_km'\] beside tle_file; the TLE states the orbit"),
        ('tle_file = "sat.tle"\nj2 = false', ValueError,
         r"j2 = false with tle_file = 'sat.tle': SGP4 always includes J2"),
    ],
)
def test_a_bad_tle_is_refused_naming_the_key(tmp_path, orbit, error, match):
    (tmp_path / "sat.tle").write_text("\n".join(BUGSAT_TLE.lines) + "\n")
    bad = BUGSAT_TLE.line1[:-1] + str((int(BUGSAT_TLE.line1[-1]) + 1) % 10)
    (tmp_path / "bad.tle").write_text(f"{bad}\n{BUGSAT_TLE.line2}\n")
    late = format_tle("2035-01-01T00:00:00Z", 97.9, 88.9, 0.0021, 163.6, 45.8, 15.06)
    (tmp_path / "late.tle").write_text("\n".join(late) + "\n")
    with pytest.raises(error, match=match), warnings.catch_warnings():
        warnings.simplefilter("ignore", TLEAgeWarning)
        load_scenario(_toml(tmp_path, orbit))


def test_tle_and_tle_file_together_are_refused(tmp_path):
    (tmp_path / "sat.tle").write_text("\n".join(BUGSAT_TLE.lines) + "\n")
    orbit = f'tle_file = "sat.tle"\ntle = {list(BUGSAT_TLE.lines)!r}'.replace("'", '"')
    with pytest.raises(ValueError, match="tle and tle_file both given; give one"):
        load_scenario(_toml(tmp_path, orbit))


def test_an_old_tle_is_warned_about_with_the_telemetrys_threshold():
    s = load_scenario("cubesat3u", variant="bugsat1_orbit")
    days = TLE_AGE_WARN_DAYS + 16.0
    epoch = (BUGSAT_TLE.epoch + dt.timedelta(days=days)).isoformat()
    with pytest.warns(TLEAgeWarning, match=rf"tle: the TLE propagated to epoch = .* {days:.0f} "
                      rf"days away \(more than {TLE_AGE_WARN_DAYS:g}\)"):
        s.replace(tle_file="", epoch=epoch)
    near = (BUGSAT_TLE.epoch + dt.timedelta(days=TLE_AGE_WARN_DAYS - 1.0)).isoformat()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s.replace(tle_file="", epoch=near)
