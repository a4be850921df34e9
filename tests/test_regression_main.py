"""Regression against stored values of main at 999be83 (before the layout of issue 10).

Every case below calls the library the way the notebooks do and compares the numbers with
``tests/data/regression_main.json``, which was written by running this very module on
that commit (``python tests/test_regression_main.py --write``), at the 2 s step of that
commit's scenario (:data:`STORED_STEP_S`, pinned here, whatever the shipped file says).

How each quantity is compared (:data:`RULES`, tolerances of ``tests/conftest.py``)
-----------------------------------------------------------------------------------
The stored values were made on another CPU, and two things moved them since:

* the kernel of issue 14 / issue 11: the right-hand side evaluates the attitude of an RK4
  stage as the rotation of ``q/|q|`` (``A(q)/|q|^2``, issue 11 item 6; before, ``A(q)``
  of the non-unit stage quaternion, off by ``O((h |w|)^2) ~ 1e-6`` in its length). Every
  number the kernel computes moved by that alone: at most 1.4e-11 deg in psi
  (simulate.init) and 4e-11 relative anywhere (design.floquet.abs 3.6e-11, Sobol'
  indices 1.7e-12). psi is now watched without asin/atan2, from the same samples. The
  kernel's numbers are compared to ``KERNEL_RTOL`` (1e-9) of each quantity's largest
  magnitude;
* the CPU: NumPy's SIMD loops and OpenBLAS's kernels round differently on another CPU
  (on an AMD EPYC the design's Phi moved 2.8e-14, the BugSat-1 fits up to 2.4e-10), so
  what the kernel does not compute is compared to a tolerance too: the design's Phi and
  reference angles to ``LINALG_RTOL``, the BugSat-1 fits to ``FIT_RTOL``.

Only discrete results are compared exactly (:func:`conftest.assert_same_discrete`):
statuses, the time coordinate, the ECSS fractions (all 1). What discrete decisions made
of floats is compared to the tolerance of the floats that decided it: the histogram
fractions and Wilks' quantile (a member's psi) to ``KERNEL_RTOL``, the positions the
swarms found to ``KERNEL_RTOL`` (PSO worst case) and ``LINALG_RTOL`` (reference
coefficients, gains); another decision would move each by far more than that. That
they took the same decisions on another CPU rests on their being robust, which
:func:`test_stored_discrete_results_are_robust` asserts on the stored values: every
decision the swarms took compared values further apart than the tolerance, no member's
psi lies within it of a bin edge or an ECSS level. The worst
corner / member of P1's tables 3 and 4 is compared by :func:`conftest.assert_same_choice`
(if the top two are within the tolerance, either is accepted); the tables' other rows
each to the tolerance of their own scale (:func:`_check_table`).

One history changed by design: a gain pair whose members now lose tracking (status 2)
scores ``DIVERGED_PENALTY`` instead of ``1 + min(|lambda|, 100)``, so the gain swarm
moves differently from there (:func:`_check_gain_values`); the gains it returns are
unchanged. And one name moved: main's ECSS interpretations came from the time-series
members, which are now ``ecss_series_*`` (:data:`_NEW_NAME`); ``ecss_*`` cover the whole
ensemble.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import (
    FIT_RTOL,
    KERNEL_RTOL,
    LINALG_RTOL,
    assert_close_to_stored,
    assert_same_choice,
    assert_same_discrete,
    decision_margin,
)

DATA = Path(__file__).resolve().parent / "data" / "regression_main.json"

#: the integration step [s] main 999be83's values were made at (its scenario's)
STORED_STEP_S = 2.0


def _scenario(**changes):
    from aocs_lib.sim.scenario import load_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # main 999be83's scenario is today's variant beyond_p1 (IGRF truth, tuned gains, ...)
        return load_scenario(
            "drobysheva2025", variant="beyond_p1", **({"step_s": STORED_STEP_S} | changes)
        )


def _members():
    from aocs_lib.space import ParameterSpace

    space = ParameterSpace.default()
    p = space.sample(12, seed=11)
    extra = space.corners().iloc[[0, 77, 127]]
    return pd.concat([space.nominal(), p, extra], ignore_index=True)


def _sim_values(ds):
    out = {k: ds[k].values for k in ("psi", "psi_alpha", "psi_beta", "psi_gamma", "status")}
    return out


SIM_VARIANTS = {
    "paper": {},
    "dipole_truth": {"truth_field": "dipole"},
    "per_member_noise": {"noise": "per_member"},
    "ideal_actuator": {"actuator": "ideal"},
    "passive": {"actuator": "none"},
    "clip_weak_torquer": {"saturation": "clip", "dipole_limit_A_m2": 2e-3},
    "scale_weak_torquer": {"dipole_limit_A_m2": 2e-3},
    "measured_design": {"measured_field": "design"},
    "exponential_density": {"density_model": "exponential"},
    "no_j2": {"j2": False},
    "zero_reference": {"reference": "zero", "k_omega_N_m_s": 1e-4, "k_d_N_m": 1e-7},
    "settle": {"settle_s": 1500.0},
}


def case_simulate():
    from aocs_lib.sim.simulate import simulate

    out = {}
    m = _members()
    for name, ch in SIM_VARIANTS.items():
        scn = _scenario(duration_orbits=0.5, **ch)
        ds = simulate(scn, m, return_final=(name == "paper"))
        for k, v in _sim_values(ds).items():
            out[f"{name}.{k}"] = v
        if name == "paper":
            out["paper.q_final"] = ds["q_final"].values
            out["paper.omega_final"] = ds["omega_final"].values
    scn = _scenario(duration_orbits=0.25)
    ds = simulate(scn, m.iloc[:3], timeseries=60.0)
    for k in ("angles", "torque_ideal", "torque_magnetic", "omega_rel"):
        out[f"timeseries.{k}"] = ds[k].values
    out["timeseries.time"] = ds["time"].values
    gains = m.iloc[:4].assign(k_omega=[1e-4, 2e-4, 5e-5, 1e-3], k_d=[1e-7, 5e-8, 1e-6, 1e-5])
    out["gains.psi"] = simulate(_scenario(duration_orbits=0.25), gains)["psi"].values
    init = pd.DataFrame({"init_alpha_deg": [3.0, 0.0], "init_wy": [0.0, 1e-3]})
    out["init.psi"] = simulate(_scenario(duration_orbits=0.25), init)["psi"].values
    return out


def case_corners():
    from aocs_lib.papers import p1
    from aocs_lib.studies.corners import corner_sweep

    c = corner_sweep(_scenario(duration_orbits=1.0), p1.space())
    out = {"psi": c["psi"].values, "status": c["status"].values}
    out["psi_nominal"] = c["psi_nominal"].values
    out["main_effect"] = c["main_effect"].values
    out["table3_ours"] = p1.table3(c)["table3_ours"]  # rows named: _check_table
    c2 = corner_sweep(
        _scenario(duration_orbits=0.5), p1.cases(p1.TABLE3_ANGLE_BOUND_DEG)["six_params"]
    )
    out["p1_effective_six.psi"] = c2["psi"].values
    return out


#: quantities whose main-999be83 meaning lives on under another name: the ECSS
#: interpretations of main came from the time-series members; ``ecss_*`` now cover the
#: whole ensemble (from the per-member histograms) and the former ones are ``ecss_series_*``
_NEW_NAME = {f"ecss_{k}": f"ecss_series_{k}" for k in ("mixed", "ensemble", "temporal_min")}


def case_ensembles():
    from aocs_lib.papers import p1
    from aocs_lib.profiles import EnsembleSizes
    from aocs_lib.studies.ensembles import ensembles

    summary, members = ensembles(
        _scenario(duration_orbits=0.25),
        p1.cases(),
        sizes=EnsembleSizes(n=64, n_timeseries=8, sobol_n=8),
        seed=2025,
        progress=False,
    )
    summary = summary.merge(p1.table4(summary))
    out = {}
    for case in ("six_params", "seven_params"):
        out[f"{case}.psi"] = members[case]["psi"].values
    for k in ("psi_median", "psi_max", "table4_ours", "probability", "ecdf", "ecss_mixed",
              "ecss_ensemble", "ecss_temporal_min", "sobol_first_order", "sobol_total_order",
              "wilks_quantile"):
        out[k] = summary[_NEW_NAME.get(k, k)]
        if not k.startswith("table"):  # a table keeps its row names: _check_table
            out[k] = out[k].values
    out["timeseries.psi"] = members["timeseries"]["psi"].values
    return out


#: main 999be83 listed the member index (always 0) in table 6 as the first row after
#: P1's own; the worst point of a swarm has no member index, so it is no longer a row
TABLE6_DROPPED_ROW = "member"
#: rows of tables 3, 4 and 6 after main 999be83's (issue 19): counts of members lost or
#: flown with too coarse a step, and the worst psi's own step error; not in the stored
#: values, checked on their own by :func:`_check_new_rows`
NEW_TABLE_ROWS = ("n_lost", "n_coarse", "psi_step_error_deg")


def case_pso():
    from aocs_lib.papers import p1
    from aocs_lib.profiles import WorstCaseSizes
    from aocs_lib.studies.worst_case import worst_case

    scn = _scenario(duration_orbits=0.25)
    out = {}
    sizes = WorstCaseSizes({6: 8, 7: 8}, max_iter=4, restarts=2)
    for case, name in (("six", "six_params"), ("seven", "seven_params")):
        r = worst_case(scn, p1.cases()[name], sizes=sizes, seed=3, progress=False)
        out[f"{case}.psi_worst"] = r["psi_worst"].values
        out[f"{case}.x_worst"] = r["x_worst"].values
        out[f"{case}.value"] = r["value"].values
        out[f"{case}.table6_ours"] = p1.table6(r, name)["table6_ours"]
        out[f"{case}.restart_psi_worst"] = r["restart_psi_worst"].values
    return out


def case_design():
    from aocs_lib.sim.floquet import floquet_multipliers
    from aocs_lib.sim.reference_torque import reference_objective
    from aocs_lib.studies import design, nominal

    scn = _scenario()
    ref = design.reference_motion(scn, n_particles=6, max_iter=3, seed=1, n_grid=721)
    out = {"ref.coeffs": ref["reference_coeffs"].values, "ref.phi": ref["phi"].values,
           "ref.value": ref["ref_value"].values}
    out["phi_designed"] = reference_objective(
        np.array(scn.reference_coeffs_deg)[None], scn, 721, 1.0
    )
    fm = floquet_multipliers(scn, scn.k_omega_N_m_s, scn.k_d_N_m)
    out["floquet.abs"] = fm["multiplier_abs"].values
    out["floquet.monodromy"] = fm["monodromy"].values
    g = design.gains(scn, n_particles=4, max_iter=2, seed=2)
    out["gains.k"] = np.array([float(g["k_omega_floquet"]), float(g["k_d_floquet"])])
    out["gains.value"] = g["gain_value"].values
    nom = nominal.nominal_dataset(scn.replace(duration_orbits=0.25), timeseries_s=60.0)
    out["nominal.psi"] = nom["psi"].values
    out["nominal.torque_difference"] = nom["torque_difference"].values
    out["nominal.reference_angles"] = nom["reference_angles"].values
    out["nominal.phi"] = np.array([float(nom["phi"]), float(nom["phi_zero"])])
    return out


def case_bugsat():
    from aocs_lib.telemetry.reconstruct import default_data_paths, reconstruct

    frames, tles, _ = default_data_paths()
    ivs = [("2022-02-05T07:45:00Z", 6550.0)]
    out = {}
    keys = ("omega", "omega_sigma", "psi", "alpha", "sigma_J", "delta_S", "alpha_k",
            "precession_rate", "epsilon", "mu_p2_formula", "mu_precession")
    for model in ("constant_omega", "euler"):
        ds = reconstruct(frames, tles, ivs, model=model, seed=0, profile="quick")
        for k in keys + (("mu", "kappa") if model == "euler" else ()):
            out[f"{model}.{k}"] = ds[k].values
    return out


CASES = {
    "simulate": case_simulate,
    "corners": case_corners,
    "ensembles": case_ensembles,
    "pso": case_pso,
    "design": case_design,
    "bugsat": case_bugsat,
}


def _encode(a):
    a = np.asarray(a)
    if a.dtype.kind == "M":
        return {"dtype": "datetime64[ns]", "data": a.astype("datetime64[ns]").astype(np.int64)
                .tolist()}
    if a.dtype.kind == "c":
        return {"dtype": "complex", "shape": list(a.shape),
                "data": [[float(x.real), float(x.imag)] for x in a.ravel()]}
    return {"dtype": str(a.dtype), "shape": list(a.shape),
            "data": [float.hex(float(x)) for x in a.ravel()]}


def _decode(e):
    if e["dtype"].startswith("datetime64"):
        return np.array(e["data"], dtype=np.int64).astype("datetime64[ns]")
    if e["dtype"] == "complex":
        d = np.array(e["data"], dtype=float)
        return (d[:, 0] + 1j * d[:, 1]).reshape(e["shape"])
    return np.array([float.fromhex(x) for x in e["data"]]).reshape(e["shape"])


def _stored():
    return json.loads(DATA.read_text())


EXACT = "exact"
#: how each quantity is compared with main 999be83's, first match wins: exactly (discrete
#: data only, :func:`conftest.assert_same_discrete`), or to a tolerance of
#: tests/conftest.py relative to its largest stored magnitude (or to :data:`SCALE`).
#: Tables (``*.table*_ours``) row by row: :func:`_check_table`
RULES = (
    # discrete: statuses, the time axis [s], the ECSS fractions (all 1: every sample
    # below every level, by a margin: test_stored_discrete_results_are_robust)
    ("simulate.*.status", EXACT),
    ("simulate.timeseries.time", EXACT),
    ("corners.status", EXACT),
    ("ensembles.ecss_*", EXACT),
    # fractions of members per 0.5 deg bin (k / 32): one member in another bin moves
    # them by 1/32, far above the kernel's tolerance; no member's psi lies within that
    # tolerance of a bin edge (same test). Wilks' quantile is one member's psi
    ("ensembles.probability", KERNEL_RTOL),
    ("ensembles.ecdf", KERNEL_RTOL),
    ("ensembles.wilks_quantile", KERNEL_RTOL),
    # the positions the swarms found: every decision compared values further apart than
    # the tolerance (same test), so a different decision would move them by far more
    # than the rounding of the swarm's own arithmetic that the tolerance allows
    ("pso.*.x_worst", KERNEL_RTOL),
    ("design.ref.coeffs", LINALG_RTOL),
    ("design.gains.k", LINALG_RTOL),
    # NumPy/LAPACK without the kernel: the design objective Phi and the reference angles
    ("design.ref.phi", LINALG_RTOL),
    ("design.ref.value", LINALG_RTOL),
    ("design.phi_designed", LINALG_RTOL),
    ("design.nominal.phi", LINALG_RTOL),
    ("design.nominal.reference_angles", LINALG_RTOL),
    # DE + least squares
    ("bugsat.*", FIT_RTOL),
    # everything else is the kernel's
    ("*", KERNEL_RTOL),
)
#: quantities that are zero but for rounding (constant omega: the precession rate is
#: |omega| exactly, so these estimates of mu are 0), compared on mu's own scale, 1
SCALE = {
    "bugsat.constant_omega.mu_p2_formula": 1.0,
    "bugsat.constant_omega.mu_precession": 1.0,
}
#: rows of P1's tables 3, 4 and 6 that are counts, compared exactly
TABLE_COUNTS = ("n_members", "n_diverged")


def _rule(key: str):
    from fnmatch import fnmatchcase

    return next(r for pat, r in RULES if fnmatchcase(key, pat))


def _check_gain_values(have, want):
    """design.gains.value (iteration, particle): the first iteration scores the same
    pairs; a pair the old kernel found unstable (value > 1) may now be a pair whose
    members lose tracking (DIVERGED_PENALTY). Later iterations follow other personal
    bests and are not compared. The swarm's gains (design.gains.k) are compared to
    LINALG_RTOL: its decisions on today's values are robust."""
    from aocs_lib.studies.design import DIVERGED_PENALTY

    h, w = have[0], want[0]
    lost = (w > 1.0) & (h == DIVERGED_PENALTY)
    assert lost.any(), "expected a runaway gain pair in the first iteration"
    assert_close_to_stored("design.gains.value[0]", h[~lost], w[~lost], KERNEL_RTOL)
    assert decision_margin(have) > KERNEL_RTOL, "gain swarm: a rounding tie"


