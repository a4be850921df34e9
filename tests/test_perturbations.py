"""Tests of aocs_lib.methods.sampling: P1 eq. (20) space, corners, samplers, sample sizes."""

import math

import numpy as np
import pytest

from aocs_lib.methods.sampling import (
    dkw_epsilon,
    hoeffding_sample_size,
    wilks_confidence,
    wilks_quantile,
    wilks_sample_size,
)
from aocs_lib.space import PARAMETER_NAMES, ParameterSpace


def test_paper_space_is_p1_eq20():
    s = ParameterSpace.default()
    assert s.names == PARAMETER_NAMES and s.dim == 7
    assert s.bounds_of("dJ22") == (-0.05, 0.05)
    assert s.bounds_of("dphi3_deg") == (-5.0, 5.0) and s.units_of("dphi3_deg") == "deg"
    assert s.bounds_of("drho") == (0.75, 1.25) and s.units_of("drho") == "1"
    nom = s.nominal()
    assert list(nom.columns) == list(PARAMETER_NAMES) and len(nom) == 1
    assert nom.iloc[0].tolist() == [0, 0, 0, 0, 0, 0, 1.0]


def test_corners_of_paper_space_are_the_128_nodal_points():
    c = ParameterSpace.default().corners()
    assert c.shape == (2**7, 7) and c.index.name == "corner"
    assert list(c.columns) == list(PARAMETER_NAMES)
    assert len(c.drop_duplicates()) == 128
    for name in PARAMETER_NAMES:
        lo, hi = ParameterSpace.default().bounds_of(name)
        assert set(c[name]) == {lo, hi}
        assert (c[name] == hi).sum() == 64  # balanced design
    # row number in binary is the corner: first parameter slowest
    assert c.loc[0].tolist() == [-0.05] * 3 + [-5.0] * 3 + [0.75]
    assert c.loc[1, "drho"] == 1.25 and c.loc[64, "dJ11"] == 0.05


def test_fix_drho_gives_64_corners_and_keeps_original():
    s7 = ParameterSpace.default()
    s6 = s7.fix(drho=1.25)
    assert s6.free_names == PARAMETER_NAMES[:6] and s6.dim == 6 and s7.dim == 7
    c = s6.corners()
    assert c.shape == (64, 7) and (c["drho"] == 1.25).all()
    assert s6.unfix("drho") == s7
    assert hash(s6) != hash(s7)


def test_fix_outside_bounds_names_parameter():
    with pytest.raises(ValueError, match=r"drho = 1.3 is outside its bounds \[0.75, 1.25\]"):
        ParameterSpace.default().fix(drho=1.3)
    with pytest.raises(ValueError, match="unknown parameter"):
        ParameterSpace.default().fix(rho=1.0)


def test_reversed_bounds_message_follows_style():
    with pytest.raises(
        ValueError, match=r"^drho bounds \(1.3, 0.7\) are reversed; expected lo <= hi$"
    ):
        ParameterSpace(names=("drho",), bounds=((1.3, 0.7),), units=("1",))


@pytest.mark.parametrize("method", ["uniform", "sobol", "lhs"])
def test_sample_in_bounds_seeded_and_fixed(method):
    s = ParameterSpace.default().fix(drho=1.25)
    a = s.sample(256, seed=3, method=method)
    b = s.sample(256, seed=3, method=method)
    assert a.shape == (256, 7) and a.index.name == "member"
    assert a.equals(b)
    assert not a.equals(s.sample(256, seed=4, method=method))
    assert (a["drho"] == 1.25).all()
    for name in s.free_names:
        lo, hi = s.bounds_of(name)
        assert a[name].between(lo, hi).all()
        # uniform on [lo, hi]: mean at the midpoint within 4 standard errors
        se = (hi - lo) / math.sqrt(12 * 256)
        assert abs(a[name].mean() - 0.5 * (lo + hi)) < 4 * se


def test_lhs_puts_one_point_per_stratum():
    s = ParameterSpace.default()
    x = s.sample(50, seed=0, method="lhs")["dphi1_deg"].to_numpy()
    strata = np.floor((x + 5.0) / 10.0 * 50).astype(int)
    assert sorted(strata) == list(range(50))


def test_sample_validation():
    s = ParameterSpace.default()
    with pytest.raises(ValueError, match="n = 0"):
        s.sample(0, seed=1)
    with pytest.raises(ValueError, match="unknown method 'halton'"):
        s.sample(10, seed=1, method="halton")


def test_to_dataset_has_units_and_long_names():
    s = ParameterSpace.default()
    ds = s.to_dataset(s.corners())
    assert ds.sizes == {"corner": 128}
    assert ds["dphi2_deg"].attrs["units"] == "deg"
    assert all("long_name" in ds[v].attrs for v in ds.variables)


def test_hoeffding_sample_size_p1_eq11():
    assert hoeffding_sample_size(0.01, 0.01) == 26492  # P1 §8
    assert hoeffding_sample_size(0.05, 0.05) == math.ceil(math.log(40) / 0.005)


def test_dkw_epsilon_inverts_hoeffding():
    n = hoeffding_sample_size(0.01, 0.01)
    eps = dkw_epsilon(n, 0.01)
    assert eps <= 0.01 and dkw_epsilon(n - 1, 0.01) > 0.01


@pytest.mark.parametrize(
    "call",
    [
        lambda: hoeffding_sample_size(0.0, 0.01),
        lambda: hoeffding_sample_size(0.01, 1.0),
        lambda: dkw_epsilon(0, 0.01),
        lambda: wilks_sample_size(1.0, 0.9),
    ],
)
def test_sample_size_validation(call):
    with pytest.raises(ValueError):
        call()


def test_wilks_first_order_one_sided_classic_values():
    # the textbook 95/95 -> 59 runs and 99/99 -> 459 runs
    assert wilks_sample_size(0.95, 0.95) == 59
    assert wilks_sample_size(0.99, 0.99) == 459
    assert wilks_confidence(59, 0.95) >= 0.95 > wilks_confidence(58, 0.95)
    q = wilks_quantile(26492, 0.99)
    assert wilks_confidence(26492, q) == pytest.approx(0.99, rel=1e-12)
    assert q == pytest.approx(0.999826, abs=1e-6)
