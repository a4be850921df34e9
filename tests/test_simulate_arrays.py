"""The array path of the simulator (``simulate_psi``) and the per-scenario cache: the same
bits as the Dataset path, the cache keyed by the scenario's digest and bounded, the
shortcuts (initial state, common noise) equal to what they replace."""

import numpy as np
import pandas as pd
import pytest

from aocs_lib.sim import simulate as S
from aocs_lib.sim.simulate import psi_or_nan, simulate, simulate_psi
from aocs_lib.space import ParameterSpace


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(duration_orbits=0.3)


@pytest.fixture(scope="module")
def members():
    """Twelve members of the default box, one with gains so large that its 10 s step is
    too coarse (status 3) and one that loses tracking (status 2), so that NaN is tested."""
    p = ParameterSpace.default().sample(12, seed=5)
    p["k_omega"] = 0.01
    p["k_d"] = 1e-4
    p.loc[3, ["k_omega", "k_d"]] = (50.0, 5.0)
    p.loc[7, ["k_omega", "k_d"]] = (0.0, 0.0)
    return p


def _same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize(
    "changes", [{}, {"noise": "per_member"}, {"truth_field": "dipole", "reference": "zero"}]
)
def test_array_path_is_the_dataset_path_bit_for_bit(short, members, changes):
    scn = short.replace(**changes)
    cols = list(members.columns)
    have = simulate_psi(scn, members.to_numpy(), cols)
    ds = simulate(scn, members)
    assert _same_bits(have, psi_or_nan(ds))
    # the test has teeth: some members did not converge, the rest did
    assert np.isnan(have).any() and np.isfinite(have).sum() >= 8
    assert (ds.status.values == 3).any()


def test_array_path_takes_any_columns_and_the_space_values(short):
    space = ParameterSpace.default(names=["dJ11", "dphi2_deg", "drho", "dJ33"]).fix(dJ33=0.04)
    x = np.array([[0.05, -3.0, 1.2], [-0.1, 4.0, 0.9], [0.0, 0.0, 1.0]])
    full = space.values(x)
    assert full.shape == (3, len(space.names))
    assert np.all(full[:, space.names.index("dJ33")] == 0.04)
    want = psi_or_nan(simulate(short, space.frame(x)))
    assert _same_bits(simulate_psi(short, full, space.names), want)
    # the default names are every parameter in canonical order, missing columns nominal
    every = ParameterSpace.default()
    assert _same_bits(simulate_psi(short, every.values(every.sample(3, seed=1).to_numpy())),
                      psi_or_nan(simulate(short, every.sample(3, seed=1))))
    assert _same_bits(simulate_psi(short, full[1], space.names), want[1:2])  # one 1-d row
    # the fixed value matters: without it dJ33 is nominal and psi moves
    free = simulate_psi(short, x, space.free_names)
    assert not np.array_equal(free, want)


def test_initial_state_and_noise_shortcuts_equal_the_general_path(short):
    """A member that gives no initial state starts where explicit zeros put it, and the
    cached common noise realisation is the one drawn afresh, bit for bit."""
    p = ParameterSpace.default().sample(5, seed=2)
    zeros = p.assign(init_alpha_deg=0.0, init_beta_deg=0.0, init_gamma_deg=0.0,
                     init_wx=0.0, init_wy=0.0, init_wz=0.0)
    track = S.build_track(short)
    a = S.member_inputs(short, p, track)
    b = S.member_inputs(short, zeros, track)
    assert _same_bits(a.q0, b.q0) and _same_bits(a.w0, b.w0)
    from aocs_lib.physics.torques import noise_realisation

    prep = S.prepared(short)
    m_res, u = noise_realisation(short.seed, 0, prep.n_hold, short.random_torque_fraction,
                                 short.residual_dipole_A_m2)
    assert _same_bits(a.m_res[0], m_res) and _same_bits(a.dist_u[0], u)
    assert np.abs(u).max() > 0  # the scenario has a random torque: the draw is not all zero
    # another seed is another realisation, not the cached one
    c = S.member_inputs(short, p, track, seed=short.seed + 1)
    assert not np.array_equal(c.dist_u, a.dist_u)


def test_the_scenario_cache_is_keyed_by_digest_and_bounded(short):
    first = S.prepared(short)
    twin = short.replace(duration_orbits=short.duration_orbits)  # another object, same digest
    assert twin is not short and twin.digest() == short.digest()
    assert S.prepared(twin) is first
    for i in range(S.PREPARED_CACHE_SIZE):
        S.prepared(short.replace(seed=1000 + i))
    assert len(S._PREPARED) == S.PREPARED_CACHE_SIZE
    assert short.digest() not in S._PREPARED  # the least recently used went first
    assert S.prepared(short) is not first  # rebuilt, with the same numbers
    assert np.array_equal(S.prepared(short).shared, first.shared)


def test_the_scenario_json_is_computed_once_and_follows_replace(short):
    assert short.to_json() is short.to_json()
    other = short.replace(seed=short.seed + 1)
    assert other.to_json() != short.to_json() and other.digest() != short.digest()


@pytest.mark.parametrize(
    ("values", "names", "match"),
    [
        (np.zeros((2, 3)), ["dJ11", "dJ22", "dJ3"], "unknown parameter column.*'dJ3'"),
        (np.zeros((2, 2)), ["dJ11", "dJ11"], "repeat"),
        (np.zeros((2, 2)), ["dJ11", "dJ22", "dJ33"], r"shape \(2, 2\)"),
        (np.zeros((0, 1)), ["dJ11"], "no rows"),
        (np.array([[0.0], [np.nan]]), ["dJ11"], "column 'dJ11', member 1"),
        (np.array([[0.0], [-1.5]]), ["dJ11"], "'dJ11', member 1: -1.5"),
        (np.array([["a"]]), ["dJ11"], "array of numbers"),
    ],
)
def test_bad_arrays_are_refused_naming_the_input(tiny, values, names, match):
    with pytest.raises(ValueError, match=match):
        simulate_psi(tiny, values, names)


def test_dataset_path_still_refuses_a_frame_like_before(tiny):
    with pytest.raises(ValueError, match="'dJ1' \\(did you mean 'dJ11'\\?\\)"):
        simulate(tiny, pd.DataFrame({"dJ1": [0.0]}))
