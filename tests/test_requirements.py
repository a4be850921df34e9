"""Pointing requirements: the declaration and its checks (each bad key named), the
confidence bounds against their closed forms and a textbook value, the verdicts on
constructed ensembles (surely met, surely not met, undecided at a small n and decided
at the n the verdict says would decide it), the time interpretations from histograms,
the corners that violate a requirement and the drivers of its response."""

import json
import math
import re

import numpy as np
import pytest
import xarray as xr
from conftest import KERNEL_RTOL

from aocs_lib.methods import requirements as rq
from aocs_lib.methods import statistics
from aocs_lib.sim.requirement import ANGLES, Requirement, parse_requirements
from aocs_lib.sim.scenario import Scenario, load_scenario
from aocs_lib.space import ParameterSpace

#: the keys every scenario states, for a file of one's own
SPACECRAFT = (
    'altitude_km = 500.0\ninclination_deg = 97.4\nraan_deg = 0.0\n'
    'inertia_kg_m2 = [0.14, 0.125, 0.09]\nsize_m = [0.1, 0.2, 0.3]\n'
    'com_offset_m = [0.0, 0.0, 0.0]\ndipole_limit_A_m2 = 1.0\ndensity_kg_m3 = 4e-13\n'
)
GOOD = {"angle": "psi", "bound_deg": 20.0, "probability": 0.9,
        "interpretation": "ensemble", "confidence": 0.9}


def _members(psi, status=None, alpha=None):
    """A members Dataset as the simulator writes it (psi and its per-axis parts [deg])."""
    psi = np.asarray(psi, dtype=float)
    n = psi.size
    ds = xr.Dataset({
        "psi": ("member", psi, {"units": "deg"}),
        "psi_alpha": ("member", psi if alpha is None else np.asarray(alpha, float)),
        "psi_beta": ("member", 0.5 * psi),
        "psi_gamma": ("member", 0.25 * psi),
        "status": ("member", np.zeros(n, int) if status is None else np.asarray(status)),
    }, coords={"member": np.arange(n)})
    return ds


def _toml(table: dict) -> str:
    return "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in table.items())


def _with_fraction(n, k, bound=20.0):
    """``n`` members of which ``k`` stay within ``bound`` (the rest 1 deg above it)."""
    return _members(np.r_[np.full(k, bound - 5.0), np.full(n - k, bound + 1.0)])


# ----------------------------------------------------------------- declaration, checks
def test_a_requirement_reads_from_toml_and_changes_no_run(tmp_path):
    toml = tmp_path / "sat.toml"
    base = load_scenario("cubesat3u")
    assert [r.name for r in base.requirements] == ["pointing", "pointing_time"]
    bare = base.replace(requirements=())
    assert bare.digest() == base.digest()  # the runs are the same: a new requirement reuses them
    assert bare.design_key() == base.design_key()
    assert load_scenario("drobysheva2025").requirements == ()  # P1 states none
    toml.write_text(SPACECRAFT + f"\n[requirements.pointing]\n{_toml(GOOD)}\n")
    scn = load_scenario(toml)
    assert scn.requirements == (Requirement(name="pointing", **GOOD),)
    assert Scenario(**json.loads(scn.to_json())).requirements == scn.requirements


@pytest.mark.parametrize(("change", "message"), [
    ({"probability": 1.2}, "requirements.p.probability = 1.2; expected 0 < probability < 1"),
    ({"probability": 0.0}, "requirements.p.probability = 0; expected 0 < probability < 1"),
    ({"confidence": 1.0}, "requirements.p.confidence = 1; expected 0 < confidence < 1"),
    ({"interpretation": "worst"}, "requirements.p.interpretation = 'worst'; expected one of"),
    ({"angle": "roll"}, "requirements.p.angle = 'roll'; expected one of ['psi', 'alpha'"),
    ({"angle": "beta", "interpretation": "temporal"}, "requirements.p.angle = 'beta' with "
     "interpretation = 'temporal': the workbench keeps each member's time histogram of psi"),
    ({"bound_deg": 0.0}, "requirements.p.bound_deg = 0; expected 0 < bound <= 180"),
    ({"bound_deg": -3.0}, "requirements.p.bound_deg = -3; expected 0 < bound <= 180"),
    ({"bound_deg": "20"}, "requirements.p.bound_deg = '20'; expected a finite number"),
    ({"margin": 1.0}, "requirements.p: unknown key(s) ['margin']"),
    ({"coverage": 0.5}, "requirements.p.coverage = 0.5: only a temporal requirement"),
    ({"interpretation": "temporal", "coverage": 1.5},
     "requirements.p.coverage = 1.5; expected 0 < coverage < 1"),
])
def test_bad_requirement_is_refused_naming_the_key(change, message, tmp_path):
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_requirements({"p": {**GOOD, **change}})
    toml = tmp_path / "bad.toml"  # and from a file, which the message names too
    toml.write_text(SPACECRAFT + f"\n[requirements.p]\n{_toml({**GOOD, **change})}\n")
    with pytest.raises(ValueError, match=re.escape(f"{toml.name}: {message}")):
        load_scenario(toml)