def _check_table(key, have, want, rows, choice=None):
    """One of P1's tables 3, 4, 6 (``rows``: their names): the worst member's index
    ``member`` by :func:`conftest.assert_same_choice` over ``choice`` (the stored psi of
    the candidates), counts exactly, every other row to ``KERNEL_RTOL`` of its own scale
    (a matrix's rows together): psi is the kernel's, the rest the worst member's inputs
    and the matrices NumPy makes of them. Were the worst member another within the
    tolerance, its inputs are not compared."""
    rows = [str(r) for r in rows]
    assert len(rows) == want.shape[-1], f"{key}: {len(rows)} rows, stored {want.shape[-1]}"
    same_member = True
    if "member" in rows:
        j = rows.index("member")
        assert_same_choice(f"{key}: worst member", have[j], want[j], choice, KERNEL_RTOL)
        same_member = have[j] == want[j]
    groups = {}
    for j, r in enumerate(rows):
        groups.setdefault(r.split("[")[0] + ("[]" if "[" in r else ""), []).append(j)
    for group, idx in groups.items():
        name = f"{key}: {group}"
        if group == "member":
            continue
        if group in TABLE_COUNTS:
            assert_same_discrete(name, have[idx], want[idx])
        elif group == "psi_deg" or same_member:
            assert_close_to_stored(name, have[idx], want[idx], KERNEL_RTOL)


