"""Tests of aocs_lib.methods.pso against analytic optima of standard test functions.

Authorities: the known global minima of the sphere (0 at 0), Rosenbrock (0 at
(1, ..., 1)) and Rastrigin (0 at 0) functions; uniform random search at the
same number of evaluations as a baseline; the convergence condition of P1
ref. [32]. Budgets are P1's (24 particles, 150 iterations) unless stated.
"""

import numpy as np
import pytest
import xarray as xr

from aocs_lib.methods.pso import VELOCITY_CLAMP, PSOResult, Schedule, maximize, minimize


def sphere(x):
    return np.sum(x**2, axis=1)


def rosenbrock(x):
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


def rastrigin(x):
    return 10.0 * x.shape[1] + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


RASTRIGIN_BOX = (-5.12, 5.12)


@pytest.mark.parametrize("seed", range(5))
def test_sphere_7d_below_1e_6_within_24x150(seed):
    result = minimize(sphere, [(-5.0, 5.0)] * 7, seed=seed, tol=0.0)
    assert result.n_simulations <= 24 * 151
    assert result.fun < 1e-6
    np.testing.assert_allclose(result.x, 0.0, atol=1e-3)


@pytest.mark.parametrize("seed", range(5))
def test_rosenbrock_2d_reaches_ones_within_1e_3_within_24x150(seed):
    # tol=0 uses the whole budget: the default tol stops in the flat valley at ~2e-3
    result = minimize(rosenbrock, [(-2.0, 2.0)] * 2, seed=seed, tol=0.0)
    assert result.fun < 1e-6
    np.testing.assert_allclose(result.x, [1.0, 1.0], atol=1e-3)


@pytest.mark.parametrize("seed", range(10))
def test_rastrigin_2d_global_minimum_zero_default_settings(seed):
    # multimodal (~100 local minima in the box): every one of 10 seeds must find 0
    result = minimize(rastrigin, [RASTRIGIN_BOX] * 2, seed=seed)
    assert result.fun < 1e-6
    np.testing.assert_allclose(result.x, 0.0, atol=1e-4)


@pytest.mark.parametrize(
    "name, fun, box",
    [("rastrigin", rastrigin, RASTRIGIN_BOX), ("rosenbrock", rosenbrock, (-2.0, 2.0))],
)
def test_swarm_beats_uniform_random_search_7d_at_equal_evaluations(name, fun, box):
    for seed in range(5):
        result = minimize(fun, [box] * 7, seed=seed, tol=0.0)
        rng = np.random.default_rng(1000 + seed)
        samples = rng.uniform(box[0], box[1], size=(result.n_simulations, 7))
        random_best = fun(samples).min()
        assert result.fun < random_best, f"{name}, seed {seed}"


def test_same_seed_identical_different_seed_differs():
    bounds = [RASTRIGIN_BOX] * 3
    a = minimize(rastrigin, bounds, seed=7, max_iter=30)
    b = minimize(rastrigin, bounds, seed=7, max_iter=30)
    c = minimize(rastrigin, bounds, seed=8, max_iter=30)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nit == b.nit
    xr.testing.assert_identical(a.history, b.history)
    assert not np.array_equal(a.history.position.values, c.history.position.values)


def test_bounds_respected_and_walls_reachable():
    # minimum of sum(x) is at the lower corner: the swarm presses on the walls
    bounds = [(-1.0, 2.0), (0.5, 0.7), (-3e-3, 1e-3)]
    result = minimize(lambda x: np.sum(x, axis=1), bounds, seed=1, max_iter=60)
    pos = result.history.position
    lo = result.history.lower
    hi = result.history.upper
    assert bool(((pos >= lo) & (pos <= hi)).all())
    np.testing.assert_array_equal(result.x, [b[0] for b in bounds])


def test_history_layout_names_and_attrs():
    names = ["dJ11", "dJ22", "drho"]
    bounds = [(-0.05, 0.05), (-0.05, 0.05), (0.75, 1.25)]
    result = minimize(sphere, bounds, seed=3, max_iter=5, tol=0.0, names=names)
    h = result.history
    assert h.position.dims == ("iteration", "particle", "parameter")
    assert h.sizes == {"iteration": 6, "particle": 24, "parameter": 3}
    assert list(h.parameter.values) == names
    assert h.attrs["seed"] == "3" and h.attrs["stop_reason"] == result.stop_reason
    assert np.isnan(h.c_in[0]) and h.c_in[1] == pytest.approx(0.9)
    assert h.c_in[-1] == pytest.approx(0.4) and h.c_soc[-1] == pytest.approx(2.0)
    # best_value is the running minimum of value, and best_position is where it was found
    np.testing.assert_array_equal(
        h.best_value.values, np.minimum.accumulate(h.value.min("particle").values)
    )
    np.testing.assert_allclose(sphere(h.best_position.values), h.best_value.values)
    np.testing.assert_array_equal(result.x, h.best_position[-1])
    assert result.fun == h.best_value[-1]
    assert "history" not in repr(result)


