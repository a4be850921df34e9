"""A synthetic BugSat-1 telemetry set with a documented truth (docs/conventions.md §4 "Data").

Real 2022 SatNOGS frames cannot be downloaded here, so the study ships frames
made by this generator, in the exact BugSat-1 beacon layout (AX.25 UI frame,
``FF FF F0`` telemetry beacon, field order and big-endian types of the
decoder's ``bugsat1.ksy``) and inside both SatNOGS export formats.

Truth (:data:`TRUTH_DEFAULTS`)
------------------------------
* torque-free rigid body, principal moments ``(Ix, Iy, Iz) = (1, 1.33, 1.03)``,
  so ``mu = (Iy - Iz)/Ix = 0.30`` and ``Iz/Ix = 1.03`` (slightly triaxial);
* per interval (P2 table 1 start, length, vector count): spin rate about
  body Y like P2 table 3, cone half-angle of Y about H like P2 table 4
  ``alpha_k``, angle between H and the Sun like P2 table 4 ``epsilon``; the
  azimuths are drawn from the seed, except that interval 3's spin phase is
  chosen so that **no** P2 solution with ``phi(t0) = 0`` and alpha in
  [0, 90 deg] exists (to exercise the detection), the others so that one does;
* orbit: one synthetic TLE per interval (epoch 0.4 day before the start) for a
  sun-synchronous 97.9 deg, ~560 km orbit, plus a later TLE per interval to
  exercise the selection; SGP4 from the earlier one is the truth orbit;
* beacons every 15 s on board; SatNOGS receptions in 5-7 passes of 6-12 min,
  thinned to P2's vector count of sunlit beacons, eclipse beacons with a zero
  Sun vector; 1-3 stations per beacon (some duplicates with a flipped byte in
  a wheel-speed field), corrupted frames and text messages in every interval.

Sensors
-------
Sun sensor: the true direction turned by N(0, sigma) about two axes normal
to it (sigma = 1 deg each), then quantised to 1/16384; zeros in eclipse.
Gyro: truth + N(0, 0.02 deg/s), quantised to 0.0125 deg/s; fine gyro +
N(0, 0.005 deg/s).  Magnetometer: IGRF-14 in body axes + N(0, 3 mG), 0.5 mG LSB.
"""

from __future__ import annotations

import datetime as _dt
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from aocs_lib.io import atomic_write_text, write_netcdf
from aocs_lib.physics.environment import eci_to_ecef, igrf_field_eci, sun_position_eci
from aocs_lib.physics.rotations import R2, R3, quat_from_dcm
from aocs_lib.telemetry.geometry import geometry, utc_datetimes
from aocs_lib.telemetry.models import attitude_p2, p2_reachable, reference_euler_motion
from aocs_lib.telemetry.tle import format_tle

__all__ = [
    "TRUTH_DEFAULTS",
    "ax25_ui_frame",
    "beacon_info",
    "message_frame",
    "generate",
    "write_dataset",
    "compare_with_truth",
    "truth_as_table",
    "truth_state_at",
]

UTC = _dt.timezone.utc

TRUTH_DEFAULTS = {
    "inertia": (1.0, 1.33, 1.03),
    "omega_y_deg_s": (1.98, 1.75, 1.98, 1.99, 2.05),  # like P2 table 3
    "alpha_k_deg": (1.97, 9.5, 7.6, 6.35, 3.98),  # like P2 table 4
    "epsilon_deg": (144.0, 82.0, 75.0, 40.0, 110.0),  # like P2 table 4
    "p2_unreachable": (False, False, True, False, False),
    "sun_noise_deg": 1.0,
    "gyro_noise_deg_s": 0.02,
    "fine_gyro_noise_deg_s": 0.005,
    "mag_noise_mg": 3.0,
    "beacon_period_s": 15,
    "inclination_deg": 97.9,
    "mean_motion_rev_day": 15.06,
    "eccentricity": 0.0021,
    "ltan_h": 22.5,
    "src_callsign": "LU7AA",
    "dest_callsign": "CQ",
}


# --------------------------------------------------------------------------------------
# frame layout (bugsat1.ksy)