def test_a_missing_key_is_named_with_what_it_holds():
    with pytest.raises(ValueError, match=r"requirements.p: missing key\(s\) \['confidence'\]"):
        parse_requirements({"p": {k: v for k, v in GOOD.items() if k != "confidence"}})
    with pytest.raises(ValueError, match="expected a table"):
        load_scenario("cubesat3u").replace(requirements={"p": 0.9})


def test_every_angle_a_requirement_may_bound_is_a_variable_the_simulator_writes(tiny):
    from aocs_lib.sim.simulate import simulate

    ds = simulate(tiny, ParameterSpace.default().nominal())
    assert set(ANGLES.values()) <= set(ds.data_vars)
    assert np.allclose(ds["psi"], np.maximum.reduce([ds[ANGLES[a]] for a in
                                                     ("alpha", "beta", "gamma")]))


# ----------------------------------------------------------------- confidence bounds
def test_clopper_pearson_against_the_textbook_interval():
    # 5 of 20: the exact two-sided 95 % interval (0.0866, 0.4910), e.g. R's binom.test
    lo, hi = rq.clopper_pearson(5, 20, 0.975)
    assert lo == pytest.approx(0.086571, abs=5e-6)
    assert hi == pytest.approx(0.491046, abs=5e-6)


@pytest.mark.parametrize(("n", "c"), [(10, 0.95), (59, 0.95), (300, 0.9)])
def test_clopper_pearson_at_no_failure_and_no_success_is_closed_form(n, c):
    # k = n: lower = (1 - c)^(1/n) (Wilks' first order); k = 0: upper = 1 - (1 - c)^(1/n)
    assert rq.clopper_pearson(n, n, c)[0] == pytest.approx((1 - c) ** (1 / n), rel=KERNEL_RTOL)
    assert rq.clopper_pearson(0, n, c)[1] == pytest.approx(1 - (1 - c) ** (1 / n),
                                                           rel=KERNEL_RTOL)
    assert rq.clopper_pearson(n, n, c)[1] == 1.0 and rq.clopper_pearson(0, n, c)[0] == 0.0


def test_hoeffding_is_its_closed_form_and_clipped():
    lo, hi = rq.hoeffding(0.8, 100, 0.9)
    h = math.sqrt(math.log(10.0) / 200.0)
    assert (lo, hi) == pytest.approx((0.8 - h, 0.8 + h), rel=KERNEL_RTOL)
    assert rq.hoeffding(0.99, 10, 0.9)[1] == 1.0


@pytest.mark.parametrize("bad", [(3, 2, 0.9), (1, 0, 0.9), (1, 4, 1.0), (1, 4, 0.0)])
def test_bounds_refuse_impossible_counts_and_confidences(bad):
    with pytest.raises(ValueError):
        rq.clopper_pearson(*bad)


# ----------------------------------------------------------------- verdicts
def test_a_requirement_surely_met():
    req = Requirement(name="p", **GOOD)
    v = rq.judge([req], _members(np.linspace(1.0, 15.0, 500))).isel(requirement=0)
    assert str(v.requirement_verdict.values) == "met" and int(v.requirement_n_more) == 0
    assert float(v.requirement_estimate) == 1.0
    assert float(v.requirement_lower) == pytest.approx(0.1 ** (1 / 500), rel=KERNEL_RTOL)
    assert float(v.requirement_margin_deg) == pytest.approx(5.0, rel=KERNEL_RTOL)


def test_a_requirement_surely_not_met_and_a_diverged_member_counts_against_it():
    req = Requirement(name="p", **GOOD)
    psi = np.r_[np.full(50, 10.0), np.full(450, 25.0)]
    status = np.zeros(500, int)
    status[0] = 1  # diverged: its psi of 10 deg does not count as meeting the bound
    v = rq.judge([req], _members(psi, status)).isel(requirement=0)
    assert str(v.requirement_verdict.values) == "not met"
    assert float(v.requirement_estimate) == pytest.approx(49 / 500, rel=KERNEL_RTOL)
    assert int(v.requirement_n_unfinished) == 1 and int(v.requirement_n_violating) == 451
    assert float(v.requirement_margin_deg) == pytest.approx(-5.0, rel=KERNEL_RTOL)