def test_minimize_default_names():
    result = minimize(sphere, [(-1, 1)] * 3, max_iter=2)
    assert list(result.history.parameter.values) == ["x0", "x1", "x2"]


def test_n_simulations_counts_initial_swarm_and_one_call_per_iteration():
    calls = []

    def counted(x):
        calls.append(x.shape)
        return sphere(x)

    result = minimize(counted, [(-1.0, 1.0)] * 4, n_particles=10, max_iter=17, tol=0.0)
    assert result.stop_reason == "max_iter" and result.nit == 17
    assert len(calls) == result.nit + 1
    assert all(shape == (10, 4) for shape in calls)
    assert result.n_simulations == 10 * (result.nit + 1) == result.history.attrs["n_simulations"]


def test_converges_early_on_offset_sphere_and_stop_rule_holds():
    # minimum 1 (not 0) so the relative change |df| / |f| is well defined
    def offset_sphere(x):
        return 1.0 + np.sum((x - 0.3) ** 2, axis=1)

    tol, patience, radius = 1e-4, 10, 0.05
    bounds = [(-5.0, 5.0)] * 3
    result = minimize(offset_sphere, bounds, seed=0, tol=tol, patience=patience, radius=radius)
    assert result.stop_reason == "converged"
    assert result.nit < 150
    assert result.fun == pytest.approx(1.0, abs=1e-3)
    h = result.history
    best = h.best_value.values
    rel = np.abs(np.diff(best)) / np.abs(best[1:])
    assert np.all(rel[-patience:] < tol)
    spread = np.abs(h.position[-1] - h.best_position[-1]) / (h.upper - h.lower)
    assert float(spread.max()) <= radius + 1e-12


def test_not_converged_when_swarm_still_spread():
    # a radius no swarm reaches in 40 iterations keeps it running to the cap
    result = minimize(rastrigin, [RASTRIGIN_BOX] * 5, max_iter=40, radius=1e-12)
    assert result.stop_reason == "max_iter" and result.nit == 40


def test_nan_region_counted_and_optimum_still_found():
    # half the box (x0 < 0) fails to evaluate; the minimum (1, 1) is in the other half
    def half_nan(x):
        f = np.sum((x - 1.0) ** 2, axis=1)
        return np.where(x[:, 0] < 0.0, np.nan, f)

    result = minimize(half_nan, [(-5.0, 5.0)] * 2, seed=2, tol=0.0)
    values = result.history.value.values
    assert result.n_nonfinite > 0
    assert result.n_nonfinite == np.count_nonzero(np.isnan(values))
    assert result.fun < 1e-6
    np.testing.assert_allclose(result.x, [1.0, 1.0], atol=1e-3)
    assert np.all(np.isfinite(result.history.best_value))


def test_all_nonfinite_gives_inf_not_crash():
    result = minimize(lambda x: np.full(len(x), np.inf), [(0.0, 1.0)], max_iter=3)
    assert result.fun == np.inf
    assert result.n_nonfinite == result.n_simulations


def test_maximize_reports_original_sign():
    def bump(x):
        return 3.0 - np.sum((x - 0.2) ** 2, axis=1)

    result = maximize(bump, [(-1.0, 1.0)] * 2, seed=4, tol=0.0)
    assert isinstance(result, PSOResult)
    assert result.fun == pytest.approx(3.0, abs=1e-8)
    np.testing.assert_allclose(result.x, [0.2, 0.2], atol=1e-4)
    h = result.history
    assert h.attrs["objective"] == "maximize"
    np.testing.assert_allclose(
        h.value.values, bump(h.position.values.reshape(-1, 2)).reshape(h.value.shape)
    )
    assert np.all(np.diff(h.best_value.values) >= 0.0)