def _callsign_field(call: str, ssid: int, last: bool) -> bytes:
    c = call.upper().ljust(6)[:6].encode("ascii")
    return bytes(b << 1 for b in c) + bytes([0x60 | ((ssid & 0x0F) << 1) | (1 if last else 0)])


def ax25_ui_frame(info: bytes, src="LU7AA", dest="CQ") -> bytes:
    """AX.25 UI frame (no FCS, as SatNOGS stores it): header, ctl 0x03, pid 0xF0, info."""
    return _callsign_field(dest, 0, False) + _callsign_field(src, 0, True) + b"\x03\xf0" + info


def _s2(x):
    return int(np.clip(np.round(x), -32768, 32767))


def beacon_info(
    *,
    uptime_s,
    rtc_s,
    sun_raw,
    mag_raw,
    gyro_raw,
    fine_gyro_raw,
    temperature_raw=-36,
    reset_count=412,
    wheel_raw=(0, 0, 0, 0),
    battery_mv=7950,
):
    """Info field of a telemetry beacon: ``FF FF F0`` then the platform ... payload blocks.

    All inputs are the raw integers the decoder returns (see
    :data:`aocs_lib.telemetry.frames.SCALINGS` for the physical scalings).
    """
    rc = int(reset_count)
    b = b"\xff\xff\xf0"
    b += b"\x00\x01" + struct.pack(">II", int(uptime_s), int(rtc_s))
    b += bytes([(rc >> 16) & 0xFF, (rc >> 8) & 0xFF, rc & 0xFF]) + b"\x04"
    b += struct.pack(">I", 7)  # last boot reason
    b += b"\x01\x01" + struct.pack(">I", 23456)  # memory: heap free
    b += b"\x02\x01" + struct.pack(">IB", 1234, 1)  # cdh: last seq, antenna deployed
    b += b"\x03\x01" + struct.pack(
        ">8H", 3, battery_mv, battery_mv + 40, 120, 828, 40, 853, 30
    )  # power
    b += b"\x04\x01" + struct.pack(">hh", 1830, 1410)  # thermal [1/100 degC]
    b += b"\x05\x01" + struct.pack(">I", 2)  # aocs mode
    b += struct.pack(">3h", *(_s2(x) for x in sun_raw))
    b += struct.pack(">3h", *(_s2(x) for x in mag_raw))
    b += struct.pack(">3h", *(_s2(x) for x in gyro_raw))
    b += struct.pack(">h", _s2(temperature_raw))
    b += struct.pack(">3i", *(int(np.round(x)) for x in fine_gyro_raw))
    b += struct.pack(">4h", *(_s2(x) for x in wheel_raw))
    b += b"\x06\x01" + struct.pack(">HHhB", 17, 0, 3, 1)  # payload experiments
    return b


def message_frame(text: str, src="LU7AA", dest="CQ") -> bytes:
    """A text beacon: info field ``:`` + UTF-8 text."""
    return ax25_ui_frame(b":" + text.encode("utf-8"), src, dest)


# --------------------------------------------------------------------------------------
# truth


@dataclass(frozen=True)
class IntervalTruth:
    start: _dt.datetime
    epoch: _dt.datetime
    duration_s: float
    n_vectors: int
    tle: tuple
    tle_later: tuple
    omega0: np.ndarray  # rad/s, body, at epoch
    A0: np.ndarray  # A_BI at epoch
    inertia: np.ndarray
    p2_reachable: bool


def _sso_raan_deg(when, ltan_h):
    """RAAN of a sun-synchronous orbit with local time of ascending node ``ltan_h``."""
    s = sun_position_eci(when, [0.0])[0]
    ra_sun = np.degrees(np.arctan2(s[1], s[0]))
    return (ra_sun + 15.0 * (ltan_h - 12.0)) % 360.0


def _interval_tles(k, start, rng, cfg):
    """Two TLEs per interval, 0.4 d before and 0.7 d after its start (random phases)."""

    def one(epoch, element_number, rev_number):
        return format_tle(
            epoch,
            cfg["inclination_deg"],
            _sso_raan_deg(epoch, cfg["ltan_h"]),
            cfg["eccentricity"],
            rng.uniform(0, 360),
            rng.uniform(0, 360),
            cfg["mean_motion_rev_day"],
            bstar=2.4e-5,
            element_number=element_number,
            rev_number=rev_number,
        )

    before = one(start - _dt.timedelta(days=0.4), 900 + k, 40000 + 15 * k)
    after = one(start + _dt.timedelta(days=0.7), 901 + k, 40011 + 15 * k)
    return before, after