def test_undecided_at_a_small_n_is_decided_by_the_members_it_names():
    req = Requirement(name="p", **GOOD)  # target 0.9 at 90 % confidence
    small = rq.judge([req], _with_fraction(20, 19)).isel(requirement=0)  # 0.95 of 20
    assert str(small.requirement_verdict.values) == "undecided"
    more = int(small.requirement_n_more)
    assert more > 0
    N = 20 + more
    # minimal: one member fewer does not clear the target, N does (same fraction 0.95)
    assert rq.clopper_pearson(0.95 * (N - 1), N - 1, 0.9)[0] < 0.9
    assert rq.clopper_pearson(0.95 * N, N, 0.9)[0] >= 0.9
    # an ensemble of that size (rounded up to a whole count of 19 in 20) is decided: met
    big_n = 20 * math.ceil(N / 20)
    big = rq.judge([req], _with_fraction(big_n, big_n * 19 // 20)).isel(requirement=0)
    assert str(big.requirement_verdict.values) == "met"
    # the other side: 0.85 of 20 is undecided, and the named size makes it "not met"
    low = rq.judge([req], _with_fraction(20, 17)).isel(requirement=0)
    assert str(low.requirement_verdict.values) == "undecided"
    N = 20 + int(low.requirement_n_more)
    big_n = 20 * math.ceil(N / 20)
    big = rq.judge([req], _with_fraction(big_n, big_n * 17 // 20)).isel(requirement=0)
    assert str(big.requirement_verdict.values) == "not met"


def test_an_estimate_on_the_target_is_decided_by_no_number_of_members():
    assert rq.members_to_decide(0.9, 100, 0.9, 0.9) is None
    req = Requirement(name="p", **GOOD)
    v = rq.judge([req], _with_fraction(10, 9)).isel(requirement=0)
    assert str(v.requirement_verdict.values) == "undecided" and int(v.requirement_n_more) == -1


def test_hoeffding_members_to_decide_is_its_closed_form():
    n = rq.members_to_decide(0.95, 50, 0.9, 0.9, "hoeffding")
    assert 50 + n == math.ceil(math.log(10.0) / (2 * 0.05**2))


def test_a_per_axis_requirement_reads_its_own_angle():
    req = Requirement(name="a", **{**GOOD, "angle": "alpha", "bound_deg": 5.0})
    psi = np.full(100, 30.0)
    v = rq.judge([req], _members(psi, alpha=np.full(100, 2.0))).isel(requirement=0)
    assert str(v.requirement_verdict.values) == "met"  # alpha within 5 deg while psi is not
    assert float(v.requirement_worst_deg) == 2.0


# ----------------------------------------------------------------- time interpretations
def _histograms(fractions_within, bound=20.0, n_samples=200, width=0.5):
    """Per member: ``round(f n)`` samples at 1 deg, the rest 1 deg above the bound."""
    bins = np.arange(0.0, 180.0, width)
    h = np.zeros((len(fractions_within), bins.size), np.int64)
    for i, f in enumerate(fractions_within):
        k = int(round(f * n_samples))
        h[i, np.searchsorted(bins, 1.0)] = k
        h[i, np.searchsorted(bins, bound + 1.0)] = n_samples - k
    return xr.DataArray(h, dims=("member", "angle_bin"), coords={"angle_bin": bins},
                        attrs={"angle_histogram_samples": n_samples})


def test_mixed_is_the_mean_time_fraction_bounded_by_hoeffding():
    f = np.r_[np.full(300, 0.99), np.full(100, 0.9)]
    ds = _members(np.full(f.size, 21.0)).assign(angle_histogram=_histograms(f))
    req = Requirement(name="m", **{**GOOD, "interpretation": "mixed"})
    v = rq.judge([req], ds).isel(requirement=0)
    mean = f.mean()
    assert float(v.requirement_estimate) == pytest.approx(mean, rel=KERNEL_RTOL)
    assert float(v.requirement_lower) == pytest.approx(
        mean - math.sqrt(math.log(10.0) / (2 * f.size)), rel=KERNEL_RTOL)
    assert str(v.requirement_verdict.values) == "met"  # 0.9675 - 0.054 >= 0.9
    assert np.allclose(rq.violation(req, ds), 1 - f)


def test_temporal_counts_members_keeping_the_time_fraction_against_the_coverage():
    f = np.r_[np.full(90, 0.97), np.full(10, 0.5)]
    ds = _members(np.full(f.size, 21.0)).assign(angle_histogram=_histograms(f))
    req = Requirement(name="t", **{**GOOD, "interpretation": "temporal",
                                   "probability": 0.95, "coverage": 0.8})
    v = rq.judge([req], ds).isel(requirement=0)
    assert float(v.requirement_estimate) == pytest.approx(0.9, rel=KERNEL_RTOL)
    assert float(v.requirement_target) == 0.8
    assert float(v.requirement_lower) == pytest.approx(
        rq.clopper_pearson(90, 100, 0.9)[0], rel=KERNEL_RTOL)
    assert str(v.requirement_verdict.values) == "met"
    assert Requirement(name="t", **{**GOOD, "interpretation": "temporal"}).coverage == 0.9


def test_a_bound_inside_a_bin_is_read_at_the_edge_below():
    f = np.full(10, 1.0)  # every sample at 1 deg: within 1.2 deg, read at the 1.0 deg edge
    ds = _members(np.full(10, 1.0)).assign(angle_histogram=_histograms(f, bound=20.0))
    frac, edge = rq.time_fractions(ds["angle_histogram"], 1.2)
    assert edge == 1.0 and np.all(frac == 0.0)  # the 1.0-1.5 bin may lie above 1.2: not counted
    frac, edge = rq.time_fractions(ds["angle_histogram"], 1.5)
    assert edge == 1.5 and np.all(frac == 1.0)


# ----------------------------------------------------------------- corners, drivers
def test_corners_violating_and_the_main_effect_on_the_indicator():
    # a 2^2 factorial in drho and dJ11: psi exceeds 20 deg only at drho's upper bound
    drho = np.array([0.5, 0.5, 2.0, 2.0])
    dj = np.array([-0.03, 0.03, -0.03, 0.03])
    corners = _members(np.array([10.0, 12.0, 25.0, 27.0])).rename(member="corner")
    corners = corners.assign(drho=("corner", drho), dJ11=("corner", dj))
    out = rq.corner_answers([Requirement(name="p", **GOOD)], corners)
    assert out.requirement_violated.values.tolist() == [[0, 0, 1, 1]]
    assert int(out.requirement_n_violating_corners[0]) == 2
    eff = out.requirement_corner_main_effect.sel(requirement="p").to_series()
    assert eff["drho"] == 1.0 and eff["dJ11"] == 0.0


def test_sobol_indices_of_a_response_come_from_the_same_runs():
    space = ParameterSpace.default()
    names = list(space.free_names)
    calls = []

    def func(df):  # psi depends on drho and dJ11; the indicator on drho alone
        calls.append(len(df))
        psi = 10 * df["drho"].to_numpy() + df["dJ11"].to_numpy()
        return np.vstack([psi, (df["drho"].to_numpy() > 1.0).astype(float),
                          np.zeros(len(df))])

    ds = statistics.sobol_indices(func, space, 256, seed=1, responses=("viol", "never"))
    assert sum(calls) == 256 * (len(names) + 2)  # no run more than for psi alone
    total = ds.response_total_order.sel(response="viol").to_series()
    assert total["drho"] == pytest.approx(1.0, abs=0.1)
    assert total.drop("drho").abs().max() < 0.05
    assert ds.response_total_order.sel(response="never").isnull().all()  # nothing varies


# ----------------------------------------------------------------- in the studies
def test_the_studies_answer_the_scenarios_requirements(tiny):
    from aocs_lib.profiles import EnsembleSizes
    from aocs_lib.studies.corners import corner_sweep
    from aocs_lib.studies.ensembles import ensembles

    reqs = {"loose": {**GOOD, "bound_deg": 170.0},
            "tight": {**GOOD, "angle": "gamma", "bound_deg": 1e-3},
            "time": {**GOOD, "interpretation": "mixed", "bound_deg": 1.0}}
    scn = tiny.replace(requirements=reqs)
    summary, _ = ensembles(scn, sizes=EnsembleSizes(n=24, n_timeseries=0, sobol_n=4),
                           seed=3, progress=False)
    verdict = summary.requirement_verdict.sel(case="all").to_series()
    assert verdict["loose"] == "met" and verdict["tight"] == "not met"
    assert summary.requirement_sobol_total_order.dims == ("requirement", "parameter")
    space = ParameterSpace.default().fix(dJ11=0.0, dJ22=0.0, dJ33=0.0, dphi1_deg=0.0,
                                         dphi2_deg=0.0)
    corners = corner_sweep(scn, space)
    assert corners.requirement_violated.sizes == {"requirement": 3, "corner": 4}
    assert corners.requirement_n_violating_corners.sel(requirement="tight") == 4
    for ds in (summary, corners):
        for k in [v for v in ds.variables if str(v).startswith("requirement")]:
            assert "units" in ds[k].attrs and "long_name" in ds[k].attrs, k