def test_maximize_treats_plus_inf_as_worst():
    def spiky(x):
        f = -np.sum(x**2, axis=1)
        return np.where(x[:, 0] > 0.5, np.inf, f)

    result = maximize(spiky, [(-1.0, 1.0)] * 2, seed=0, max_iter=60)
    assert np.isfinite(result.fun) and result.fun == pytest.approx(0.0, abs=1e-6)
    assert result.n_nonfinite > 0


def test_default_schedule_satisfies_convergence_condition_throughout():
    schedule = Schedule()
    for s in np.linspace(0.0, 1.0, 101):
        c_in, c_cog, c_soc = schedule.at(s)
        assert c_in < 1.0
        assert c_in > 0.5 * (c_soc + c_cog) - 1.0


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"c_in_end": 0.2}, "convergence condition.*last iteration"),
        ({"c_in_start": 0.3, "c_cog_start": 2.5}, "convergence condition.*first iteration"),
        ({"c_in_start": 1.0}, r"c_in = 1 at the first iteration \(s = 0\); expected c_in < 1"),
        ({"c_soc_end": -0.1}, "expected both >= 0"),
        ({"c_cog_end": np.nan}, "c_cog_end"),
    ],
)
def test_schedule_violations_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        Schedule(**kw)


def test_custom_schedule_is_used():
    schedule = Schedule(0.7, 0.7, 1.4, 1.4, 1.4, 1.4)
    result = minimize(sphere, [(-1, 1)] * 2, max_iter=4, tol=0.0, schedule=schedule)
    np.testing.assert_allclose(result.history.c_cog[1:], 1.4)


def test_velocity_clamp_limits_steps():
    result = minimize(rastrigin, [RASTRIGIN_BOX] * 3, max_iter=20, tol=0.0)
    steps = np.abs(result.history.position.diff("iteration")) / (10.24)
    assert float(steps.max()) <= VELOCITY_CLAMP + 1e-12


def test_progress_bar_runs(capsys):
    result = minimize(sphere, [(-1, 1)] * 2, max_iter=3, progress=True)
    assert result.nit == 3
    out = capsys.readouterr()  # a live bar on stderr, or text lines on stdout (no terminal)
    assert "PSO" in out.out + out.err


def _ok(x):
    return sphere(x)


@pytest.mark.parametrize(
    "args, kw, error, match",
    [
        (("not callable", [(0, 1)]), {}, TypeError, "fun must be callable"),
        ((_ok, [(1.3, 0.7)]), {}, ValueError, r"x0 bounds \(1.3, 0.7\) are reversed"),
        ((_ok, [(0, 1), (2, 2)]), {}, ValueError, r"x1 bounds \(2, 2\) are empty"),
        ((_ok, [(0, 1), (2, 1)]), {"names": ["a", "drho"]}, ValueError, "drho bounds"),
        ((_ok, [(0, np.inf)]), {}, ValueError, "not finite"),
        ((_ok, [(0, 1, 2)]), {}, ValueError, r"\(lo, hi\) pairs"),
        ((_ok, []), {}, ValueError, r"\(lo, hi\) pairs"),
        ((_ok, [(0, 1)]), {"n_particles": 1}, ValueError, "n_particles"),
        ((_ok, [(0, 1)]), {"max_iter": 0}, ValueError, "max_iter"),
        ((_ok, [(0, 1)]), {"radius": 0.0}, ValueError, "radius"),
        ((_ok, [(0, 1)]), {"patience": 0}, ValueError, "patience"),
        ((_ok, [(0, 1)]), {"tol": -1.0}, ValueError, "tol"),
        ((_ok, [(0, 1)]), {"names": ["a", "b"]}, ValueError, "names has 2 entries"),
        ((_ok, [(0, 1)]), {"schedule": {"c_in_start": 0.5}}, TypeError, "Schedule"),
    ],
)
def test_bad_inputs_raise(args, kw, error, match):
    with pytest.raises(error, match=match):
        minimize(*args, **kw)


@pytest.mark.parametrize(
    "returned, shape",
    [
        (lambda x: sphere(x)[:, None], r"\(5, 1\)"),
        (lambda x: 1.0, r"\(\)"),
        (lambda x: sphere(x)[:-1], r"\(4,\)"),
    ],
)
def test_wrong_shaped_return_raises_naming_shapes(returned, shape):
    with pytest.raises(ValueError, match=rf"shape {shape}; expected \(5,\)"):
        minimize(returned, [(0, 1), (0, 1)], n_particles=5)