def _interval_truth(k, start, epoch, duration, n_vec, tle, tle_later, rng, cfg):
    """Truth state at ``epoch`` (the interval's first sunlit beacon = the fit epoch)."""
    inertia = np.asarray(cfg["inertia"], dtype=float)
    geo = geometry(tle, epoch, [0.0])
    s_I = geo.sun_I[0]
    eps = np.radians(cfg["epsilon_deg"][k])
    alpha_k = np.radians(cfg["alpha_k_deg"][k])
    wy = np.radians(cfg["omega_y_deg_s"][k])
    want_unreachable = cfg["p2_unreachable"][k]
    # H at angle eps from the Sun, azimuth about the Sun drawn; then the spin phase
    # zeta about H is searched so that P2's phi = 0 form is (un)reachable as asked
    best = None
    for _ in range(60):
        az = rng.uniform(0, 2 * np.pi)
        e1 = np.cross(s_I, geo.A_O2I[0, 2])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(s_I, e1)
        h_I = np.cos(eps) * s_I + np.sin(eps) * (np.cos(az) * e1 + np.sin(az) * e2)
        x = np.cross(h_I, s_I)
        x /= np.linalg.norm(x)
        A_HI = np.stack([x, h_I, np.cross(x, h_I)])
        chi = rng.uniform(0, 2 * np.pi)  # azimuth of H about body Y
        for zeta in rng.uniform(0, 2 * np.pi, 32):
            A0 = R2(chi) @ R3(alpha_k) @ R2(zeta) @ A_HI
            ok, sols = p2_reachable(geo.sun_O2[0], A0 @ s_I)
            # margin: how clearly the truth is inside / outside the P2 region
            margin = min((min(abs(a), abs(a - np.pi / 2)) for _, a in sols), default=1.0)
            score = margin if ok != want_unreachable else -margin
            if best is None or score > best[0]:
                best = (score, A0, h_I, ok)
        if best[0] > np.radians(8):
            break
    _, A0, h_I, ok = best  # the request may be impossible for this interval's geometry
    h_B = A0 @ h_I
    H = wy * inertia[1] / np.cos(alpha_k)
    omega0 = H * h_B / inertia
    return IntervalTruth(
        start, epoch, duration, n_vec, tle, tle_later, omega0, A0, inertia, bool(ok)
    )


# --------------------------------------------------------------------------------------
# generation


