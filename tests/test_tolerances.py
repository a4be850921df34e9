"""Each tolerance of ``tests/conftest.py`` is the right size (issue 19): inputs moved by a
few ulps (rounding-size, what another CPU's kernels do to them) move the result by less
than the tolerance; a change of 1e-6 relative in an input moves it by more, so a
comparison to the tolerance still sees a physical change. Quick sizes, seconds each.

The third rounding-size perturbation, another BLAS thread count, is not set from a test
(OpenBLAS reads it once, when it is loaded, and the suite leaves it as it finds it);
measured by hand: the design, BugSat-1 and synthetic-set quantities of the regression
tests are bit-identical with ``OPENBLAS_NUM_THREADS`` 1 and 2 (small matrices, which
OpenBLAS does not split).
"""

import numpy as np
import pandas as pd
import pytest
from conftest import (
    FIT_RTOL,
    KERNEL_RTOL,
    LINALG_RTOL,
    TRUTH_RTOL,
    assert_close_to_stored,
    assert_same_choice,
    assert_same_discrete,
    decision_margin,
    max_rel_diff,
)

#: a few ulps: x (1 +- 4 eps) is x moved by 4 to 8 of its ulps
ULPS = 4 * np.finfo(float).eps
#: a change of an input that is physics, not rounding
PHYSICAL = 1e-6


def _moved(x, rel, seed=0):
    """``x`` with each element moved by ``rel`` relative, up or down at random."""
    x = np.asarray(x, dtype=float)
    return x * (1.0 + rel * np.random.default_rng(seed).choice([-1.0, 1.0], x.shape))


def _check(name, moved_by, rtol):
    """``moved_by``: {perturbation: largest relative move of the result}."""
    print(f"{name}: " + ", ".join(f"{k} -> {v:.2g}" for k, v in moved_by.items()))
    assert moved_by["ulps"] < rtol, f"{name}: a few ulps moved it {moved_by['ulps']:.3g}"
    assert moved_by["1e-6"] > rtol, f"{name}: 1e-6 moved it only {moved_by['1e-6']:.3g}"


def test_kernel_rtol(tiny):
    """psi of a few members whose inputs (inertia errors, misalignments, density) move."""
    from aocs_lib.sim.simulate import simulate
    from aocs_lib.space import ParameterSpace

    members = ParameterSpace.default().sample(6, seed=11)
    base = simulate(tiny, members)

    def psi_moved(rel):
        m = pd.DataFrame({c: _moved(members[c], rel) for c in members})
        ds = simulate(tiny, m)
        assert np.array_equal(ds.status.values, base.status.values)
        return max_rel_diff(ds.psi.values, base.psi.values)

    _check("kernel psi", {"ulps": psi_moved(ULPS), "1e-6": psi_moved(PHYSICAL)}, KERNEL_RTOL)


def test_linalg_rtol():
    """The design objective Phi (P1 eq. 16) of the designed reference, its coefficients
    or the spacecraft's inertia moved."""
    from aocs_lib.sim.reference_torque import reference_objective
    from aocs_lib.sim.scenario import load_scenario

    scn = load_scenario("drobysheva2025", variant="beyond_p1")
    c = np.array(scn.reference_coeffs_deg)
    base = reference_objective(c[None], scn, 721, 1.0)

    def phi_moved(rel):
        by_coeffs = reference_objective(_moved(c, rel)[None], scn, 721, 1.0)
        inertia = tuple(_moved(scn.inertia_kg_m2, rel, seed=1))
        by_inertia = reference_objective(c[None], scn.replace(inertia_kg_m2=inertia), 721, 1.0)
        return max(max_rel_diff(by_coeffs, base), max_rel_diff(by_inertia, base))

    _check("design Phi", {"ulps": phi_moved(ULPS), "1e-6": phi_moved(PHYSICAL)}, LINALG_RTOL)


#: the fit results the regression tests compare (tests/test_regression_main.py, bugsat;
#: tests/test_notebooks.py, bugsat1.nc)
FIT_QUANTITIES = ("omega", "omega_sigma", "psi", "alpha", "sigma_J", "delta_S", "alpha_k",
                  "precession_rate", "epsilon", "mu_p2_formula", "mu_precession", "mu",
                  "mu_sigma", "kappa")