def _check_new_rows(key, have, rows):
    """The rows of a table after main 999be83's: exactly :data:`NEW_TABLE_ROWS` where
    the study counts them; at these healthy 2 s runs no member is lost or too coarse,
    and the worst psi's step error is small (0.01 deg, the scenario's tolerance)."""
    rows = [str(r) for r in rows]
    assert set(rows) <= set(NEW_TABLE_ROWS), f"{key}: unexpected rows {rows}"
    assert "psi_step_error_deg" in rows, f"{key}: no step error row"
    for j, r in enumerate(rows):
        val = np.asarray(have)[..., j]
        if r == "psi_step_error_deg":
            assert np.all((val >= 0) & (val < 0.01)), f"{key}: {r} = {val}"
        else:
            assert np.all(val == 0), f"{key}: {r} = {val}"


def _tables(key, have, want, rows, stored):
    """:func:`_check_table` for each case of ``key`` (table 4 has one per case)."""
    if key.startswith("corners."):
        _check_table(key, have, want, rows, _decode(stored["psi"]))
    elif key.startswith("ensembles."):
        for i, case in enumerate(("six_params", "seven_params")):
            _check_table(f"{key}[{case}]", have[i], want[i], rows,
                         _decode(stored[f"{case}.psi"]))
    else:
        _check_table(key, have, want, rows)


