"""aocs_lib.papers.p2: P2's intervals, labels, printed values attached to a reconstruction,
and its table layouts.

Authority: the transcription of P2 (``aocs_lib/data/reference_values.json`` ["P2"],
read through ``p2.reference()``)."""

import numpy as np
import pytest
import xarray as xr

from aocs_lib.papers import p2
from aocs_lib.report.index import EXPECTED, normalise_label
from aocs_lib.telemetry.fit import P2_BOUNDS
from aocs_lib.telemetry.intervals import parse_intervals


def _fake_reconstruction(intervals=p2.INTERVALS, euler=True):
    """The variables p2 reads, over ``intervals``, filled with 0.5."""
    n = len(intervals)
    per = (
        "duration_s n_vectors omega_norm psi psi_sigma alpha alpha_sigma sigma_J delta_S "
        "alpha_k precession_rate epsilon mu_p2_formula mu_p2_formula_sigma mu_precession"
    ).split() + (["mu", "mu_sigma"] if euler else [])
    ds = xr.Dataset(
        {name: ("interval", np.full(n, 0.5), {"units": "1", "long_name": name}) for name in per},
        coords={
            "interval": np.arange(1, n + 1),
            "axis": ["x", "y", "z"],
            "start": (
                "interval",
                [np.datetime64(s.replace("Z", ""), "ns") for s, _, _ in intervals],
            ),
        },
    )
    ds["duration_s"] = ("interval", [float(d) for _, d, _ in intervals], {"units": "s"})
    for name in ("omega", "omega_sigma"):
        ds[name] = (("interval", "axis"), np.full((n, 3), 0.5), {"units": "deg/s"})
    ds["alpha_range_ok"] = ("interval", np.ones(n, bool))
    return ds


def test_intervals_are_p2_table_1():
    table1 = p2.reference()["table1"]
    assert p2.INTERVALS == tuple((r["start_utc"], r["duration_s"], r["n_vectors"]) for r in table1)
    assert len(p2.INTERVALS) == 5 and sum(n for _, _, n in p2.INTERVALS) == 575
    ivs = parse_intervals(p2.intervals())
    assert [d for _, d in ivs] == [float(r["duration_s"]) for r in table1]
    assert all(s.tzinfo is not None for s, _ in ivs)


def test_the_p2_model_bounds_are_p2_table_2():
    t2 = p2.reference()["table2"]
    assert P2_BOUNDS["omega_x"] == P2_BOUNDS["omega_y"] == P2_BOUNDS["omega_z"]
    assert list(P2_BOUNDS["omega_x"]) == t2["omega_deg_s"]
    assert list(P2_BOUNDS["psi"]) == t2["psi_deg"] and list(P2_BOUNDS["alpha"]) == t2["alpha_deg"]


def test_labels_are_those_the_report_expects():
    ours = [*p2.TABLES, *p2.FIGURES]
    assert all(normalise_label(x) == x for x in ours)
    assert sorted(ours) == sorted(x for x in EXPECTED if x.startswith("P2"))


def test_with_reference_attaches_p2_values_to_a_copy():
    ds = _fake_reconstruction()
    out = p2.with_reference(ds)
    t3, t4 = p2.reference()["table3"], p2.reference()["table4"]
    np.testing.assert_array_equal(out.p2_omega.values, [r["omega_deg_s"] for r in t3])
    np.testing.assert_allclose(out.p2_omega_sigma.values[0], np.array([5, 0.007, 10]) * 1e-3)
    np.testing.assert_array_equal(out.p2_mu_mean.values, [r["mu_mean"] for r in t4])
    assert out.n_vectors.attrs["paper_label"] == "P2 table 1"
    assert list(out.n_vectors.attrs["paper_value"]) == [n for _, _, n in p2.INTERVALS]
    assert (
        out.mu.attrs["paper_label"] == "P2 table 4" and "paper_label" not in out.mu_p2_formula.attrs
    )
    assert "p2_reference" in out.attrs
    for name, var in out.data_vars.items():
        if name.startswith("p2_"):
            assert var.attrs["units"] and var.attrs["long_name"].startswith("P2 table")
    # the input is left as it was
    assert "p2_omega" not in ds and "paper_label" not in ds.omega.attrs
    # the constant-omega model has no fitted mu: P2's mu goes beside the formula's
    const = p2.with_reference(_fake_reconstruction(euler=False))
    assert const.mu_p2_formula.attrs["paper_label"] == "P2 table 4"


@pytest.mark.parametrize(
    "intervals",
    [
        p2.INTERVALS[1:],
        (("2022-01-10T18:14:00Z", 6370, 113), *p2.INTERVALS[1:]),
        (("2022-01-10T18:13:00Z", 6000, 113), *p2.INTERVALS[1:]),
    ],
    ids=["four", "start-moved", "shorter"],
)
def test_with_reference_refuses_other_intervals(intervals):
    assert not p2.is_p2_intervals(_fake_reconstruction(intervals))
    with pytest.raises(ValueError, match="are not P2 table 1's"):
        p2.with_reference(_fake_reconstruction(intervals))


def test_tables_put_p2_beside_ours_only_when_attached():
    ds = _fake_reconstruction()
    assert "vectors (P2)" not in p2.table1(ds) and "P2 omega(t0)" not in p2.table3(ds)
    out = p2.with_reference(ds)
    t1, t3, t4 = p2.table1(out), p2.table3(out), p2.table4(out)
    assert list(t1["vectors (P2)"]) == [n for _, _, n in p2.INTERVALS]
    assert t3["P2 omega(t0)"].iloc[0] == "[-0.043 1.980 0.013]"
    assert list(t4["P2 mu"]) == [r["mu_mean"] for r in p2.reference()["table4"]]
    assert list(t4.index) == [1, 2, 3, 4, 5] and "mu (Euler fit)" in t4