@pytest.mark.parametrize("model", ["constant_omega", "euler"])
def test_fit_rtol(model):
    """The BugSat-1 fit of test_regression_main's interval, the measured Sun vectors
    moved. The Euler model (solve_ivp inside a finite-difference Jacobian) is the one
    that amplifies rounding most: only its few-ulps run is needed to size the tolerance,
    the 1e-6 run of the constant-omega model shows a change is seen."""
    from aocs_lib.telemetry.reconstruct import default_data_paths, read_telemetry, reconstruct

    frames, tles, _ = default_data_paths()
    tel = read_telemetry(frames)
    interval = [("2022-02-05T07:45:00Z", 6550.0)]
    base = reconstruct(tel, tles, interval, model=model, seed=0, profile="quick")

    def fit_moved(rel):
        t = tel.copy()
        t["sun_body"] = t["sun_body"].copy(data=_moved(tel["sun_body"].values, rel, seed=1))
        ds = reconstruct(t, tles, interval, model=model, seed=0, profile="quick")
        return max(
            max_rel_diff(ds[q].values, base[q].values,
                         # zero but for rounding under constant omega: mu's scale, 1
                         scale=1.0 if model == "constant_omega" and q.startswith("mu") else None)
            for q in FIT_QUANTITIES if q in base
        )

    moved = {"ulps": fit_moved(ULPS)}
    if model == "constant_omega":
        moved["1e-6"] = fit_moved(PHYSICAL)
        _check(f"fit {model}", moved, FIT_RTOL)
    else:
        print(f"fit {model}: ulps -> {moved['ulps']:.2g}")
        assert moved["ulps"] < FIT_RTOL, f"a few ulps moved the Euler fit {moved['ulps']:.3g}"


def test_truth_rtol():
    """The synthetic set's truth, the spin rates it is made with moved: its floats by
    less than the tolerance for a few ulps, by more for 1e-6; its frames (integers) not
    at all for a few ulps."""
    from aocs_lib.papers import p2
    from aocs_lib.telemetry.synthetic import TRUTH_DEFAULTS, generate

    records, truth, tles = generate(intervals=p2.INTERVALS)
    floats = [v for v in truth.data_vars if truth[v].dtype.kind == "f"]

    def truth_moved(rel):
        config = {"omega_y_deg_s": tuple(_moved(TRUTH_DEFAULTS["omega_y_deg_s"], rel))}
        r, t, tl = generate(config=config, intervals=p2.INTERVALS)
        if rel == ULPS:
            assert r == records and tl == tles, "a few ulps changed the frames"
        return max(max_rel_diff(t[v].values, truth[v].values) for v in floats)

    _check("synthetic truth", {"ulps": truth_moved(ULPS), "1e-6": truth_moved(PHYSICAL)},
           TRUTH_RTOL)


# ------------------------------------------------------------------- the helpers themselves
def test_helpers_accept_rounding_and_refuse_more():
    want = np.array([10.0, -2.0, np.nan])
    assert_close_to_stored("x", want * (1 + 1e-12), want, 1e-9)  # 1e-11 of the scale 10
    with pytest.raises(AssertionError, match="differs from the stored values"):
        assert_close_to_stored("x", want + [0.0, 1e-7, 0.0], want, 1e-9)
    with pytest.raises(AssertionError, match="NaN pattern"):
        assert_close_to_stored("x", np.array([10.0, -2.0, 0.0]), want, 1e-9)
    # zero but for rounding: compared on a stated scale
    assert_close_to_stored("mu", 4e-13, 1e-12, 1e-9, scale=1.0)
    # the worst of three: a tie within the tolerance may go either way, a gap may not
    psi = np.array([5.0, 7.0, 7.0 + 1e-12])
    assert_same_choice("worst", 1, 2, psi, 1e-9)
    with pytest.raises(AssertionError, match="not a rounding tie"):
        assert_same_choice("worst", 0, 2, psi, 1e-9)


def test_decision_margin_finds_the_closest_comparison_of_a_swarm():
    # particle 0 improves on itself by 1e-12 relative in iteration 1: that decision
    # (improved = f < p_val) is the one rounding could flip
    values = np.array([[1.0, 2.0, 4.0], [1.0 - 1e-12, 3.0, 0.5]])
    assert decision_margin(values) == pytest.approx(1e-12, rel=1e-3)
    # the initial best: a near-tie of the two smallest matters when minimising only
    first = np.array([[1.0, 1.0 + 1e-12, 5.0]])
    assert decision_margin(first) < 1e-11 and decision_margin(first, sign=-1.0) > 0.5
    # the same value again (a particle on a wall) compares equal everywhere: no margin
    assert decision_margin(np.array([[1.0, 2.0], [1.0, 2.0]])) == 0.5


def test_exact_comparison_is_only_for_discrete_data():
    # counts (also as a table's floats), flags and NaN compare exactly ...
    assert_same_discrete("counts", np.array([3.0, np.nan, 0.0]), np.array([3.0, np.nan, 0.0]))
    assert_same_discrete("flags", np.array([True, False]), np.array([True, False]))
    with pytest.raises(AssertionError, match="1 entries differ"):
        assert_same_discrete("counts", np.array([3, 4]), np.array([3, 5]))
    # ... a float that is not a whole number never does: it needs a tolerance
    with pytest.raises(AssertionError, match="compare them to a tolerance"):
        assert_same_discrete("psi", np.array([1.5]), np.array([1.5]))