@pytest.mark.parametrize("name", list(CASES))
def test_against_main_999be83(name):
    stored = _stored()["cases"][name]
    got = CASES[name]()
    assert sorted(got) == sorted(stored), f"{name}: quantities differ"
    for k, v in got.items():
        want = _decode(stored[k])
        if k.endswith("table6_ours"):
            from aocs_lib.papers import p1

            case = "six_params" if k.startswith("six") else "seven_params"
            row = len(p1.paper_worst_values(p1.reference()["table6"][case]))
            want = np.delete(want, row)  # TABLE6_DROPPED_ROW, the first row beyond P1's
        have = np.asarray(v)
        if have.dtype.kind == "M":
            have = have.astype("datetime64[ns]")
        else:
            have = have.astype(complex if have.dtype.kind == "c" else float)
        if "table" in k:  # rows added since main 999be83 come last
            assert have.shape[:-1] == want.shape[:-1], f"{name}.{k}: shape {have.shape}"
        else:
            assert have.shape == want.shape, f"{name}.{k}: shape {have.shape} != {want.shape}"
        key = f"{name}.{k}"
        rule = _rule(key)
        if key == "design.gains.value":
            _check_gain_values(have, want)
        elif "table" in k:
            rows = v[v.dims[-1]].values
            n = want.shape[-1]
            _check_new_rows(key, have[..., n:], rows[n:])
            _tables(key, have[..., :n], want, rows[:n], stored)
        elif have.dtype.kind == "M" or rule == EXACT:
            assert_same_discrete(f"{key} (main 999be83's)", have, want)
        else:
            assert_close_to_stored(key, have, want, rule, scale=SCALE.get(key))