def _perturb_direction(s, sigma, rng):
    """Turn unit vectors by N(0, sigma) about two axes normal to them."""
    a = np.cross(s, [0.0, 0.0, 1.0])
    bad = np.linalg.norm(a, axis=1) < 1e-6
    a[bad] = np.cross(s[bad], [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(s, a)
    d = rng.normal(0, sigma, (len(s), 2))
    out = s + d[:, :1] * a + d[:, 1:] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _passes(duration, rng, n_pass):
    """Reception windows (start, end) [s]: first at the start, last at the end."""
    lengths = rng.uniform(360, 720, n_pass)
    starts = np.sort(rng.uniform(0, duration - lengths.max(), n_pass))
    starts[0], starts[-1] = 0.0, duration - lengths[-1]
    return list(zip(starts, starts + lengths, strict=True))


def generate(seed=20220110, config=None, *, intervals):
    """Generate receptions (with truth) for ``intervals``: ``(start ISO UTC, duration [s],
    frames)`` triples (P2's: ``aocs_lib.papers.p2.INTERVALS``).

    Returns
    -------
    receptions : list of dict (SatNOGS API record fields, newest first)
    truth : xarray.Dataset (dim ``interval``; ``beacon`` series of the truth)
    tles : list of (name, line1, line2)
    """
    cfg = dict(TRUTH_DEFAULTS, **(config or {}))
    rng = np.random.default_rng(seed)
    records = []
    truths = []
    beacon_rows = []
    tles = []
    observers = [f"SYN{i}-{g}" for i, g in enumerate(["JO90xi", "FN31pr", "GF05sf", "PM95vq"])]
    obs_id = 5_100_000
    for k, (start_s, duration, n_vec) in enumerate(intervals):
        start = _dt.datetime.fromisoformat(start_s.replace("Z", "+00:00"))
        tle, tle_later = _interval_tles(k, start, rng, cfg)
        tles.append((f"BUGSAT-1 (SYNTHETIC {k + 1}a)", *tle))
        tles.append((f"BUGSAT-1 (SYNTHETIC {k + 1}b)", *tle_later))
        period = int(cfg["beacon_period_s"])
        phase = int(rng.integers(0, period))  # rtc_s is whole seconds: so are beacon times
        t = np.arange(phase, duration, period, dtype=float)
        geo = geometry(tle, start, t)
        windows = _passes(duration, rng, int(rng.integers(5, 8)))
        in_pass = np.zeros(len(t), bool)
        for a, b in windows:
            in_pass |= (t >= a) & (t <= b)
        cand_sun = np.flatnonzero(in_pass & ~geo.eclipse)
        if len(cand_sun) < n_vec:  # widen: take the sunlit beacons nearest the passes
            cand_sun = np.flatnonzero(~geo.eclipse)
        keep_sun = np.sort(rng.choice(cand_sun, n_vec, replace=False))
        cand_dark = np.flatnonzero(in_pass & geo.eclipse)
        keep_dark = np.sort(rng.choice(cand_dark, min(len(cand_dark), 6), replace=False))
        keep_dark = keep_dark[keep_dark > keep_sun[0]]
        keep = np.union1d(keep_sun, keep_dark)
        epoch = start + _dt.timedelta(seconds=float(t[keep[0]]))
        tr = _interval_truth(k, start, epoch, duration, n_vec, tle, tle_later, rng, cfg)
        truths.append(tr)
        tk = t[keep]
        A, w = reference_euler_motion(tr.omega0, tr.inertia, tr.A0, tk - tk[0])
        sun_B = np.einsum("nij,nj->ni", A, geo.sun_I[keep])
        sun_B = _perturb_direction(sun_B, np.radians(cfg["sun_noise_deg"]), rng)
        sun_raw = np.round(sun_B * 16384.0)
        sun_raw[geo.eclipse[keep]] = 0.0
        A_EI = eci_to_ecef(start, tk)
        B_I = igrf_field_eci(geo.r[keep], A_EI, start)
        B_B_mg = np.einsum("nij,nj->ni", A, B_I) * 1e7
        mag_raw = (B_B_mg + rng.normal(0, cfg["mag_noise_mg"], B_B_mg.shape)) / 0.5
        w_deg = np.degrees(w)
        gyro_raw = (w_deg + rng.normal(0, cfg["gyro_noise_deg_s"], w.shape)) / 0.0125
        fine = w_deg + rng.normal(0, cfg["fine_gyro_noise_deg_s"], w.shape)
        fine_raw = fine / ((256.0 / 6300.0) / 65536.0)
        rtc0 = int(start.timestamp())
        uptime0 = 3_000_000 + 1_000_000 * k
        for j, i in enumerate(keep):
            rtc = rtc0 + int(np.floor(t[i]))
            info = beacon_info(
                uptime_s=uptime0 + int(np.floor(t[i])),
                rtc_s=rtc,
                sun_raw=sun_raw[j],
                mag_raw=mag_raw[j],
                gyro_raw=gyro_raw[j],
                fine_gyro_raw=fine_raw[j],
                temperature_raw=(18.0 + 2 * np.sin(t[i] / 900.0) - 25.0) / 0.14,
                reset_count=412 + k,
            )
            frame = ax25_ui_frame(info, cfg["src_callsign"], cfg["dest_callsign"])
            n_st = 1 + rng.poisson(0.7)
            for s in range(min(n_st, len(observers))):
                fr = frame
                if s > 0 and rng.random() < 0.08:  # a station with a flipped wheel byte
                    b = bytearray(frame)
                    b[-12] ^= 0x10
                    fr = bytes(b)
                obs = int(rng.integers(len(observers)))
                records.append(
                    _record(fr, rtc + rng.uniform(0.3, 3.0), observers[obs], obs_id + obs)
                )
            beacon_rows.append((k, rtc, *sun_B[j], *w_deg[j], *B_B_mg[j], geo.eclipse[i]))
        # a few text messages and corrupted frames per interval
        for m in range(2):
            tm = rtc0 + rng.uniform(0, duration)
            records.append(
                _record(
                    message_frame(f"BugSat-1 Tita / Satellogic - 73 de LU7AA [synthetic {k}{m}]"),
                    tm,
                    observers[0],
                    obs_id,
                )
            )
        good = bytes.fromhex(records[-3]["frame"])
        for kind in ("truncate", "platform", "garbage", "truncate"):
            if kind == "truncate":
                bad = good[: int(rng.integers(10, len(good) - 5))]
            elif kind == "platform":
                b = bytearray(good)
                b[19] ^= 0xFF  # platform id 00 01 -> broken validation
                bad = bytes(b)
            else:
                bad = rng.bytes(int(rng.integers(5, 120)))
            records.append(_record(bad, rtc0 + rng.uniform(0, duration), observers[1], obs_id + 1))
        obs_id += 100
    records.sort(key=lambda r: r["timestamp"], reverse=True)
    truth = _truth_dataset(truths, beacon_rows, cfg, seed)
    return records, truth, tles


def _iso(t_unix):
    t = _dt.datetime.fromtimestamp(t_unix, UTC)
    return (
        t.strftime("%Y-%m-%dT%H:%M:%S.%fZ") if t.microsecond else t.strftime("%Y-%m-%dT%H:%M:%SZ")
    )


def _record(frame, t_unix, observer, observation_id):
    return {
        "sat_id": "SYNTHETIC-BUGSAT1",
        "norad_cat_id": 40014,
        "transmitter": "synthetic",
        "decoded": "",
        "frame": frame.hex().upper() if observation_id % 2 else frame.hex(),
        "observer": observer,
        "timestamp": _iso(round(t_unix, 3)),
        "version": "",
        "observation_id": observation_id,
        "station_id": observation_id % 1000,
        "app_source": "synthetic",
    }


def _truth_dataset(truths, rows, cfg, seed):
    n = len(truths)
    rows = np.array(rows, dtype=float)
    ds = xr.Dataset(
        {
            "omega0": (
                ("interval", "axis"),
                np.degrees([t.omega0 for t in truths]),
                {"units": "deg/s", "long_name": "true body rate at epoch"},
            ),
            "q0": (
                ("interval", "quat"),
                np.array([quat_from_dcm(t.A0) for t in truths]),
                {"units": "1", "long_name": "true A_BI at epoch, scalar-first quaternion"},
            ),
            "inertia": (
                ("interval", "axis"),
                np.array([t.inertia for t in truths]),
                {"units": "1", "long_name": "principal moments / Ix"},
            ),
            "mu": (
                "interval",
                np.array([(t.inertia[1] - t.inertia[2]) / t.inertia[0] for t in truths]),
                {"units": "1", "long_name": "inertia ratio (Iy - Iz)/Ix"},
            ),
            "start": (
                "interval",
                np.array([np.datetime64(t.start.replace(tzinfo=None), "ns") for t in truths]),
                {"long_name": "interval start (UTC)"},
            ),
            "epoch": (
                "interval",
                np.array([np.datetime64(t.epoch.replace(tzinfo=None), "ns") for t in truths]),
                {"long_name": "epoch of omega0 and q0: first sunlit beacon (UTC)"},
            ),
            "p2_reachable": (
                "interval",
                np.array([t.p2_reachable for t in truths]),
                {
                    "units": "1",
                    "long_name": "true S_B(t0) has a phi=0 form with alpha in [0, 90 deg]",
                },
            ),
            "duration_s": (
                "interval",
                [t.duration_s for t in truths],
                {"units": "s", "long_name": "interval length"},
            ),
            "tle_line1": (
                "interval",
                [t.tle[0] for t in truths],
                {"long_name": "truth orbit TLE line 1"},
            ),
            "tle_line2": (
                "interval",
                [t.tle[1] for t in truths],
                {"long_name": "truth orbit TLE line 2"},
            ),
            "beacon_interval": (
                "beacon",
                rows[:, 0].astype(int),
                {"units": "1", "long_name": "interval index (0-based)"},
            ),
            "beacon_rtc_s": (
                "beacon",
                rows[:, 1].astype(np.int64),
                {"units": "s", "long_name": "beacon on-board time (UNIX)"},
            ),
            "beacon_sun_body": (
                ("beacon", "axis"),
                rows[:, 2:5],
                {
                    "units": "1",
                    "long_name": "Sun in body axes with sensor noise, unquantised",
                },
            ),
            "beacon_omega": (
                ("beacon", "axis"),
                rows[:, 5:8],
                {"units": "deg/s", "long_name": "true body rate"},
            ),
            "beacon_mag_body": (
                ("beacon", "axis"),
                rows[:, 8:11],
                {"units": "mG", "long_name": "IGRF-14 field in body axes (no noise)"},
            ),
            "beacon_eclipse": (
                "beacon",
                rows[:, 11].astype(bool),
                {"units": "1", "long_name": "in Earth shadow"},
            ),
        },
        coords={
            "interval": np.arange(1, n + 1),
            "axis": ["x", "y", "z"],
            "quat": ["q0", "q1", "q2", "q3"],
        },
    )
    ds.attrs.update(
        {
            "title": "BugSat-1 SYNTHETIC truth (not flight data)",
            "data_source": "synthetic",
            "generator": "aocs_lib.bugsat.synthetic.generate",
            "seed": int(seed),
            "config": json.dumps({k: v for k, v in cfg.items()}),
        }
    )
    return ds


def truth_state_at(truth, k, when):
    """True ``(A_BI, omega [rad/s])`` of interval ``k`` (0-based) at UTC datetimes ``when``."""
    from aocs_lib.physics.rotations import dcm_from_quat

    epoch = (
        truth["epoch"].values[k].astype("datetime64[us]").astype(_dt.datetime).replace(tzinfo=UTC)
    )
    t = np.array([(w - epoch).total_seconds() for w in when])
    A0 = dcm_from_quat(truth["q0"].values[k])
    omega0 = np.radians(truth["omega0"].values[k])
    tt = np.concatenate([[0.0], t]) if t.min() > 0 else t
    A, w = reference_euler_motion(omega0, truth["inertia"].values[k], A0, np.maximum(tt, 0.0))
    return (A[1:], w[1:]) if t.min() > 0 else (A, w)


def truth_as_table(truth):
    """The truth's sunlit beacons as a telemetry table (:mod:`aocs_lib.telemetry.table`).

    Columns ``time_utc`` (ISO-8601 Z, the beacon's on-board time), ``sun_x/y/z`` (the
    Sun in body axes with sensor noise, before the frames' 1/16384 quantisation) and
    ``mag_x/y/z`` [nT] (IGRF-14 in body axes, without the magnetometer's noise).
    Beacons in eclipse are left out: the sensor sees no Sun there.

    Parameters
    ----------
    truth : Dataset ``data/bugsat1/bugsat1_synthetic_truth.nc``

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    lit = ~truth["beacon_eclipse"].values
    t = truth["beacon_rtc_s"].values[lit]
    sun = truth["beacon_sun_body"].values[lit]
    mag_nT = truth["beacon_mag_body"].values[lit] * 100.0  # 1 mG = 100 nT
    return pd.DataFrame(
        {
            "time_utc": [_iso(float(x)) for x in t],
            **{f"sun_{a}": sun[:, j] for j, a in enumerate("xyz")},
            **{f"mag_{a}": mag_nT[:, j] for j, a in enumerate("xyz")},
        }
    )


def compare_with_truth(result, truth):
    """Errors of a reconstruction against the synthetic truth, per interval.

    Observables only where the Sun-only fit cannot see more: the Sun in body
    axes at t0 and the angle epsilon between K (angular momentum) and the Sun;
    the body rate at t0 (for the constant-omega model also against the true
    interval-mean rate); mu; the full attitude at t0 once the magnetometer has
    fixed the rotation about the Sun line.

    Parameters
    ----------
    result : Dataset from :func:`aocs_lib.telemetry.reconstruct` on the synthetic set
        (frames, or the truth written as a table)
    truth : Dataset ``data/bugsat1/bugsat1_synthetic_truth.nc``

    Returns
    -------
    list of dict, one per interval of ``result``
    """
    from aocs_lib.telemetry.attitude import angle_between_dcms

    rows = []
    for i in range(result.sizes["interval"]):
        # the truth interval is the one whose start matches (results number from 1)
        dt_start = np.abs(
            (truth["start"].values - result["start"].values[i]) / np.timedelta64(1, "s")
        )
        k = int(np.argmin(dt_start))
        if dt_start[k] > 1.0:
            raise ValueError(
                f"result interval starting {result['start'].values[i]} is not in the truth file"
            )
        t0 = result["t0"].values[i].astype("datetime64[us]").astype(_dt.datetime)
        t0 = t0.replace(tzinfo=_dt.timezone.utc)
        A, w = truth_state_at(truth, int(k), [t0])
        sun_I = result["sun_inertial_t0"].values[i]
        sb_true = A[0] @ sun_I
        inertia = truth["inertia"].values[k]
        h_I = A[0].T @ (inertia * w[0])
        eps_true = np.degrees(np.arccos(np.clip(h_I @ sun_I / np.linalg.norm(h_I), -1, 1)))
        # true interval-mean body rate (what the constant-omega model can return)
        sel = truth["beacon_interval"].values == k
        w_mean = truth["beacon_omega"].values[sel].mean(axis=0)
        sb_fit = result["sun_body_t0"].values[i]
        row = {
            "interval": int(k + 1),
            "omega_true": np.degrees(w[0]),
            "omega_err": result["omega"].values[i] - np.degrees(w[0]),
            "omega_z": (result["omega"].values[i] - np.degrees(w[0]))
            / result["omega_sigma"].values[i],
            "omega_mean_true": w_mean,
            "omega_err_vs_mean": result["omega"].values[i] - w_mean,
            "sun_body_err_deg": float(np.degrees(np.arccos(np.clip(sb_fit @ sb_true, -1, 1)))),
            "epsilon_true": float(eps_true),
            "epsilon_err": float(result["epsilon"].values[i] - eps_true),
            "mu_true": float(truth["mu"].values[k]),
            "p2_reachable_true": bool(truth["p2_reachable"].values[k]),
        }
        if "mu" in result:
            row["mu_err"] = float(result["mu"].values[i] - truth["mu"].values[k])
        A_full = result["A_BI_t0_full"].values[i]
        if np.all(np.isfinite(A_full)):
            row["attitude_err_full_deg"] = float(np.degrees(angle_between_dcms(A_full, A[0])))
        rows.append(row)
    return rows


def write_dataset(directory=None, seed=20220110, *, intervals):
    """Write the synthetic set of ``intervals`` (see :func:`generate`): JSON page, CSV
    export, TLE history, truth, file list.

    ``directory`` defaults to the shipped ``data/bugsat1`` (:func:`aocs_lib.io.data_path`;
    made with P2's intervals by ``python -m aocs_lib synthetic``).
    """
    from aocs_lib.io import data_path
    from aocs_lib.telemetry.tle import read_tles

    d = data_path("bugsat1") if directory is None else Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    records, truth, tles = generate(seed, intervals=intervals)
    page = {"next": None, "previous": None, "results": records}
    atomic_write_text(d / "bugsat1_synthetic_frames.json", json.dumps(page, indent=1) + "\n")
    lines = []
    for r in records:
        t = r["timestamp"][:19].replace("T", " ")
        lines.append(f"{t}|{r['frame']}|{r['observation_id']}|{r['observer']}")
    atomic_write_text(d / "bugsat1_synthetic_frames.csv", "\n".join(lines) + "\n")
    tle_text = "\n".join(f"{n}\n{a}\n{b}" for n, a, b in tles) + "\n"
    atomic_write_text(d / "bugsat1_synthetic_tle.txt", tle_text)
    read_tles(d / "bugsat1_synthetic_tle.txt")  # the shipped file must validate
    write_netcdf(truth, d / "bugsat1_synthetic_truth.nc")
    return d


# keep attitude_p2 importable from here for the notebook's teaching cells
_ = (attitude_p2, utc_datetimes)