def test_stored_discrete_results_are_robust():
    """What test_against_main_999be83 compares as discrete, or as the outcome of
    discrete decisions, lies further than the tolerance from where rounding could change
    it, in the stored values themselves: every decision
    of the swarms (personal and swarm bests, the best restart) compared values further
    apart than the tolerance; no member's psi lies within it of a 0.5 deg histogram edge;
    the time-series members' psi lie below every ECSS level xi (fractions 1, by a margin)."""
    import inspect

    from aocs_lib.studies.ensembles import ensembles

    cases = _stored()["cases"]

    def stored(case, k):
        return _decode(cases[case][k])

    assert decision_margin(stored("design", "ref.value")) > LINALG_RTOL, "reference swarm"
    for c in ("six", "seven"):
        value = stored("pso", f"{c}.value")  # maximised
        assert decision_margin(value, sign=-1.0) > KERNEL_RTOL, f"{c}: worst-case swarm"
        top = np.sort(stored("pso", f"{c}.restart_psi_worst"))
        assert top[-1] - top[-2] > KERNEL_RTOL * top[-1], f"{c}: best restart"
    for c in ("six_params", "seven_params"):
        psi = stored("ensembles", f"{c}.psi")
        edge = 0.5 * np.round(psi / 0.5)
        assert np.nanmin(np.abs(psi - edge)) > KERNEL_RTOL * np.nanmax(psi), f"{c}: a bin edge"
    xi = inspect.signature(ensembles).parameters["xi_deg"].default
    psi = stored("ensembles", "timeseries.psi")
    for k in ("ecss_mixed", "ecss_ensemble", "ecss_temporal_min"):
        assert np.all(stored("ensembles", k) == 1.0), f"{k}: a fraction needs its samples"
    assert min(xi) - psi.max() > KERNEL_RTOL * psi.max(), "an ECSS level"


if __name__ == "__main__" and "--write" in sys.argv:
    import subprocess

    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    cases = {}
    for name, fn in CASES.items():
        print("case", name, flush=True)
        cases[name] = {k: _encode(v) for k, v in fn().items()}
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps({"revision": rev, "cases": cases}, indent=0))
    print("wrote", DATA)
